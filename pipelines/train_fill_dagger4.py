"""DVC stage `train_fill_dagger4`: the fill network after a fourth round of data aggregation:
train_fill_dagger3's network trained on the demonstrations' frames and on all four rounds' frames
(stages aggregate_fill to aggregate_fill4, the fourth ehil_fill_stream_tilt's visits in Table IV's
situations too), for the method ehil_fill_stream_tilt_dagger4."""

from ehil.training.cli import run_stage

if __name__ == "__main__":
    run_stage("train_fill_dagger4")
