"""DVC stage `episodes`: record the demonstration set in the pouring world.

Teleoperated trials in the seen scenes plus held-out demonstrations of the unseen scenes,
written in the episode format a real rig writes.
"""

import json

import mlflow

from ehil.config import load_params
from ehil.sim.record import record_demonstration_set, summarise_recordings
from ehil.tracking import publish


def main() -> None:
    cfg = load_params()
    summary = record_demonstration_set(cfg)
    metrics = summarise_recordings(summary, list(cfg.data.episodes.seen_scenes))
    publish("episodes", cfg, metrics,
            inside=lambda run: mlflow.log_table(summary, "recording_summary.json"))
    print(json.dumps(metrics, indent=2))


if __name__ == "__main__":
    main()
