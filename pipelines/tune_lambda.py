"""DVC stage `tune_lambda`: replay demonstrations not trained on through F1/F2 with B(.) for
each lambda of the grid; choose lambda and write it beside the networks (models/lambda.json);
plot the state traces per lambda (paper Fig. 8)."""

import sys
from pathlib import Path

import mlflow

from ehil.config import load_params, paths
from ehil.evaluation.lambda_tuning import plot_traces, tune_and_write
from ehil.tracking import digest_files, publish
from ehil.vocabulary import model_path

# The tuned lambda is what `dvc metrics show` lists; the grid and per-scene choices are in breakdowns/tune_lambda.json.
HEADLINE = ("lambda", "episodes", "per_scene_accuracy_gain")


def main() -> None:
    cfg = load_params(overrides=sys.argv[1:])
    p, tune = paths(cfg), cfg.deploy.tune
    result, per_episode, replayed, limits = tune_and_write(cfg, p["models"])
    grid = [float(v) for v in tune.grid]
    plots = Path("plots")
    plots.mkdir(exist_ok=True)
    table = per_episode.groupby("lambda")[["accuracy", "state_accuracy", "premature", "skipped", "lag_s"]].mean()
    table.reset_index().to_csv(plots / "lambda_grid.csv", index=False)
    episodes = sorted(replayed.episode_id.unique())[: int(tune.trace_episodes)]
    plot_traces(replayed, limits, grid, episodes, plots / "lambda_traces.png")

    def log_grid(run):  # one step per grid point: MLflow draws the curves against lambda
        for i, lam in enumerate(grid):
            row = result["grid"][f"{lam:g}"]
            mlflow.log_metrics({f"tune_lambda.grid.{k}": v for k, v in row.items() if v == v}, step=i)  # a curve over the grid

    publish("tune_lambda", cfg, result, headline=HEADLINE, inside=log_grid,
            logged=("lambda", "per_scene_accuracy_gain"),
            data_hash=digest_files([p["labels"] / "labels.parquet", *(model_path(p["models"], k) for k in ("phase", "state"))]),
            artifacts=[plots / "lambda_traces.png", plots / "lambda_grid.csv"])
    print(f"lambda = {result['lambda']:g} (per-scene choice gains {100 * result['per_scene_accuracy_gain']:.2f} pp)")


if __name__ == "__main__":
    main()
