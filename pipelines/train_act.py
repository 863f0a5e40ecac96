"""The laboratory's stage `train_act` (research/dvc.yaml): the ACT-style baseline (method act),
frames to a chunk of tilts, in Lightning (issue 36; the default `dvc repro` does not train it)."""

from ehil.training.cli import run_stage

if __name__ == "__main__":
    run_stage("train_act")
