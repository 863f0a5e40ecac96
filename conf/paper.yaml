# The paper profile (the paper's demonstration set, 640x480, ResNet-34: a GPU machine) as a
# config DVC composes params.yaml from. Choose it with `python -m ehil.config --profile paper`
# (it sets hydra.config_name in .dvc/config.local): every `dvc exp run -S key=value` after it
# composes this profile, not the default.
defaults:
  - config
  - override profile: paper
  - _self_
