"""DVC stage `train_state_target`: F2 on the target's view (data.target_view), initialised from F1,
for the method ehil_target_view."""

from ehil.training.cli import run_stage

if __name__ == "__main__":
    run_stage("train_state_target")
