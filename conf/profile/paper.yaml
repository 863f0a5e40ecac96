# @package _global_
# The paper's setting: 640x480 camera and training input, 80 demonstrations.
profile: paper
world:
  resolution: [640, 480]
data:
  ingest:
    resolution: [640, 480]
