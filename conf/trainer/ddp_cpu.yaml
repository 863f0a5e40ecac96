# DDP with two CPU processes (gloo): how the slow test exercises the multi-process path.
defaults:
  - default
accelerator: cpu
devices: 2
strategy: ddp
