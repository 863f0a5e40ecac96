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
    action: 2
    bc: 1
