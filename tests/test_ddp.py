"""Lightning DDP with two CPU processes through a stage's own entry point (slow)."""

import os
import subprocess
import sys

import pandas as pd
import pytest
import yaml
from conftest import ROOT
from omegaconf import OmegaConf

from ehil.data.label import label_dataset


@pytest.mark.slow
def test_train_phase_runs_ddp_with_two_cpu_processes(dataset, smoke_cfg, tmp_path):
    label_dataset(dataset, tmp_path / "labelled", 8, [1, 3, 9, 18], 0.25)
    labels = pd.read_parquet(tmp_path / "labelled/labels.parquet")
    labels.loc[labels.scene == 18, "split"] = "test"
    labels.to_parquet(tmp_path / "labelled/labels.parquet")
    cfg = OmegaConf.merge(smoke_cfg, {"data": {"ingest": {"out_dir": str(dataset)}, "label": {"out_dir": "labelled"}}})
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(OmegaConf.to_container(cfg, resolve=True)))
    (tmp_path / "dvc.yaml").write_text("stages: {}\n")  # marks the project root for the MLflow store
    env = {**os.environ, "MLFLOW_TRACKING_URI": f"sqlite:///{tmp_path / 'mlflow.db'}"}
    res = subprocess.run([sys.executable, str(ROOT / "pipelines/train_phase.py"), "trainer.strategy=ddp",
                          "trainer.devices=2", "trainer.enable_progress_bar=false", "train.epochs.phase=2"],
                         cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-4000:]
    assert "distributed_backend=gloo" in res.stderr and "All distributed processes registered" in res.stderr
    assert (tmp_path / "models/phase/model.pt").is_file()
    from mlflow.tracking import MlflowClient

    client = MlflowClient(env["MLFLOW_TRACKING_URI"])
    runs = client.search_runs([client.get_experiment_by_name("ehil").experiment_id])
    assert len(runs) == 1  # only rank zero logs
    assert len(client.get_metric_history(runs[0].info.run_id, "val_loss")) == 2
