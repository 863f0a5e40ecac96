"""DVC stage `episodes`: record the demonstration set in the pouring world.

80 teleoperated trials in scenes 1-20 (four each) plus held-out demonstrations
of the unseen scenes 21-34, written in the episode format a real rig writes.
"""

import json
from pathlib import Path

from ehil.config import load_params
from ehil.sim.record import record_demonstration_set
from ehil.tracking import stage_run


def main() -> None:
    cfg = load_params()
    summary = record_demonstration_set(cfg)
    seen = summary[summary.scene.isin(list(cfg.data.episodes.seen_scenes))]
    metrics = {
        "episodes": int(len(summary)),
        "frames": int(summary.frames.sum()),
        "teleop_success_rate_seen": float(seen.success.mean()) if len(seen) else float("nan"),
        "teleop_success_rate_all": float(summary.success.mean()),
        "teleop_failures": {str(k): int(v) for k, v in summary.failure_causes[~summary.success].value_counts().items()},
    }
    Path("metrics").mkdir(exist_ok=True)
    Path("metrics/episodes.json").write_text(json.dumps(metrics, indent=2) + "\n")
    with stage_run("episodes", cfg) as _:
        import mlflow

        mlflow.log_metrics({k: v for k, v in metrics.items() if isinstance(v, (int, float))})
        mlflow.log_table(summary, "recording_summary.json")
    print(json.dumps(metrics, indent=2))


if __name__ == "__main__":
    main()
