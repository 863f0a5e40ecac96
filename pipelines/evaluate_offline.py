"""DVC stage `evaluate_offline`: the paper's Table III (F1/F2 accuracy, F3/BC MSE) on the
episode-held-out test split, per-scene breakdown and confusion matrices, for every network the
pipeline trains (every registered method's), whichever of them the bundle ships: its outputs do
not change with deploy.methods."""

import json
from pathlib import Path

from ehil.config import load_params, paths
from ehil.evaluation.offline import evaluate_offline
from ehil.policy.methods import configure, known_methods, networks_of, view_datasets
from ehil.tracking import digest_files, publish
from ehil.vocabulary import model_path

# Table III is what `dvc metrics show` lists; per scene figures are in breakdowns/offline.json.
HEADLINE = ("table3", "frames")


def main() -> None:
    cfg = load_params()
    configure(cfg)  # the config's method (with a run's overrides) in place of its preset file
    p = paths(cfg)
    plots = Path("plots")
    methods = known_methods()  # the paper's and every preset: every network the pipeline trains
    metrics = evaluate_offline(p["dataset"], p["labels"], p["models"], plots, methods, int(cfg.train.frame_stride),
                               views=view_datasets(cfg, methods))
    publish("evaluate_offline", cfg, metrics, metrics_name="offline",
            logged=("table3", "*_test_errors_adjacent_fraction", "per_scene_test"), metrics_artifact="offline_metrics.json",
            headline=HEADLINE,
            data_hash=digest_files([p["labels"] / "labels.parquet", *(model_path(p["models"], k) for k in networks_of(methods))]),
            artifacts=[*sorted(plots.glob("confusion_*.png")), plots / "offline_per_scene.csv"])
    print(json.dumps(metrics["table3"], indent=2))


if __name__ == "__main__":
    main()
