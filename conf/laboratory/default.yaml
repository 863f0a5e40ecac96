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
design_screen:  # stage design_screen: candidates on both design draws, paired with the shipped method (issue 38)
  # The wide draw alone twice chose a design that lost on the paper's own scenes; the draw within
  # Tables I and II showed the second loss before the report's trials ran (docs/fill_controller.md).
  # A candidate passes where its paired gain's 95 % interval lies above zero on one draw and below
  # zero on none. The report draw is refused.
  out_dir: data/design_screen
  method: ${evaluate.rule_ablation.method}  # the shipped preset
  candidates: [ehil_fill_fast_stream]  # presets (conf/method) on the shipped preset's networks
  beside: [ehil]  # on the same trials: the paper's EHIL
  draws: [design, design_tables]  # design: rule_ablation's trials; design_tables: within Tables I and II
  scenes: 40  # each draw's first 40 scenes, 4 pours each, as rule_ablation's and the report's
  trials_per_scene: 4
drawn_fill_round:  # stage drawn_fill_round: one more round of the fill network's aggregation, on drawn scenes (issue 38)
  # It decided the product's round 4 (train.fill_dagger4) on the shipped method's second training seed, and
  # round 5 on drawn bowls (train.fill_dagger5) on seed 0, run here on round 4's network with the product
  # round's settings (docs/fill_controller.md, "Bowls"). A fifth round on 80 scenes of every shape from 1180
  # had not passed its rule: 131 -> 127 of 160 design trials, -0.025 [-0.069, +0.019].
  out_dir: data/drawn_fill_round
  network: fill_dagger5  # the shipped method's fill network: the round trains it again from its weights
  rollouts:  # the shipped method's pours, each view labelled by the target's true fill (a scale on a rig)
    # A sixth round, not yet run: the next 80 bowls of the design draw from 1481 on, without rule_ablation's
    # steep sources (round 5 poured the 80 before; the design trials are 1000-1039 and the steep sources).
    scenes: [1487, 1488, 1489, 1490, 1498, 1500, 1502, 1503, 1509, 1511, 1515, 1520, 1525, 1526, 1527, 1530, 1531,
             1532, 1536, 1540, 1542, 1545, 1552, 1553, 1559, 1561, 1565, 1567, 1568, 1572, 1577, 1579, 1580, 1596,
             1597, 1601, 1608, 1612, 1616, 1617, 1621, 1624, 1626, 1628, 1631, 1632, 1634, 1636, 1638, 1639, 1641,
             1642, 1644, 1650, 1651, 1661, 1665, 1666, 1676, 1677, 1681, 1684, 1693, 1694, 1696, 1700, 1704, 1706,
             1708, 1713, 1715, 1717, 1726, 1728, 1734, 1744, 1745, 1749, 1754, 1758]
    trials_per_scene: 2
    situations: [empty, initial]  # the i-th pour of a scene: an empty target, then one not empty at the start
    seed_offset: 975  # world seeds seed + 100 id + 975 + i: no design, report, catalogue trial's or round's (900 met design trials' seeds from 1490 on)
    keep_stride: 4  # as every round's
    keep_above: 0.8
  # Set before any trial ran, as every round's: two more epochs at the rounds' rate.
  epochs: 2
  lr: 1.0e-4
  # Where the two networks are compared, on the same trials: the design draw (rule_ablation's trials),
  # where the decision is made: the round is worth a product stage where its paired gain's interval
  # there lies above zero. (Round 5 on bowls, +0.019 [-0.019, +0.062] there, where 8 of the 40 scenes are
  # bowls, was decided on the 562 design trials of its measurement and design_screen's rule: fill_controller.md.) Only there: a round that passes is reported by the product's own
  # evaluate_online (the report draw and the paper's suites, paired with the run before), so the
  # report's trials are not run twice; `draws: [design, report]`, `suites: [success, adaptability]`
  # report them here too (about 13 minutes more on 2 cores).
  draws: [design]
  suites: []
act:  # stage train_act: the ACT-style baseline (issue 36; method act, ehil.models.networks.ActNet)
  # Trained as BC is (train: its frames, augmentation, optimiser, batch), with ACT's own loss.
  # chunk, lead: chosen on design trials (the success scenes at evaluate.seed=60000, 10 pours each: no
  # suite's seed), of chunk 20 with lead 1, 5, 10, 15, 20 (8, 10, 24, 33, 41 of 80) and chunk 40 with
  # lead 20, 30, 40 (48, 43, 13 of 80); the newest chunk alone (no ensembling) poured 0 (docs/baselines.md)
  network:
    chunk: 40  # the tilts of the next 40 control steps (1.6 s at 25 Hz) from one frame
    d_model: 64  # the transformer's width (ACT: 512; sized for 2 CPU cores)
    heads: 4
    encoder_layers: 1  # over the trunk's last feature map, one token per cell (4 x 3 at 128x96)
    decoder_layers: 1  # one query per step of the chunk
    feedforward: 128
    dropout: 0.1  # ACT's
  epochs: 6  # as many as BC
  loss: l1  # ACT's (Zhao et al. 2023)
  # Temporal ensembling at run time: the tilt of the next step is the weighted mean of every chunk
  # that predicts it, ACT's w_i = exp(-m i) with i = 0 the oldest (m = 0.01: nearly a plain mean).
  ensemble_m: 0.01
  # The robot heads for the ensembled tilt this many steps ahead, at the pace that reaches it then
  # (1: the next step's tilt, as ACT executes its chunk; 20: 0.8 s ahead, as BC heads for its horizon).
  lead: 20
baselines:  # stage baselines: the baselines a reviewer asks for, on the product's suites' trials (issue 36)
  out_dir: data/baselines
  # Each suite's methods. A trial's world seed is set by its scene and number, not by its method, so
  # these are evaluate_online's trials: the paper's EHIL and BC and the shipped method on the suites
  # not listed here are evaluate_online's figures (breakdowns/online.json), read beside these.
  runs:
    # the paper's EHIL and BC as they are, BC at its honest best, the ACT-style policy: paired with EHIL
    success: [ehil, bc, bc_long_horizon, act]
    # Table IV's cases (a target not empty, or topped up) for the policies without a logical graph too:
    # evaluate_online runs them only for methods with one
    adaptability: [bc, bc_long_horizon, act]
    manipulability: [bc_long_horizon, act]  # neither takes a goal (Table V): it fills whatever the goal
    robustness: [bc_long_horizon, act]  # the camera moved, the lighting, a real camera's pipeline
    drawn: [bc_long_horizon, act]  # the report draw: scenes no design step saw
bc_long_horizon:  # stage train_bc_long_horizon: the paper's BC trained on the tilt further ahead (method bc_long_horizon)
  # Chosen on design trials (the success scenes at evaluate.seed=60000, 10 pours each: no suite's seed)
  # from 0.4 (the paper's BC, train.bc_horizon_s), 1.0 and 2.0 s: 7, 23 and 0 of 80 (docs/baselines.md).
  horizon_s: 1.0
bc_oracle_fill:  # stage bc_oracle_fill: BC's oracle rung, the paper's BC fed the target's true fill (issue 36; a diagnosis)
  out_dir: data/bc_oracle_fill
  # the paper's BC's horizon: this rung changes what BC sees, nothing else
  horizon_s: ${train.bc_horizon_s}
  # on the success suite's trials, beside these methods on the same trials (stage baselines' records)
  beside: [bc, bc_long_horizon]
  beside_dir: ${laboratory.baselines.out_dir}
