"""DVC stage `train_state`: F2, the pouring state classifier, initialised from F1."""

from ehil.training.cli import run_stage

if __name__ == "__main__":
    run_stage("train_state")
