# The networks (ehil.models). Default: a narrow, one-block-per-stage residual trunk
# that trains on 2 CPU cores in minutes; the paper profile uses model=resnet34.
trunk:
  widths: [16, 32, 64, 128]
  blocks: [1, 1, 1, 1]
  stem_channels: 16
  stem_kernel: 5
phase_head: [128]      # F1's fully connected layers
state_head: [128, 64]  # F2: more fully connected layers than F1
shared_layers: 1       # f(.) = F2's trunk + this many of its FC layers; F3 reads f(.)
action_head: [64, 32]  # F3, and BC's head after its own trunk
dropout: 0.0
