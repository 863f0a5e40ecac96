"""The laboratory's stage `baselines` (research/dvc.yaml, issue 36): the baselines a reviewer asks
for (the paper's EHIL and BC as they are, BC at its honest best, the ACT-style policy) on the
product's suites' trials, each suite with its methods (laboratory.baselines.runs), and how each
method's success pours ended (``ehil.evaluation.baselines``): the diagnosis of BC's underfills.
The figures of the methods a suite does not list are evaluate_online's on the same trials (a
trial's world seed is set by its scene and number, not by its method)."""

import sys
from pathlib import Path

from ehil.config import load_params, paths, to_dict
from ehil.evaluation.baselines import anatomy, table
from ehil.evaluation.online import SUITES, evaluate_models, per_method_runs, plan_trials, plot_success, summarise, summary_table
from ehil.policy.methods import networks_of
from ehil.sim.world import PhysicsConfig
from ehil.tracking import digest_files, publish
from ehil.vocabulary import model_path

HEADLINE = ("trials", "success.*.overall.rate")


def main(argv=None) -> None:
    cfg = load_params(overrides=list(sys.argv[1:] if argv is None else argv))
    p, b = paths(cfg), cfg.laboratory.baselines
    out, runs = Path(b.out_dir), {str(suite): list(ms) for suite, ms in b.runs.items()}
    for suite in runs:
        if suite not in SUITES:
            raise ValueError(f"laboratory.baselines.runs.{suite}: no such suite; one of {', '.join(SUITES)}")
    methods = list(dict.fromkeys(m for ms in runs.values() for m in ms))
    out.mkdir(parents=True, exist_ok=True)
    trials = [t for suite, ms in runs.items()
              for t in plan_trials(cfg.evaluate, int(cfg.data.label.n_states), suites=(suite,), methods=ms,
                                   adaptability_needs_graph=False)]
    records, traces, files = evaluate_models(cfg, p["models"], p["labels"], trials, methods, video_dir=out / "videos")
    records.to_csv(out / "trials.csv", index=False)
    traces.to_parquet(out / "traces.parquet", index=False)
    success = records[records.suite == "success"]
    limit = float(PhysicsConfig(**to_dict(cfg.world.physics)).time_limit_s)
    summary = {**summarise(records), "bundle_files_sha256": files,
               # how the success suite's pours ended, per method (BC's underfills: short of the fill, how)
               "pour_ends": anatomy(success, traces[traces.trial_id.isin(success.trial_id)], limit),
               "against_ehil": table(success).to_dict(orient="records") if "ehil" in runs.get("success", []) else [],
               "runs": runs}
    plots = Path("plots")
    summary_table(records).to_csv(plots / "baselines_success.csv", index=False)
    plot_success(records, plots / "baselines_success.png")

    publish("baselines", cfg, summary, metrics_name="baselines", metrics_artifact="baselines_metrics.json",
            headline=HEADLINE, inside=per_method_runs(summary, methods, "baselines"),
            data_hash=digest_files([model_path(p["models"], k) for k in networks_of(methods)]),
            artifacts=[out / "trials.csv", plots / "baselines_success.png", plots / "baselines_success.csv"])
    for row in summary["against_ehil"] or table(success).to_dict(orient="records"):
        print(row)


if __name__ == "__main__":
    main()
