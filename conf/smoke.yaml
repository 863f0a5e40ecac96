# The smoke profile (a few short, low-resolution episodes, a tiny network: tests and CI) as a
# config DVC composes params.yaml from. Choose it with `python -m ehil.config --profile smoke`
# (it sets hydra.config_name in .dvc/config.local): every `dvc exp run -S key=value` after it
# composes this profile, not the default.
defaults:
  - config
  - override profile: smoke
  - _self_
