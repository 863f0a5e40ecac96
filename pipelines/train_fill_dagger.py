"""DVC stage `train_fill_dagger`: the fill network after one round of data aggregation: train_fill's
network trained on the demonstrations' frames and on the frames ehil_fill_stop visited in the world
(stage aggregate_fill), for the method ehil_fill_dagger."""

from ehil.training.cli import run_stage

if __name__ == "__main__":
    run_stage("train_fill_dagger")
