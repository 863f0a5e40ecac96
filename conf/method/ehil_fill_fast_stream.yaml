# A candidate, not shipped (issue 38): the shipped method (ehil_fill_ends_pour.yaml, which says why each
# of its settings is what it is) with fast_stream after thin_stream. From 0.6 read, a fill rising faster
# than 0.08 of the capacity a second tilts on as slowly as any demonstrator poured. Chosen on the design
# trials (rule_ablation's 160, seed 0): 144/160 against 131 (+0.081 [+0.025, +0.144]); 0.10 poured 141;
# the training scenes' design trials 62/64 as without it. On evaluate_online's trials it gained on the
# report draw (129/160 against 113) and lost on the paper's suites (unseen 57/80 against 68, Table IV
# 58/80 against 63), so it is not shipped (fill_controller.md).
name: ehil_fill_fast_stream
algorithm: fill_paced_ehil  # ehil.policy.methods.FillPacedEhil
fill_network: fill_dagger4
rules:
  reckoned_stop: {frames: 25, band: [0.3, 0.9]}
  lead_stop: {lead_s: 0.4}
  hold_back_f1: {margin: 0.0}
  state_from_fill: {}
  thin_stream: {frames: 12, rise: 0.040, below: 0.787, band: [0.3, 0.9]}
  fast_stream: {rate: 0.08, above: 0.6}  # a stream faster than this near the brim: tilt on at M(.)'s lower bound
  fill_stop: {frames: 2}
  slowing_onset: {frames: 12, omega: -0.0515}
  tilt_back: {}
