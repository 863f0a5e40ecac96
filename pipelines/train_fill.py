"""DVC stage `train_fill`: the fill network (the target's fill V / V_all from the target's view,
data.target_view), its trunk from the target-view F2's, for the method ehil_fill_stop."""

from ehil.training.cli import run_stage

if __name__ == "__main__":
    run_stage("train_fill")
