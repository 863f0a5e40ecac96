# @package _global_
# The paper's setting: 640x480 camera and training input, ResNet-34 trunk, Adam at 1e-4, batch 20.
defaults:
  - override /model: resnet34
profile: paper
world:
  resolution: [640, 480]
data:
  episodes:
    trials_per_seen_scene: 4  # the paper's 80 demonstrations
  ingest:
    resolution: [640, 480]
train:
  batch_size: 20
  lr: 1.0e-4
  lr_schedule: constant
  frame_stride: 1
  epochs:
    phase: 20
    state: 30
    action: 50
    bc: 30
trainer:
  accelerator: auto
