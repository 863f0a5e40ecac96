# The pouring world (ehil.sim): camera and physics of the closed-loop bench.
resolution: [320, 240]  # width, height of the recorded video
video_codec: mp4v
physics:  # ehil.sim.world.PhysicsConfig; docs/world.md gives each parameter's source
  fps: 25
  substeps: 4
  discharge_coefficient: 0.6
  dribble_flow_ml_s: 2.0
  dribble_max_fraction: 0.6
  kinematic_viscosity_m2_s: 1.0e-6
  slosh_breaking_steepness: 0.218
  theta_max_deg: 90.0
  trickle_ml_s: 0.5
  hold_end_s: 2.0
  puddle_depth_mm: 3.0
  time_limit_s: 40.0
  spill_tolerance_ml: 1.0
  success_fill: 0.9
  goal_tolerance_fraction: 0.125
