"""DVC stage `train_bc`: the behaviour-cloning baseline, pixels to pouring angle end to end."""

from ehil.training.cli import run_stage

if __name__ == "__main__":
    run_stage("train_bc")
