# A candidate, not shipped (issue 38): the shipped method (ehil_fill_ends_pour) with fast_stream after
# thin_stream. From 0.6 read, a fill rising faster than 0.08 of the capacity a second tilts on as slowly as
# any demonstrator poured. Chosen on the design trials (rule_ablation's 160, seed 0): 144/160 against 131
# (+0.081 [+0.025, +0.144]); 0.10 poured 141; the training scenes' design trials 62/64 as without it. On
# evaluate_online's trials it gained on the report draw (129/160 against 113) and lost on the paper's
# suites (unseen 57/80 against 68, Table IV 58/80 against 63), so it is not shipped (fill_controller.md).
name: ehil_fill_fast_stream
algorithm: fill_paced_ehil  # ehil.policy.methods.FillPacedEhil
fill_network: fill_dagger4  # models/fill_dagger4: the fill network after four rounds of data aggregation, the last on drawn scenes
rules:
  reckoned_stop: {frames: 25, band: [0.3, 0.9]}  # above 0.9 read, stop by the fill reckoned at the band's rate
  # Stop when what is still to come at that rate reaches the demonstrators' final fill. 0.4 s, not the
  # demonstrators' 0.28: chosen on the design trials (rule_ablation's 160, seed 0), where 0.28, 0.4, 0.55
  # and 0.7 poured 112, 120, 122 and 114; 0.4 is the one whose paired gain's interval lies above zero
  # (+0.050 [+0.013, +0.088]); on the training scenes' design trials all three pour 62/64 (fill_controller.md).
  lead_stop: {lead_s: 0.4}
  # No stall_stop (stop when the reading near the brim stops rising): on round 4's network it cost success on
  # the design trials, 131/160 without it against 120/160 (+0.069 [+0.031, +0.113]; rule_ablation, fill_controller.md).
  hold_back_f1: {margin: 0.0}  # F1 may not slow down or leave before the fill is read at the stop
  state_from_fill: {}  # before the stop, s = 1 + floor(fill N)
  thin_stream: {frames: 12, rise: 0.040, below: 0.787, band: [0.3, 0.9]}  # a stream thinner than any demonstration's: tilt on
  fast_stream: {rate: 0.08, above: 0.6}  # a stream faster than this near the brim: tilt on at M(.)'s lower bound
  fill_stop: {frames: 2}  # the fill read at the stop on 2 frames in a row: slowing down
  slowing_onset: {frames: 12, omega: -0.0515}  # slowing down tilts back at least as fast as the slowest demonstrator
  tilt_back: {}  # slowing down may tilt back below the demonstrated tilts
