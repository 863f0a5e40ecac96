"""DVC stage `evaluate_online`: the bundle's methods (deploy.methods: EHIL, BC, the shipped preset)
closed loop in the pouring world from camera frames (evaluate.suites: success on seen and unseen
scenes, adaptability, manipulability, robustness to a lighting and a camera pose no recording has),
each rate with its trials and a 95 % interval. The networks run from a bundle exported by the same
code as the `export` stage, with the lambda tune_lambda chose, so what is evaluated is what is shipped.

``python pipelines/evaluate_online.py ablation`` is the laboratory's stage `ablation`
(research/dvc.yaml): every method (evaluate.ablation.methods) on the same trials of its suites
(evaluate.ablation.suites, the lambda ablation among them), into its own folder and files."""

import sys
from pathlib import Path

from ehil.config import load_params, paths
from ehil.evaluation.lambda_tuning import read_tuned_lambda
from ehil.evaluation.online import evaluate_models, per_method_runs, plan_trials, plot_success, summarise, summary_table
from ehil.policy.methods import configure, known_methods, networks_of
from ehil.tracking import digest_files, publish
from ehil.vocabulary import model_path

# The pipeline's one DVC metrics file (what `dvc metrics show` and `dvc exp show` list, and the `dvc repro`
# run's online figures): each method's overall success, three columns that fit a terminal. Seen and unseen,
# every case, trials, intervals, per scene, failures and checksums are in breakdowns/online.json and on the
# stage's MLflow run (every other stage's metrics/<stage>.json is a plain output: tests/test_pipeline.py).
HEADLINE = ("success.*.overall.rate",)
# The laboratory's ablation runs every method: its headline is each one's overall success and EHIL against lambda,
# named ablation.success.<method>.overall.rate (`dvc metrics show metrics/ablation.json`).
ABLATION_HEADLINE = ("trials", "success.*.overall.rate", "lambda_ablation.*.rate")


def main(argv=None) -> None:
    argv = list(sys.argv[1:] if argv is None else argv)
    stage = argv.pop(0) if argv and argv[0] == "ablation" else "evaluate_online"
    cfg = load_params(overrides=argv)
    configure(cfg)  # the config's method (with a run's overrides) in place of its preset file
    p, ev = paths(cfg), cfg.evaluate
    if stage == "ablation":
        a = ev.ablation
        out, name, suites = Path(a.out_dir), "ablation", tuple(a.suites)
        methods = list(a.methods) if a.get("methods") else known_methods(laboratory=True)
    else:
        out, name, suites, methods = Path(ev.out_dir), "online", tuple(ev.suites), list(cfg.deploy.methods)
    out.mkdir(parents=True, exist_ok=True)
    trials = plan_trials(ev, int(cfg.data.label.n_states), suites=suites, methods=methods)
    records, traces, files = evaluate_models(cfg, p["models"], p["labels"], trials, methods, video_dir=out / "videos")
    records.to_csv(out / "trials.csv", index=False)
    traces.to_parquet(out / "traces.parquet", index=False)
    summary = {**summarise(records), "lambda": read_tuned_lambda(p["models"]), "bundle_files_sha256": files}
    plots = Path("plots")
    summary_table(records).to_csv(plots / f"{name}_success.csv", index=False)
    plot_success(records, plots / f"{name}_success.png")
    videos = [(v, "videos") for v in sorted((out / "videos").glob("*.mp4"))]
    headline = ABLATION_HEADLINE if stage == "ablation" else HEADLINE
    publish(stage, cfg, summary, metrics_name=name, metrics_artifact=f"{name}_metrics.json", headline=headline,
            inside=per_method_runs(summary, methods, name),
            data_hash=digest_files([model_path(p["models"], k) for k in networks_of(methods)]),
            artifacts=[out / "trials.csv", plots / f"{name}_success.png", plots / f"{name}_success.csv", *videos])
    for method, r in summary.get("success", {}).items():
        print(f"{method}: seen {r['seen']['successes']}/{r['seen']['trials']}, "
              f"unseen {r['unseen']['successes']}/{r['unseen']['trials']}, failures {r['failures']}")


if __name__ == "__main__":
    main()
