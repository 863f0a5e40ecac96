"""What each training stage's entry point runs: one MLflow run holding the resolved config,
per-epoch metrics, the trained network, its training curves and the checkpoint."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from ehil.config import load_params
from ehil.plotting import pyplot, save_figure
from ehil.tracking import data_hash, log_to_parent, numbers, stage_run, write_metrics
from ehil.training.stages import STAGES, epoch_history, is_rank_zero, stage_dataset

CURVES = ("train_", "val_")  # the metrics a training's curves draw


def curve_series(history: list[dict]) -> dict[str, tuple[list[int], list[float]]]:
    """Per metric, (epochs counted from 1, values) from a training's per-epoch history."""
    series: dict[str, tuple[list[int], list[float]]] = {}
    for h in sorted(history, key=lambda h: h["epoch"]):
        for k, v in h["metrics"].items():
            if k.startswith(CURVES):
                xs, ys = series.setdefault(k, ([], []))
                xs.append(int(h["epoch"]) + 1)
                ys.append(float(v))
    return series


def log_history(run_id: str, history: list[dict], client=None) -> None:
    """Log epochs trained before this process (a resumed or restored training) to its MLflow run,
    at the steps Lightning logs an epoch's end at, so the run's charts show the whole training
    (``client``: an MlflowClient; by default, the tracking URI's)."""
    import time

    import mlflow
    from mlflow.entities import Metric

    client = client or mlflow.MlflowClient()
    now = int(time.time() * 1000)
    rows = [Metric(k, float(v), now, int(h["step"])) for h in history for k, v in h["metrics"].items()
            if k.startswith(CURVES)] + [Metric("epoch", float(h["epoch"]), now, int(h["step"])) for h in history]
    for i in range(0, len(rows), 1000):  # MLflow's batch limit
        client.log_batch(run_id, metrics=rows[i:i + 1000])


def plot_curves(run_id: str, out: Path, history: list[dict] | None = None) -> Path | None:
    """The training's loss and accuracy (or MSE) per epoch: from its per-epoch ``history`` (every
    epoch, those a checkpoint restored included), or else from the MLflow run's metric history."""
    plt = pyplot()
    series = curve_series(history or [])
    if not series:
        import mlflow

        client = mlflow.MlflowClient()
        keys = [k for k in client.get_run(run_id).data.metrics if k.startswith(CURVES) and k != "epoch"]
        for k in keys:
            values = [m.value for m in client.get_metric_history(run_id, k)]
            series[k] = (list(range(1, len(values) + 1)), values)
    if not series:
        return None
    fig, axes = plt.subplots(1, 2, figsize=(9, 3))
    for k in sorted(series):
        ax = axes[0] if k.endswith("loss") else axes[1]
        ax.plot(*series[k], marker="o", label=k)
    for ax, title in zip(axes, ("loss", "accuracy / mse")):
        ax.set_xlabel("epoch")
        ax.set_title(title)
        ax.legend(fontsize=7)
    return save_figure(fig, out)


def run_stage(name: str, argv=None) -> dict:
    import mlflow

    cfg = load_params(overrides=list(sys.argv[1:] if argv is None else argv))
    read = data_hash(cfg, stage_dataset(cfg, name))
    if not is_rank_zero():  # DDP's extra processes train, but neither log nor save
        STAGES[name](cfg, read, None)
        return {}
    with stage_run(name, cfg, read) as run:
        net, trainer, model_file = STAGES[name](cfg, read, run.info.run_id)
        metrics = {k: float(v) for k, v in trainer.callback_metrics.items()}
        metrics["epochs"] = int(trainer.current_epoch)
        mlflow.log_artifact(str(model_file), "model")
        ckpt = trainer.checkpoint_callback
        if ckpt is not None and ckpt.last_model_path:
            mlflow.log_artifact(ckpt.last_model_path, "checkpoint")
        history, restored = epoch_history(trainer)
        if restored:  # epochs another process trained: into this run, so its charts show them too
            log_history(run.info.run_id, history[:restored])
        curves = plot_curves(run.info.run_id, model_file.parent / "training_curves.png", history)
        if curves:
            mlflow.log_artifact(str(curves))
        figures = numbers(metrics, name)  # train_state.val_acc: the name DVC gives it (the epochs' curves are val_acc)
        mlflow.log_metrics(figures)
        log_to_parent(figures)
    write_metrics(name, metrics)
    print(json.dumps(metrics, indent=2))
    return metrics
