# The pipeline's configuration, in Hydra groups: the default profile. `dvc exp run` composes
# params.yaml from the config .dvc/config names (hydra.config_name: this one, or smoke.yaml or
# paper.yaml beside it); `dvc repro` reads the committed params.yaml, and tests/test_config.py
# checks that the two agree. Pick a profile with `python -m ehil.config --profile smoke`: it
# names smoke.yaml in .dvc/config.local, so a later `dvc exp run -S seed=1` stays smoke.
defaults:
  - _self_
  - world: default
  - data: default
  - model: default
  - train: default
  - trainer: default
  - method: ehil_fill_tilt_on  # the shipped method; the sweep picks others (method=ehil,bc,...)
  - deploy: default
  - evaluate: default
  - explain: default
  - laboratory: default
  - profile: default

seed: 0
mlflow:
  experiment: ehil

hydra:
  job:
    chdir: false  # stages read data/ relative to the project root
  run:
    dir: outputs/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}_${hydra.job.override_dirname}
  callbacks:
    mlflow_sweep_parent:
      _target_: ehil.tracking.SweepParentRun
