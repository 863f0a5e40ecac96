# The shipped method: the paper's EHIL with a fill network on the target's view and these rules before
# Algorithm 2, run in this order (ehil.policy.rules; docs/fill_controller.md tells what each fixed).
# Change one with `dvc exp run -S method.rules.lead_stop.lead_s=0.3` or a Hydra override of the same key.
# Where the operators slowed down (retreat_fill, overshoot) comes from the label stage, not from here.
# Issue 38: the seven rules shipped before (ehil_fill_seven_rules.yaml) and tilt_on, which lets a cup tilt
# on past a phase's highest demonstrated tilt: a source holding less drink than the demonstrators' pours
# only further over (fill_controller.md, "A source that pours only further over"). Its fill network is round 5's,
# on drawn bowls (fill_controller.md, "Bowls"); on round 4's it is ehil_fill_tilt_on_dagger4.
name: ehil_fill_tilt_on
algorithm: fill_paced_ehil  # ehil.policy.methods.FillPacedEhil
fill_network: fill_dagger5  # models/fill_dagger5: the fill network after five rounds of data aggregation, the last two on drawn scenes
rules:
  reckoned_stop: {frames: 25, band: [0.3, 0.9]}  # above 0.9 read, stop by the fill reckoned at the band's rate
  # Stop when what is still to come at that rate reaches the demonstrators' final fill. 0.4 s, not the
  # demonstrators' 0.28: chosen on the design trials (rule_ablation's 160, seed 0), where 0.28, 0.4, 0.55
  # and 0.7 poured 112, 120, 122 and 114; 0.4 is the one whose paired gain's interval lies above zero
  # (+0.050 [+0.013, +0.088]); on the training scenes' design trials all three pour 62/64 (fill_controller.md).
  # Checked again on the AVX-512 chain's network: 0.28 and 0.55 s do not pass the rule either.
  lead_stop: {lead_s: 0.4}
  # No stall_stop (stop when the reading near the brim stops rising): on round 4's network it cost success on
  # the design trials, 131/160 without it against 120/160 (+0.069 [+0.031, +0.113]; rule_ablation, fill_controller.md).
  hold_back_f1: {margin: 0.0}  # F1 may not slow down or leave before the fill is read at the stop
  state_from_fill: {}  # before the stop, s = 1 + floor(fill N)
  fill_stop: {frames: 2}  # the fill read at the stop on 2 frames in a row: slowing down
  slowing_onset: {frames: 12, omega: -0.0515}  # slowing down tilts back at least as fast as the slowest demonstrator
  tilt_back: {}  # slowing down may tilt back below the demonstrated tilts
  # Held 12 steps (0.48 s) at approaching's or pouring's highest demonstrated tilt, tilt on: approaching up to
  # pouring's highest, pouring up to the wrist's limit. 12 was set before any trial; on the 122 design trials of
  # scenes whose source's critical angle lies above 1.19 rad, 1 and 25 pour 69 and 65 against its 66 (paired
  # intervals about zero); all three against 8 without the rule (fill_controller.md).
  tilt_on: {frames: 12}
