"""DVC stage `train_action`: F3, omega from the frozen features f(.) of F2, computed once."""

from ehil.training.cli import run_stage

if __name__ == "__main__":
    run_stage("train_action")
