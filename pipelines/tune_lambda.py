"""DVC stage `tune_lambda`: replay demonstrations not trained on through F1/F2 with B(.) for
each lambda of the grid; choose lambda; plot the state traces per lambda (paper Fig. 8)."""

import json
import sys
from pathlib import Path

from ehil.config import load_params
from ehil.deploy.constraints import limits_from_labels
from ehil.evaluation.lambda_tuning import plot_traces, replay_probabilities, tune_lambda
from ehil.tracking import digest_files, stage_run
from ehil.training.stages import paths


def main() -> None:
    cfg = load_params(overrides=sys.argv[1:])
    p, tune = paths(cfg), cfg.deploy.tune
    limits = limits_from_labels(p["labels"], cfg.deploy.alpha_quantile)
    replayed = replay_probabilities(p["dataset"], p["labels"], p["models"], list(tune.splits))
    grid = [float(v) for v in tune.grid]
    result, per_episode = tune_lambda(replayed, limits, grid)
    plots = Path("plots")
    plots.mkdir(exist_ok=True)
    table = per_episode.groupby("lambda")[["accuracy", "state_accuracy", "premature", "skipped", "lag_s"]].mean()
    table.reset_index().to_csv(plots / "lambda_grid.csv", index=False)
    episodes = sorted(replayed.episode_id.unique())[: int(tune.trace_episodes)]
    plot_traces(replayed, limits, grid, episodes, plots / "lambda_traces.png")
    Path("metrics").mkdir(exist_ok=True)
    Path("metrics/tune_lambda.json").write_text(json.dumps(result, indent=2) + "\n")
    models = [p["models"] / k / "model.pt" for k in ("phase", "state")]
    with stage_run("tune_lambda", cfg, data_hash=digest_files([p["labels"] / "labels.parquet", *models])):
        import mlflow

        for i, lam in enumerate(grid):  # one step per grid point: MLflow draws the curves against lambda
            row = result["grid"][f"{lam:g}"]
            mlflow.log_metrics({f"grid_{k}": v for k, v in row.items() if v == v}, step=i)
        mlflow.log_metrics({"lambda": result["lambda"], "per_scene_accuracy_gain": result["per_scene_accuracy_gain"]})
        mlflow.log_artifact(str(plots / "lambda_traces.png"))
        mlflow.log_artifact(str(plots / "lambda_grid.csv"))
        mlflow.log_dict(result, "tune_lambda.json")
    print(f"lambda = {result['lambda']:g} (per-scene choice gains {100 * result['per_scene_accuracy_gain']:.2f} pp)")


if __name__ == "__main__":
    main()
