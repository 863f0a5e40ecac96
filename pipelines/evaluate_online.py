"""DVC stage `evaluate_online`: the bundle's methods (deploy.methods: EHIL, BC, variants) closed loop in the pouring world from camera frames
(success on seen/unseen scenes, adaptability, manipulability, lambda ablation, robustness to a
lighting and a camera pose no recording has), each rate
with its trials and a 95 % interval. The networks run from a bundle exported by the same
code as the `export` stage, with the lambda tune_lambda chose, so what is evaluated is what
is shipped."""

import sys
from pathlib import Path

import mlflow

from ehil.config import load_params, paths
from ehil.evaluation.lambda_tuning import read_tuned_lambda
from ehil.evaluation.online import evaluate_models, method_figures, plan_trials, plot_success, summarise, summary_table
from ehil.policy.methods import configure, get_method, networks_of
from ehil.tracking import child_run, digest_files, numbers, publish
from ehil.vocabulary import model_path

# What `dvc metrics show` lists; per scene, per case, failures and checksums are in breakdowns/online.json.
HEADLINE = ("trials", "lambda", "success.*.seen.rate", "success.*.unseen.rate", "success.*.overall.rate",
            "success.*.overall.trials", "adaptability.*.*.rate", "manipulability.*.*.rate", "lambda_ablation.*.rate",
            "robustness.*.*.rate")


def per_method_runs(summary: dict, methods):
    """One child run per method under the stage's run, its figures named as a sweep job's
    (success.seen.rate, ...) and its params as a sweep job's method (``Method.params``): the
    MLflow UI charts EHIL against BC across them and lists how the variants differ."""
    def inside(run):
        for method in methods:
            with child_run(method, tags={"method": method, "ehil.kind": "method"}):
                mlflow.log_params(get_method(method).params())
                mlflow.log_metrics(numbers(method_figures(summary, method)))
    return inside


def main() -> None:
    cfg = load_params(overrides=sys.argv[1:])
    configure(cfg)  # the config's method (with a run's overrides) in place of its preset file
    p, ev = paths(cfg), cfg.evaluate
    out = Path(ev.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    methods = list(cfg.deploy.methods)
    trials = plan_trials(ev, int(cfg.data.label.n_states), methods=methods)
    records, traces, files = evaluate_models(cfg, p["models"], p["labels"], trials, methods, video_dir=out / "videos")
    records.to_csv(out / "trials.csv", index=False)
    traces.to_parquet(out / "traces.parquet", index=False)
    summary = {**summarise(records), "lambda": read_tuned_lambda(p["models"]), "bundle_files_sha256": files}
    plots = Path("plots")
    summary_table(records).to_csv(plots / "online_success.csv", index=False)
    plot_success(records, plots / "online_success.png")
    videos = [(v, "videos") for v in sorted((out / "videos").glob("*.mp4"))]
    publish("evaluate_online", cfg, summary, metrics_name="online", metrics_artifact="online_metrics.json",
            headline=HEADLINE, inside=per_method_runs(summary, methods),
            scalars=numbers({k: v for k, v in summary.items() if k != "bundle_files_sha256"}),
            data_hash=digest_files([model_path(p["models"], k) for k in networks_of(methods)]),
            artifacts=[out / "trials.csv", plots / "online_success.png", plots / "online_success.csv", *videos])
    for method, r in summary.get("success", {}).items():
        print(f"{method}: seen {r['seen']['successes']}/{r['seen']['trials']}, "
              f"unseen {r['unseen']['successes']}/{r['unseen']['trials']}, failures {r['failures']}")


if __name__ == "__main__":
    main()
