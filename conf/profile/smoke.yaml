# @package _global_
# A few short, low-resolution episodes and a tiny network: for tests and CI.
profile: smoke
world:
  resolution: [160, 120]
data:
  episodes:
    seen_scenes: [1, 3, 9, 18]
    trials_per_seen_scene: 3
    unseen_scenes: [21, 28]
    trials_per_unseen_scene: 1
    pour_time_scale: 0.5
  ingest:
    resolution: [64, 48]
    min_good_episodes: 4
  target_view:
    resolution: [72, 50]
  label:
    train_scenes: [1, 3, 9, 18]
model:
  trunk:
    widths: [8, 16, 16, 32]
    stem_channels: 8
  phase_head: [32]
  state_head: [32, 16]
  action_head: [16, 8]
train:
  frame_stride: 4
  epochs:
    phase: 1
    state: 1
    state_target: 1
    action: 2
    bc: 1
    fill: 1
    fill_dagger: 1
    fill_dagger2: 1
    fill_dagger3: 1
    fill_dagger4: 1
    fill_dagger5: 1
  fill_dagger:
    rollouts:
      scenes: [18]
      trials_per_scene: 1
  fill_dagger2:
    rollouts:
      scenes: [18]
      trials_per_scene: 1
  fill_dagger3:
    rollouts:
      scenes: [18]
      trials_per_scene: 1
      situations: [ice]  # one rollout, in one of Table IV's situations
  fill_dagger4:
    rollouts:
      scenes: {draw: design, first: 1001, count: 1}  # the smoke design trials pour scene 1000
      trials_per_scene: 1
  fill_dagger5:
    rollouts:
      scenes: [1003]  # the next scene: round 4 pours 1001, the laboratory's round 1002
      trials_per_scene: 1
deploy:
  tune:
    grid: [0.0, 0.2, 0.4]
    trace_episodes: 1
evaluate:
  success:
    seen_scenes: [18]
    unseen_scenes: [21]
    trials_per_scene: 1
  adaptability:
    trials_per_case: 1
    cases:
      - {case: C2, scene: 18, initial_state: 2}
      - {case: C5, scene: 18, k1: 2, k2: 3, kind: drink}
  manipulability:
    trials_per_case: 1
    cases:
      - {scene: 28, goal_ml: 90}
  lambda_ablation:
    lambdas: [0.0, 0.3]
    scenes: [21]
    trials_per_scene: 1
  robustness:
    scenes: [21]
    perturbations: [none, camera_shift, frame_delay]
    trials_per_case: 1
  drawn:
    scenes: 1
    trials_per_scene: 1
  rule_ablation:
    scenes: 1
    trials_per_scene: 1
    steep_source: {last: 1285, pours: 1}
explain:
  prediction:
    rehearsals: 3
    drawn: {scenes: 1}
    tasks:
      - {scene: 18}
      - {scene: 21, perturbations: [camera_shift]}
  perturbations:
    scene: 18
    cases: [hand, occluder]
    frames: 1
  traces:
    graphs: 2
laboratory:
  design_screen:
    scenes: 1
    trials_per_scene: 1
  hierarchy_dagger:
    rollouts:
      scenes: [18]
      trials_per_scene: 1
    epochs: {phase: 1, state: 1}
  drawn_fill_round:
    rollouts: {scenes: [1002], trials_per_scene: 1}
    epochs: 1
    draws: [design]
    suites: []
  act:
    network: {chunk: 5, d_model: 16, heads: 2, encoder_layers: 1, decoder_layers: 1, feedforward: 32, dropout: 0.1}
    epochs: 1
    lead: 2
