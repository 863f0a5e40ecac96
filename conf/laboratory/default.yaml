# The laboratory's own settings (research/dvc.yaml): what exists to decide the design, read by no
# stage of the product, so changing one makes no product stage stale.
hierarchy_dagger:  # stage hierarchy_dagger: DAgger of the robot's own frames for F1 and F2 (issue 38), the paper's EHIL with no rule
  out_dir: data/hierarchy_dagger
  rollouts:  # the learner's (the paper's EHIL's) pours on the training scenes, labelled by the label stage's rules
    scenes: ${data.label.train_scenes}  # the suites' unseen scenes stay unseen
    trials_per_scene: 4
    seed_offset: 900  # world seeds seed + 100 scene + 900 + i: no fill round's (500-703) nor a suite's (below 100)
    keep_stride: 4  # every 4th step (F1/F2 train on every 8th demonstration frame) ...
    keep_above: 0.8  # ... and every step at least this full, where slowing down is decided
  # Set before any trial was run, as the fill network's rounds are (train.fill_dagger): a trained
  # network adapted, not trained anew, at a third of the rate it was trained at.
  epochs: {phase: 2, state: 2}
  lr: 1.0e-4
  # Where it is measured: the report draw (run only to report) and the success suite, beside the
  # paper's EHIL and the shipped method on evaluate_online's same trials; the design draw beside
  # both on rule_ablation's trials.
  draws: [design, report]
  suites: [success]
