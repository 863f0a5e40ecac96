# The paper's feature extractor: ResNet-34's trunk, 33 convolutions.
trunk:
  widths: [64, 128, 256, 512]
  blocks: [3, 4, 6, 3]
  stem_channels: 64
  stem_kernel: 7
phase_head: [256]
state_head: [256, 128]
shared_layers: 1
action_head: [128, 64]
dropout: 0.0
