# Optimisation (paper: Adam, lr 1e-4, batch 20; the default profile trains faster on CPUs).
out_dir: models               # DVC outputs: models/<hierarchy>/model.pt
checkpoints_dir: checkpoints  # Lightning checkpoints, kept; a stopped training resumes from last.ckpt
batch_size: 64
lr: 1.0e-3
lr_schedule: cosine  # or constant (the paper)
weight_decay: 0.0
num_workers: 0
frame_stride: 8  # train on every 8th frame: neighbouring frames of a pour are nearly the same picture
augment:  # the world's per-episode nuisances: lighting level and tint, camera pose
  brightness: 0.2
  contrast: 0.2
  color: 0.1
  shift_px: 5
epochs:
  phase: 6
  state: 24  # F2 reads the fill level to 1/8 of the capacity: it needs the longest training
  state_target: 24  # F2 on the target's view (method ehil_target_view), as long as F2
  action: 30
  bc: 6
  fill: 6  # the fill network (method ehil_fill_stop), from the target-view F2's trunk
bc_horizon_s: 0.4  # BC's target: the tilt this far ahead (the tilt now is visible; the next pose is the action)
action_phases: [1, 2]  # F3 acts in pouring and slowing down (Algorithm 2); approach/leave use fixed velocities
fill:  # stage train_fill: the fill network of method ehil_fill_stop (V / V_all from the target's view)
  init_from: state_target  # its trunk starts as this network's (which already reads the fill there)
  frame_stride: 4  # twice F2's frames: the fill changes between frames F2 calls the same state
  lr: 3.0e-4
  top_fill: 0.8  # frames at least this full ...
  top_weight: 4.0  # ... weigh this much more in the loss: the stop is decided there
  consecutive_frames: 2  # the stop needs the fill read on this many frames in a row (one bad frame does not stop)
