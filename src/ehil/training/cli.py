"""What each training stage's entry point runs: one MLflow run holding the resolved config,
per-epoch metrics, the trained network, its training curves and the checkpoint."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from ehil.config import load_params
from ehil.plotting import pyplot, save_figure
from ehil.tracking import data_hash, log_to_parent, stage_run, write_metrics
from ehil.training.stages import STAGES, is_rank_zero, stage_dataset


def plot_curves(run_id: str, out: Path) -> Path | None:
    plt = pyplot()
    import mlflow

    client = mlflow.MlflowClient()
    keys = [k for k in client.get_run(run_id).data.metrics if k.startswith(("train_", "val_")) and k != "epoch"]
    if not keys:
        return None
    fig, axes = plt.subplots(1, 2, figsize=(9, 3))
    for k in sorted(keys):
        hist = client.get_metric_history(run_id, k)
        ax = axes[0] if k.endswith("loss") else axes[1]
        ax.plot(range(1, len(hist) + 1), [m.value for m in hist], marker="o", label=k)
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
        curves = plot_curves(run.info.run_id, model_file.parent / "training_curves.png")
        if curves:
            mlflow.log_artifact(str(curves))
        log_to_parent(name, metrics)
    write_metrics(name, metrics)
    print(json.dumps(metrics, indent=2))
    return metrics
