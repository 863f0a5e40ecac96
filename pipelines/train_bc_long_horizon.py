"""The laboratory's stage `train_bc_long_horizon` (research/dvc.yaml): the paper's BC trained on the
tilt laboratory.bc_long_horizon.horizon_s ahead (method bc_long_horizon, issue 36)."""

from ehil.training.cli import run_stage

if __name__ == "__main__":
    run_stage("train_bc_long_horizon")
