# Data stages: record demonstrations (episodes), ingest them, label them.
episodes:
  out_dir: data/episodes
  seen_scenes: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20]
  trials_per_seen_scene: 16  # four times the paper's 80 demonstrations: more pours beat more frames of each (see README)
  unseen_scenes: [21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34]
  trials_per_unseen_scene: 2  # held-out demonstrations for lambda tuning and failure prediction
  operators: 3
  pour_time_scale: 1.0
  workers: 2
ingest:
  input_dir: data/episodes  # any folder of episodes in the documented format
  out_dir: data/dataset
  fps: 25
  resolution: [128, 96]  # training resolution (width, height)
  min_good_episodes: 20  # fail the stage if fewer episodes pass validation
  workers: 2
label:
  out_dir: data/labelled
  n_states: 8  # N; the paper's scene 28 example: 150 ml in k = V_all / N steps, s = 0..N+1
  train_scenes: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20]
  test_fraction: 0.2  # by episode, within the train scenes
  spill_tolerance_ml: 1.0
  success_fill: 0.9
  flow_threshold_ml_s: 0.5  # drink counts as coming out / flowing in above this
  bounds_quantile: 0.0  # 0: min/max of the demonstrations, as in the paper
