"""DVC stage `train_phase`: F1, the pouring phase classifier."""

from ehil.training.cli import run_stage

if __name__ == "__main__":
    run_stage("train_phase")
