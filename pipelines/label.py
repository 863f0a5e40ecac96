"""DVC stage `label`: phases and states for every frame, the split, and the
demonstration statistics for deployment; dataset statistics to MLflow."""

import json
import sys
from pathlib import Path

from ehil.config import load_params
from ehil.data.inspect import plot_label_timelines
from ehil.data.label import LabelError, label_dataset
from ehil.tracking import digest_files, publish

# What `dvc metrics show` lists; frame and label counts are in breakdowns/label.json.
HEADLINE = ("episodes", "episodes_by_split", "rejected_by_reason", "qa_violations", "ingest")


def main() -> None:
    cfg = load_params()
    p = cfg.data.label
    dataset = Path(cfg.data.ingest.out_dir)
    try:
        result = label_dataset(dataset, p.out_dir, p.n_states, list(p.train_scenes), p.test_fraction,
                               p.spill_tolerance_ml, p.success_fill, p.flow_threshold_ml_s, p.bounds_quantile,
                               int(cfg.seed))
    except LabelError as e:
        sys.exit(f"label: {e}")
    quarantined = json.loads((dataset / "quarantine.json").read_text())
    ingest_metrics = {"episodes_quarantined": len(quarantined), "frames_ingested": int(len(result.labels))}
    metrics = {**result.metrics, "ingest": ingest_metrics}
    plots = Path("plots")
    plots.mkdir(exist_ok=True)
    used = result.labels[result.labels.split.isin(["train", "test"])]
    used.groupby(["split", "phase"]).size().rename("frames").reset_index().to_csv(plots / "phase_counts.csv", index=False)
    used.groupby(["split", "state"]).size().rename("frames").reset_index().to_csv(plots / "state_counts.csv", index=False)
    plot_label_timelines(dataset, result.labels, result.episodes, plots / "label_timelines.png")
    out = Path(p.out_dir)
    publish("label", cfg, metrics, headline=HEADLINE,
            data_hash=digest_files([dataset / "index.parquet", dataset / "episodes.json", dataset / "frames.npy"]),
            artifacts=[out / "episodes.csv", out / "deploy_stats.json", plots / "label_timelines.png",
                       dataset / "report.md", dataset / "quarantine.json",
                       *([out / "demonstrators.json"] if (out / "demonstrators.json").is_file() else [])])
    print(json.dumps(result.metrics, indent=2))


if __name__ == "__main__":
    main()
