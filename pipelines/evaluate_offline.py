"""DVC stage `evaluate_offline`: the paper's Table III (F1/F2 accuracy, F3/BC MSE) on the
episode-held-out test split, per-scene breakdown and confusion matrices."""

import json
from pathlib import Path

from ehil.config import load_params
from ehil.evaluation.offline import evaluate_offline
from ehil.tracking import digest_files, stage_run
from ehil.training.stages import paths


def main() -> None:
    cfg = load_params()
    p = paths(cfg)
    plots = Path("plots")
    metrics = evaluate_offline(p["dataset"], p["labels"], p["models"], plots, train_stride=int(cfg.train.frame_stride))
    Path("metrics").mkdir(exist_ok=True)
    Path("metrics/offline.json").write_text(json.dumps(metrics, indent=2) + "\n")
    models = [p["models"] / k / "model.pt" for k in ("phase", "state", "action", "bc")]
    with stage_run("evaluate_offline", cfg, data_hash=digest_files([p["labels"] / "labels.parquet", *models])):
        import mlflow

        for split, row in metrics["table3"].items():
            mlflow.log_metrics({f"{split}_{k}": v for k, v in row.items()})
        mlflow.log_metric("state_test_errors_adjacent_fraction", metrics["state_test_errors_adjacent_fraction"])
        mlflow.log_metrics({f"test_scene{s}_{k}": v for s, row in metrics["per_scene_test"].items() for k, v in row.items()})
        for f in ("confusion_phase.png", "confusion_state.png", "offline_per_scene.csv"):
            mlflow.log_artifact(str(plots / f))
        mlflow.log_dict(metrics, "offline_metrics.json")
    print(json.dumps(metrics["table3"], indent=2))


if __name__ == "__main__":
    main()
