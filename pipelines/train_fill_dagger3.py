"""DVC stage `train_fill_dagger3`: the fill network after a third round of data aggregation:
train_fill_dagger2's network trained on the demonstrations' frames and on all three rounds' frames
(stages aggregate_fill, aggregate_fill2 and aggregate_fill3, the third ehil_fill_lead's visits in
Table IV's situations too), and under other camera poses (train.fill_dagger3.augment), for the
method ehil_fill_lead_dagger3 and the variants after it."""

from ehil.training.cli import run_stage

if __name__ == "__main__":
    run_stage("train_fill_dagger3")
