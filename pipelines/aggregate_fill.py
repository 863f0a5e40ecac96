"""DVC stage `aggregate_fill`: one round of data aggregation (DAgger) for the fill network. The
method ehil_fill_stop pours on the training scenes in the world; the target's view of every state
it visits (every 4th step, and every step at least 80 % full) is kept with the target's true fill,
which a scale reads on a rig (train.fill_dagger.rollouts). Stage train_fill_dagger trains on them."""

import sys

from ehil.config import load_params, paths
from ehil.evaluation.aggregate import aggregate_round
from ehil.tracking import digest_files, publish
from ehil.vocabulary import lambda_path, model_path

HEADLINE = ("rollouts.rate", "rollouts.trials", "frames", "frames_above_top", "reading_bias_pts_above_top",
            "reading_mae_pts_above_top")


def main() -> None:
    cfg = load_params(overrides=sys.argv[1:])
    p = paths(cfg)
    records, index, summary = aggregate_round(cfg, p["models"], p["labels"])
    out = cfg.train.fill_dagger.rollouts.out_dir
    records.to_csv(f"{out}/rollouts.csv", index=False)
    publish("aggregate_fill", cfg, summary, headline=HEADLINE, artifacts=[f"{out}/rollouts.csv"],
            data_hash=digest_files([p["labels"] / "labels.parquet", lambda_path(p["models"]),
                                    *(model_path(p["models"], k) for k in ("phase", "state", "action", "fill"))]))
    r = summary["rollouts"]
    print(f"{summary['method']}: {r['successes']}/{r['trials']} rollouts poured; {summary['frames']} frames kept, "
          f"{summary['frames_above_top']} at least {100 * summary['top_fill']:.0f} % full, where the network read "
          f"{summary['reading_bias_pts_above_top']:+.1f} pts off on average (MAE {summary['reading_mae_pts_above_top']:.1f})")


if __name__ == "__main__":
    main()
