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
laboratory:
  act:  # ACT's own sizes (Zhao et al. 2023: d 512, 8 heads, 4 encoder and 7 decoder layers)
    network: {chunk: 40, d_model: 512, heads: 8, encoder_layers: 4, decoder_layers: 7, feedforward: 3200, dropout: 0.1}
    epochs: 30  # as BC
trainer:
  accelerator: auto
