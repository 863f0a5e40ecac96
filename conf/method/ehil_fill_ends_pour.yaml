# The method shipped until issue 38: the shipped rules (ehil_fill_tilt_on.yaml, which says why each
# setting is what it is) less tilt_on, with thin_stream, which tilts on through a stream thinner than any demonstration's.
# Left out, it cost nothing on any design trial (fill_controller.md, "Each rule on both design draws").
# Round 4 of the fill network's aggregation poured with these rules (ehil_fill_ends_pour_dagger3.yaml).
name: ehil_fill_ends_pour
algorithm: fill_paced_ehil  # ehil.policy.methods.FillPacedEhil
fill_network: fill_dagger4  # models/fill_dagger4: the fill network after four rounds of data aggregation, the last on drawn scenes
rules:
  reckoned_stop: {frames: 25, band: [0.3, 0.9]}
  lead_stop: {lead_s: 0.4}
  hold_back_f1: {margin: 0.0}
  state_from_fill: {}
  thin_stream: {frames: 12, rise: 0.040, below: 0.787, band: [0.3, 0.9]}  # a stream thinner than any demonstration's: tilt on
  fill_stop: {frames: 2}
  slowing_onset: {frames: 12, omega: -0.0515}
  tilt_back: {}
