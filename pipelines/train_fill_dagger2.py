"""DVC stage `train_fill_dagger2`: the fill network after a second round of data aggregation:
train_fill_dagger's network trained on the demonstrations' frames and on both rounds' frames (stages
aggregate_fill and aggregate_fill2, the second ehil_fill_reckon's visits), for the method
ehil_fill_reckon_dagger2."""

from ehil.training.cli import run_stage

if __name__ == "__main__":
    run_stage("train_fill_dagger2")
