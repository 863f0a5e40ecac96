# The shipped rules on round 4's fill network: the method shipped until round 5 (issue 38), and the one
# whose pours in drawn bowls round 5 aggregates (train.fill_dagger5.rollouts.method). The rules, and why
# each setting is what it is, are the shipped preset's (ehil_fill_tilt_on.yaml).
name: ehil_fill_tilt_on_dagger4
algorithm: fill_paced_ehil  # ehil.policy.methods.FillPacedEhil
fill_network: fill_dagger4  # models/fill_dagger4: the fill network after four rounds of data aggregation, the last on drawn scenes
rules:
  reckoned_stop: {frames: 25, band: [0.3, 0.9]}
  lead_stop: {lead_s: 0.4}
  hold_back_f1: {margin: 0.0}
  state_from_fill: {}
  fill_stop: {frames: 2}
  slowing_onset: {frames: 12, omega: -0.0515}
  tilt_back: {}
  tilt_on: {frames: 12}
