# Preset: the shipped method's rules (ehil_fill_ends_pour) as round 4 poured with them (the lead stop's
# lead_s at the demonstrators' 0.28 s; the shipped method's is 0.4 since) on the fill network after three
# rounds of data aggregation: what round 4 (stage aggregate_fill4) pours with, on drawn scenes (issue 38).
name: ehil_fill_ends_pour_dagger3
algorithm: fill_paced_ehil  # ehil.policy.methods.FillPacedEhil
fill_network: fill_dagger3
rules:
  reckoned_stop: {frames: 25, band: [0.3, 0.9]}  # above 0.9 read, stop by the fill reckoned at the band's rate
  lead_stop: {lead_s: 0.28}  # stop when what is still to come at that rate reaches the demonstrators' final fill
  stall_stop: {frames: 12, rise: 0.01, above: 0.75, after: 0.05}  # stop when the reading near the brim stops rising
  hold_back_f1: {margin: 0.0}  # F1 may not slow down or leave before the fill is read at the stop
  state_from_fill: {}  # before the stop, s = 1 + floor(fill N)
  thin_stream: {frames: 12, rise: 0.040, below: 0.787, band: [0.3, 0.9]}  # a stream thinner than any demonstration's: tilt on
  fill_stop: {frames: 2}  # the fill read at the stop on 2 frames in a row: slowing down
  slowing_onset: {frames: 12, omega: -0.0515}  # slowing down tilts back at least as fast as the slowest demonstrator
  tilt_back: {}  # slowing down may tilt back below the demonstrated tilts
