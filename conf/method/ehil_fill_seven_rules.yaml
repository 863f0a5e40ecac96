# A candidate, not shipped (issue 38): the shipped method (ehil_fill_ends_pour.yaml, which says why each
# of its settings is what it is) without thin_stream, the one rule that earns its place on no design trial
# (fill_controller.md, "Each rule on both design draws" and "Pours that start part-full"). tilt_back,
# which pours from empty do not need, stays: on the design draw's scenes started part-full, leaving it
# out costs +0.100 [+0.050, +0.158] (120 trials). To be run by evaluate_online before it may ship.
name: ehil_fill_seven_rules
algorithm: fill_paced_ehil  # ehil.policy.methods.FillPacedEhil
fill_network: fill_dagger4
rules:
  reckoned_stop: {frames: 25, band: [0.3, 0.9]}
  lead_stop: {lead_s: 0.4}
  hold_back_f1: {margin: 0.0}
  state_from_fill: {}
  fill_stop: {frames: 2}
  slowing_onset: {frames: 12, omega: -0.0515}
  tilt_back: {}
