# The pipeline's configuration, in Hydra groups. `dvc exp run` composes it into
# params.yaml (DVC's Hydra integration); `dvc repro` reads the committed
# params.yaml, and tests/test_config.py checks that the two agree.
# Pick a profile with `dvc exp run -S profile=smoke`.
defaults:
  - _self_
  - world: default
  - data: default
  - profile: default

seed: 0
mlflow:
  experiment: ehil
