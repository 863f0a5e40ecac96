"""DVC stage `diagnose`: where closed-loop pours fail. A ladder of controllers on the success
suite's own trials (the simulated operator, EHIL with oracle perception, with the true state or
the true phase only, EHIL, BC), each rate with n and a 95 % interval, and per scene and
container shape F2's accuracy at the top states, the delay of 'slowing down' and the final
fill. The oracle rungs read the world's ground truth: diagnostics, never exported."""

import sys
from pathlib import Path

from ehil.policy.methods import configure
from ehil.config import load_params, paths
from ehil.evaluation.diagnose import diagnose, ladder_table, plot_ladder
from ehil.tracking import publish

# metrics/diagnose.json (`dvc metrics show metrics/diagnose.json`); per scene, per shape and per rung counts are in
# breakdowns/diagnose.json.
HEADLINE = ("rungs.*.seen.rate", "rungs.*.unseen.rate", "rungs.*.overall.rate", "slow_fill")


def main() -> None:
    cfg = load_params(overrides=sys.argv[1:])
    configure(cfg)  # the config's method (with a run's overrides) in place of its preset file
    p = paths(cfg)
    out = Path(cfg.evaluate.diagnose.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    records, traces, delays, summary = diagnose(cfg, p["models"], p["labels"], cfg.data.ingest.out_dir,
                                                cfg.evaluate.out_dir, Path("plots/offline_predictions.parquet"))
    records.to_csv(out / "ladder_trials.csv", index=False)
    traces.to_parquet(out / "oracle_traces.parquet", index=False)
    delays.to_csv(out / "slowing_delays.csv", index=False)
    plots = Path("plots")
    table = ladder_table(summary)
    table.to_csv(plots / "diagnose_ladder.csv", index=False)
    plot_ladder(table, plots / "diagnose_ladder.png")
    publish("diagnose", cfg, summary, logged=("rungs", "slow_fill"),
            headline=HEADLINE,
            artifacts=[out / "ladder_trials.csv", out / "slowing_delays.csv", plots / "diagnose_ladder.png",
                       plots / "diagnose_ladder.csv"])
    for rung, r in summary["rungs"].items():
        o = r["overall"]
        print(f"{rung:13s} {o['successes']}/{o['trials']} = {o['rate']:.2f} [{o['ci95'][0]:.2f}, {o['ci95'][1]:.2f}]"
              f"{'  (diagnostic)' if r['diagnostic'] else ''}")
    for method, f in summary["fill_reading"].items():  # the fill network in the closed loop, >= 80 % full
        said = [f"{case} bias {f[case]['bias_pts']:+.1f} pts, MAE {f[case]['mae_pts']:.1f}" if f[case]["steps"]
                else f"{case}: no step at least 80 % full" for case in ("seen", "unseen")]
        print(f"{method} fill reading - truth (diagnostic): {'; '.join(said)}")


if __name__ == "__main__":
    main()
