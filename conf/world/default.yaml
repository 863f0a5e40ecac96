# The pouring world (ehil.sim): camera and physics of the closed-loop bench.
resolution: [320, 240]  # width, height of the recorded video
video_codec: mp4v
physics:
  fps: 25
  substeps: 4
  discharge_coefficient: 0.6
  dribble_flow_ml_s: 2.0
  dribble_max_fraction: 0.6
  slosh_accel_threshold: 6.0
  slosh_gain: 0.008
  slosh_decay_s: 0.5
  surge_splash_fraction: 0.6
  theta_max_deg: 89.5
  time_limit_s: 40.0
  spill_tolerance_ml: 1.0
  success_fill: 0.9
  goal_tolerance_fraction: 0.125
