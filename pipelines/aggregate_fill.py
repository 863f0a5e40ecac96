"""DVC stages `aggregate_fill@1` to `@4`: a round of data aggregation (DAgger) for the fill
network. The round's method pours in the world: rounds 1-3 on the training scenes (round 1:
ehil_fill_stop; round 2: ehil_fill_reckon on round 1's network; round 3: ehil_fill_lead on round
2's, in Table IV's situations too); round 4 the shipped rules on round 3's network, in drawn scenes
of the design draw (ehil_fill_ends_pour_dagger3). The target's view of every state it visits
(every 4th step, and every step at least 80 % full) is kept with the target's true fill, which a
scale reads on a rig (train.<network>.rollouts). Stages train_fill_dagger@1 to @4 train on them.
``python pipelines/aggregate_fill.py [aggregate_fill2|...|aggregate_fill5] [overrides...]``."""

import sys

from ehil.config import load_params, paths
from ehil.evaluation.aggregate import ROUNDS, aggregate_round
from ehil.policy.methods import configure, get_method
from ehil.tracking import digest_files, publish
from ehil.vocabulary import lambda_path, model_path

HEADLINE = ("rollouts.rate", "rollouts.trials", "frames", "frames_above_top", "reading_bias_pts_above_top",
            "reading_mae_pts_above_top")


def main(argv=None) -> None:
    argv = list(sys.argv[1:] if argv is None else argv)
    stage = argv.pop(0) if argv and argv[0] in ROUNDS else "aggregate_fill"
    network = ROUNDS[stage]
    cfg = load_params(overrides=argv)
    configure(cfg)  # the config's method (with a run's overrides) in place of its preset file
    p = paths(cfg)
    records, index, summary = aggregate_round(cfg, p["models"], p["labels"], network)
    out = cfg.train[network].rollouts.out_dir
    records.to_csv(f"{out}/rollouts.csv", index=False)
    read = [p["labels"] / "labels.parquet", lambda_path(p["models"]),
            *(model_path(p["models"], k) for k in get_method(summary["method"]).networks)]
    publish(stage, cfg, summary, headline=HEADLINE, artifacts=[f"{out}/rollouts.csv"], data_hash=digest_files(read))
    r = summary["rollouts"]
    read = (f", where the network read {summary['reading_bias_pts_above_top']:+.1f} pts off on average "
            f"(MAE {summary['reading_mae_pts_above_top']:.1f})" if summary["frames_above_top"] else
            ": no reading there to score")
    print(f"round {summary['round']}, {summary['method']}: {r['successes']}/{r['trials']} rollouts poured; "
          f"{summary['frames']} frames kept, {summary['frames_above_top']} at least {100 * summary['top_fill']:.0f} % "
          f"full{read}")


if __name__ == "__main__":
    main()
