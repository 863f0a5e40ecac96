# A candidate, not shipped (issue 38): the shipped method (ehil_fill_ends_pour.yaml, which says why each
# of its settings is what it is) without the two rules that earn their place on neither design draw,
# thin_stream and tilt_back (each left out alone costs less than its interval on both; fill_controller.md,
# "Each rule on both design draws"). Both left out together: design draw 130/160 against 131
# (-0.006 [-0.019, +0.000]), design_tables 151/160, trial for trial. Measured on the report draw and the
# paper's suites before it may ship.
name: ehil_fill_six_rules
algorithm: fill_paced_ehil  # ehil.policy.methods.FillPacedEhil
fill_network: fill_dagger4
rules:
  reckoned_stop: {frames: 25, band: [0.3, 0.9]}
  lead_stop: {lead_s: 0.4}
  hold_back_f1: {margin: 0.0}
  state_from_fill: {}
  fill_stop: {frames: 2}
  slowing_onset: {frames: 12, omega: -0.0515}
