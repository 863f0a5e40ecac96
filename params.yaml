seed: 0
mlflow:
  experiment: ehil
world:
  resolution:
  - 320
  - 240
  video_codec: mp4v
  physics:
    fps: 25
    substeps: 4
    discharge_coefficient: 0.6
    dribble_flow_ml_s: 2.0
    dribble_max_fraction: 0.6
    kinematic_viscosity_m2_s: 1.0e-06
    slosh_breaking_steepness: 0.218
    theta_max_deg: 90.0
    trickle_ml_s: 0.5
    hold_end_s: 2.0
    puddle_depth_mm: 3.0
    time_limit_s: 40.0
    spill_tolerance_ml: 1.0
    success_fill: 0.9
    goal_tolerance_fraction: 0.125
data:
  episodes:
    out_dir: data/episodes
    seen_scenes:
    - 1
    - 2
    - 3
    - 4
    - 5
    - 6
    - 7
    - 8
    - 9
    - 10
    - 11
    - 12
    - 13
    - 14
    - 15
    - 16
    - 17
    - 18
    - 19
    - 20
    trials_per_seen_scene: 16
    unseen_scenes:
    - 21
    - 22
    - 23
    - 24
    - 25
    - 26
    - 27
    - 28
    - 29
    - 30
    - 31
    - 32
    - 33
    - 34
    trials_per_unseen_scene: 2
    operators: 3
    pour_time_scale: 1.0
    workers: 2
  ingest:
    input_dir: data/episodes
    out_dir: data/dataset
    fps: 25
    resolution:
    - 128
    - 96
    min_good_episodes: 20
    workers: 2
  target_view:
    out_dir: data/dataset_target_view
    box:
    - 0.365
    - 0.513
    - 0.865
    - 0.974
    resolution:
    - 144
    - 100
  label:
    out_dir: data/labelled
    n_states: 8
    train_scenes:
    - 1
    - 2
    - 3
    - 4
    - 5
    - 6
    - 7
    - 8
    - 9
    - 10
    - 11
    - 12
    - 13
    - 14
    - 15
    - 16
    - 17
    - 18
    - 19
    - 20
    test_fraction: 0.2
    spill_tolerance_ml: 1.0
    success_fill: 0.9
    flow_threshold_ml_s: 0.5
    bounds_quantile: 0.0
model:
  trunk:
    widths:
    - 16
    - 32
    - 64
    - 128
    blocks:
    - 1
    - 1
    - 1
    - 1
    stem_channels: 16
    stem_kernel: 5
  phase_head:
  - 128
  state_head:
  - 128
  - 64
  shared_layers: 1
  action_head:
  - 64
  - 32
  dropout: 0.0
train:
  out_dir: models
  checkpoints_dir: checkpoints
  batch_size: 64
  lr: 0.001
  lr_schedule: cosine
  weight_decay: 0.0
  num_workers: 0
  memory_format: contiguous
  gpu_precision: null
  frame_stride: 8
  augment:
    brightness: 0.2
    contrast: 0.2
    color: 0.1
    shift_px: 5
  epochs:
    phase: 6
    state: 24
    state_target: 24
    action: 30
    bc: 6
    fill: 6
    fill_dagger: 2
    fill_dagger2: 2
    fill_dagger3: 2
    fill_dagger4: 2
    fill_dagger5: 2
  bc_horizon_s: 0.4
  action_phases:
  - 1
  - 2
  fill:
    init_from: state_target
    frame_stride: 4
    lr: 0.0003
    top_fill: 0.8
    top_weight: 4.0
    augment:
      permute_channels: 0.5
  fill_dagger:
    init_from: fill
    lr: 0.0001
    earlier_rollouts: []
    rollouts:
      out_dir: data/fill_rollouts
      method: ehil_fill_stop
      scenes:
      - 1
      - 2
      - 3
      - 4
      - 5
      - 6
      - 7
      - 8
      - 9
      - 10
      - 11
      - 12
      - 13
      - 14
      - 15
      - 16
      - 17
      - 18
      - 19
      - 20
      trials_per_scene: 4
      seed_offset: 500
      keep_stride: 4
      keep_above: 0.8
  fill_dagger2:
    init_from: fill_dagger
    lr: 0.0001
    earlier_rollouts:
    - data/fill_rollouts
    rollouts:
      out_dir: data/fill_rollouts2
      method: ehil_fill_reckon
      scenes:
      - 1
      - 2
      - 3
      - 4
      - 5
      - 6
      - 7
      - 8
      - 9
      - 10
      - 11
      - 12
      - 13
      - 14
      - 15
      - 16
      - 17
      - 18
      - 19
      - 20
      trials_per_scene: 4
      seed_offset: 600
      keep_stride: 4
      keep_above: 0.8
  fill_dagger3:
    init_from: fill_dagger2
    lr: 0.0001
    earlier_rollouts:
    - data/fill_rollouts
    - data/fill_rollouts2
    rollouts:
      out_dir: data/fill_rollouts3
      method: ehil_fill_lead
      scenes:
      - 1
      - 2
      - 3
      - 4
      - 5
      - 6
      - 7
      - 8
      - 9
      - 10
      - 11
      - 12
      - 13
      - 14
      - 15
      - 16
      - 17
      - 18
      - 19
      - 20
      trials_per_scene: 4
      seed_offset: 700
      keep_stride: 4
      keep_above: 0.8
      situations:
      - empty
      - initial
      - drink
      - ice
    augment:
      camera:
        rotate_deg: 5
        zoom:
        - 0.85
        - 1.05
        shift: 0.15
      jpeg:
        p: 0.5
        quality:
        - 20
        - 90
      noise:
        p: 0.5
        sigma:
        - 0.0
        - 12.0
  fill_dagger4:
    init_from: fill_dagger3
    lr: 0.0001
    earlier_rollouts:
    - data/fill_rollouts
    - data/fill_rollouts2
    - data/fill_rollouts3
    rollouts:
      out_dir: data/fill_rollouts4
      method: ehil_fill_ends_pour_dagger3
      scenes:
        draw: design
        first: 1100
        count: 80
      trials_per_scene: 2
      seed_offset: 800
      keep_stride: 4
      keep_above: 0.8
      situations:
      - empty
      - initial
    augment:
      camera:
        rotate_deg: 5
        zoom:
        - 0.85
        - 1.05
        shift: 0.15
      jpeg:
        p: 0.5
        quality:
        - 20
        - 90
      noise:
        p: 0.5
        sigma:
        - 0.0
        - 12.0
  fill_dagger5:
    init_from: fill_dagger4
    lr: 0.0001
    earlier_rollouts:
    - data/fill_rollouts
    - data/fill_rollouts2
    - data/fill_rollouts3
    - data/fill_rollouts4
    rollouts:
      out_dir: data/fill_rollouts5
      method: ehil_fill_tilt_on_dagger4
      scenes:
      - 1040
      - 1044
      - 1046
      - 1047
      - 1051
      - 1053
      - 1054
      - 1060
      - 1067
      - 1068
      - 1070
      - 1079
      - 1084
      - 1088
      - 1089
      - 1090
      - 1095
      - 1097
      - 1099
      - 1269
      - 1270
      - 1274
      - 1279
      - 1281
      - 1284
      - 1291
      - 1294
      - 1297
      - 1299
      - 1307
      - 1312
      - 1314
      - 1318
      - 1322
      - 1323
      - 1326
      - 1330
      - 1332
      - 1334
      - 1336
      - 1340
      - 1347
      - 1351
      - 1362
      - 1364
      - 1365
      - 1373
      - 1374
      - 1375
      - 1376
      - 1381
      - 1383
      - 1389
      - 1393
      - 1394
      - 1395
      - 1400
      - 1402
      - 1405
      - 1408
      - 1413
      - 1416
      - 1421
      - 1425
      - 1430
      - 1431
      - 1435
      - 1437
      - 1441
      - 1448
      - 1449
      - 1452
      - 1456
      - 1463
      - 1464
      - 1465
      - 1466
      - 1469
      - 1470
      - 1480
      trials_per_scene: 2
      seed_offset: 900
      keep_stride: 4
      keep_above: 0.8
      situations:
      - empty
      - initial
    augment:
      camera:
        rotate_deg: 5
        zoom:
        - 0.85
        - 1.05
        shift: 0.15
      jpeg:
        p: 0.5
        quality:
        - 20
        - 90
      noise:
        p: 0.5
        sigma:
        - 0.0
        - 12.0
trainer:
  _target_: lightning.Trainer
  accelerator: cpu
  devices: 1
  num_nodes: 1
  strategy: auto
  precision: 32-true
  deterministic: false
  log_every_n_steps: 20
  num_sanity_val_steps: 0
  enable_progress_bar: true
  enable_model_summary: false
method:
  name: ehil_fill_tilt_on
  algorithm: fill_paced_ehil
  fill_network: fill_dagger5
  rules:
    reckoned_stop:
      frames: 25
      band:
      - 0.3
      - 0.9
    lead_stop:
      lead_s: 0.4
    hold_back_f1:
      margin: 0.0
    state_from_fill: {}
    fill_stop:
      frames: 2
    slowing_onset:
      frames: 12
      omega: -0.0515
    tilt_back: {}
    tilt_on:
      frames: 12
deploy:
  alpha_quantile: 0.99
  tune:
    grid:
    - 0.0
    - 0.05
    - 0.1
    - 0.15
    - 0.2
    - 0.25
    - 0.3
    - 0.35
    - 0.4
    - 0.45
    splits:
    - test
    - heldout
    trace_episodes: 2
  bundle_dir: bundle
  methods:
  - ehil
  - bc
  - ehil_fill_tilt_on
  registered_model: ehil-pouring
evaluate:
  out_dir: data/online
  workers: 2
  seed: 50000
  videos_per_suite: 1
  suites:
  - success
  - adaptability
  - manipulability
  - robustness
  - drawn
  success:
    seen_scenes:
    - 17
    - 18
    - 19
    - 20
    unseen_scenes:
    - 21
    - 22
    - 23
    - 24
    trials_per_scene: 20
  adaptability:
    trials_per_case: 10
    cases:
    - case: C1
      scene: 17
      initial_state: 5
    - case: C2
      scene: 18
      initial_state: 2
    - case: C3
      scene: 19
      initial_state: 3
    - case: C4
      scene: 27
      initial_state: 2
    - case: C5
      scene: 7
      k1: 2
      k2: 3
      kind: drink
    - case: C6
      scene: 19
      k1: 3
      k2: 5
      kind: ice
    - case: C7
      scene: 31
      k1: 2
      k2: 3
      kind: drink
    - case: C8
      scene: 33
      k1: 3
      k2: 4
      kind: ice
  manipulability:
    trials_per_case: 5
    cases:
    - scene: 28
      goal_ml: 90
    - scene: 32
      goal_ml: 70
    - scene: 32
      goal_ml: 110
    - scene: 34
      goal_ml: 90
    - scene: 34
      goal_ml: 130
  drawn:
    draw: report
    scenes: 40
    trials_per_scene: 4
  ablation:
    out_dir: data/ablation
    suites:
    - success
    - adaptability
    - lambda
    methods: null
  rule_ablation:
    out_dir: data/rule_ablation
    method: ehil_fill_tilt_on
    beside:
    - ehil
    draw: design
    scenes: 40
    trials_per_scene: 4
    part_full:
    - case: A2
      initial_state: 2
    - case: A3
      initial_state: 3
    - case: B23
      kind: drink
      k1: 2
      k2: 3
    steep_source:
      first: 1260
      last: 1999
      above_rad: 1.19
      pours: 2
  lambda_ablation:
    lambdas:
    - 0.0
    - 0.1
    - 0.2
    - 0.3
    - 0.4
    scenes:
    - 21
    - 22
    - 23
    - 24
    trials_per_scene: 2
  robustness:
    scenes:
    - 17
    - 18
    - 19
    - 20
    - 21
    - 22
    - 23
    - 24
    perturbations:
    - none
    - lighting
    - camera_shift
    - mjpeg
    - auto_exposure
    - sensor_noise
    - frame_delay
    trials_per_case: 5
  diagnose:
    out_dir: data/diagnose
explain:
  out_dir: data/explain
  min_run: 3
  max_jump: 3
  roi:
  - 0.4
  - 0.3
  - 0.92
  - 1.0
  prediction:
    seed: 70000
    repeats: 1
    methods:
    - ehil
    - ehil_fill_tilt_on
    goal_quantile: 0.95
    rehearsals: 5
    rehearsal_seed: 72000
    tasks:
    - scene: 16
    - scene: 17
      initial_fill_fraction: 0.3
    - scene: 18
    - scene: 19
    - scene: 20
    - scene: 25
    - scene: 26
    - scene: 27
    - scene: 28
    - scene: 29
      perturbations:
      - camera_shift
    drawn:
      draw: report
      scenes: 40
  perturbations:
    scene: 20
    seed: 71000
    cases:
    - stirring_stick_milk
    - hand
    - plate
    - occluder
    frames: 3
  traces:
    graphs: 6
laboratory:
  hierarchy_dagger:
    out_dir: data/hierarchy_dagger
    rollouts:
      scenes:
      - 1
      - 2
      - 3
      - 4
      - 5
      - 6
      - 7
      - 8
      - 9
      - 10
      - 11
      - 12
      - 13
      - 14
      - 15
      - 16
      - 17
      - 18
      - 19
      - 20
      trials_per_scene: 4
      seed_offset: 900
      keep_stride: 4
      keep_above: 0.8
    epochs:
      phase: 2
      state: 2
    lr: 0.0001
    draws:
    - design
    - report
    suites:
    - success
  design_screen:
    out_dir: data/design_screen
    method: ehil_fill_tilt_on
    candidates:
    - ehil_fill_fast_stream
    beside:
    - ehil
    draws:
    - design
    - design_tables
    scenes: 40
    trials_per_scene: 4
  drawn_fill_round:
    out_dir: data/drawn_fill_round
    network: fill_dagger5
    rollouts:
      scenes:
      - 1487
      - 1488
      - 1489
      - 1490
      - 1498
      - 1500
      - 1502
      - 1503
      - 1509
      - 1511
      - 1515
      - 1520
      - 1525
      - 1526
      - 1527
      - 1530
      - 1531
      - 1532
      - 1536
      - 1540
      - 1542
      - 1545
      - 1552
      - 1553
      - 1559
      - 1561
      - 1565
      - 1567
      - 1568
      - 1572
      - 1577
      - 1579
      - 1580
      - 1596
      - 1597
      - 1601
      - 1608
      - 1612
      - 1616
      - 1617
      - 1621
      - 1624
      - 1626
      - 1628
      - 1631
      - 1632
      - 1634
      - 1636
      - 1638
      - 1639
      - 1641
      - 1642
      - 1644
      - 1650
      - 1651
      - 1661
      - 1665
      - 1666
      - 1676
      - 1677
      - 1681
      - 1684
      - 1693
      - 1694
      - 1696
      - 1700
      - 1704
      - 1706
      - 1708
      - 1713
      - 1715
      - 1717
      - 1726
      - 1728
      - 1734
      - 1744
      - 1745
      - 1749
      - 1754
      - 1758
      trials_per_scene: 2
      situations:
      - empty
      - initial
      seed_offset: 975
      keep_stride: 4
      keep_above: 0.8
    epochs: 2
    lr: 0.0001
    draws:
    - design
    suites: []
  act:
    network:
      chunk: 40
      d_model: 64
      heads: 4
      encoder_layers: 1
      decoder_layers: 1
      feedforward: 128
      dropout: 0.1
    epochs: 6
    loss: l1
    ensemble_m: 0.01
    lead: 20
  baselines:
    out_dir: data/baselines
    runs:
      success:
      - ehil
      - bc
      - bc_long_horizon
      - act
      adaptability:
      - bc
      - bc_long_horizon
      - act
      manipulability:
      - bc_long_horizon
      - act
      robustness:
      - bc_long_horizon
      - act
      drawn:
      - bc_long_horizon
      - act
  bc_long_horizon:
    horizon_s: 1.0
  bc_oracle_fill:
    out_dir: data/bc_oracle_fill
    horizon_s: 0.4
    beside:
    - bc
    - bc_long_horizon
    beside_dir: data/baselines
profile: default
