"""DVC stage `evaluate_online`: EHIL and BC closed loop in the pouring world from camera frames
(success on seen/unseen scenes, adaptability, manipulability, lambda ablation), each rate
with its trials and a 95 % interval. The networks run from a bundle exported by the same
code as the `export` stage, so what is evaluated is what is shipped."""

import json
import re
import sys
from pathlib import Path

from ehil.config import load_params
from ehil.evaluation.online import evaluate_models, plan_trials, plot_success, summarise, summary_table
from ehil.tracking import digest_files, flatten, stage_run
from ehil.training.stages import paths


def main() -> None:
    cfg = load_params(overrides=sys.argv[1:])
    p, ev = paths(cfg), cfg.evaluate
    lam = json.loads(Path("metrics/tune_lambda.json").read_text())["lambda"]
    out = Path(ev.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    trials = plan_trials(ev, int(cfg.data.label.n_states))
    records, traces, files = evaluate_models(cfg, p["models"], p["labels"], lam, trials, video_dir=out / "videos")
    records.to_csv(out / "trials.csv", index=False)
    traces.to_parquet(out / "traces.parquet", index=False)
    summary = {**summarise(records), "lambda": lam, "bundle_files_sha256": files}
    Path("metrics").mkdir(exist_ok=True)
    Path("metrics/online.json").write_text(json.dumps(summary, indent=2) + "\n")
    plots = Path("plots")
    summary_table(records).to_csv(plots / "online_success.csv", index=False)
    plot_success(records, plots / "online_success.png")
    models = [p["models"] / k / "model.pt" for k in ("phase", "state", "action", "bc")]
    with stage_run("evaluate_online", cfg, data_hash=digest_files(models)):
        import mlflow

        nums = {k: v for k, v in flatten({k: v for k, v in summary.items() if k != "bundle_files_sha256"}).items()
                if isinstance(v, (int, float)) and not isinstance(v, bool)}
        mlflow.log_metrics({re.sub(r"[^\w./ -]", "_", k): float(v) for k, v in nums.items()})
        mlflow.log_artifact(str(out / "trials.csv"))
        mlflow.log_artifact(str(plots / "online_success.png"))
        mlflow.log_artifact(str(plots / "online_success.csv"))
        mlflow.log_dict(summary, "online_metrics.json")
        for video in sorted((out / "videos").glob("*.mp4")):
            mlflow.log_artifact(str(video), "videos")
    s = summary.get("success", {})
    for method, r in s.items():
        print(f"{method}: seen {r['seen']['successes']}/{r['seen']['trials']}, "
              f"unseen {r['unseen']['successes']}/{r['unseen']['trials']}, failures {r['failures']}")


if __name__ == "__main__":
    main()
