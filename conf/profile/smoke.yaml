# @package _global_
# A few short, low-resolution episodes: for tests and CI.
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
