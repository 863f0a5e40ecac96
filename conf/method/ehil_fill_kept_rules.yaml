# The shipped method with only the rules the design draw keeps (issue 38; the laboratory's stage
# rule_ablation on round 4's network without the stall stop): each rule left out on the design draw's
# 160 trials, a rule kept where leaving it out cost more than its paired 95 % interval. Left out:
# thin_stream, fill_stop and tilt_back (fill_controller.md, "Each rule again, without the stall stop").
# A candidate, not shipped: it is measured on the design draw, the report draw and the paper's suites first.
name: ehil_fill_kept_rules
algorithm: fill_paced_ehil  # ehil.policy.methods.FillPacedEhil
fill_network: fill_dagger4
rules:
  reckoned_stop: {frames: 25, band: [0.3, 0.9]}
  lead_stop: {lead_s: 0.4}
  hold_back_f1: {margin: 0.0}
  state_from_fill: {}
  slowing_onset: {frames: 12, omega: -0.0515}
