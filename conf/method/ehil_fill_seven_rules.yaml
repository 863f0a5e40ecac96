# The method shipped until tilt_on (issue 38): the shipped rules (ehil_fill_tilt_on.yaml, which says why each
# setting is what it is) without tilt_on. M(.) holds its cup at each phase's highest demonstrated tilt, so a
# source holding less drink than the demonstrators' never starts to pour, or stops short of full.
name: ehil_fill_seven_rules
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
