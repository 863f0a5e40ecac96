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
target_view:  # F2's view of the target (method ehil_target_view): the target's region at about the camera's resolution
  out_dir: data/dataset_target_view  # stage ingest_target_view: the same episodes, frames and index as ingest's
  # x0, y0, x1, y1 as fractions of the frame. The rig's fixed camera (ehil.sim.render: it sees x -0.16..0.10 m,
  # y -0.015..0.18 m of the camera plane, the target standing at x = 0 on the table, y = 0): x -0.065..0.065 m
  # and y -0.01..0.08 m, the widest target (4.7 cm rim radius) with 1.6 cm to spare, the tallest (6.7 cm with
  # its base) and 1.3 cm of the stream above it. A real rig sets the box of its own camera.
  box: [0.365, 0.513, 0.865, 0.974]
  resolution: [144, 100]  # the 320x240 camera gives 160x111 pixels there: 2.3x the linear resolution of 128x96
label:
  out_dir: data/labelled
  n_states: 8  # N; the paper's scene 28 example: 150 ml in k = V_all / N steps, s = 0..N+1
  train_scenes: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20]
  test_fraction: 0.2  # by episode, within the train scenes
  spill_tolerance_ml: 1.0
  success_fill: 0.9
  flow_threshold_ml_s: 0.5  # drink counts as coming out / flowing in above this
  bounds_quantile: 0.0  # 0: min/max of the demonstrations, as in the paper
