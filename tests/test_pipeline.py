"""`dvc repro` of the smoke profile, from a fresh copy of the project, tracked in MLflow."""

import os
import shutil
import subprocess
import sys

import pytest
import yaml
from omegaconf import OmegaConf

from ehil.config import compose

from conftest import ROOT


@pytest.fixture(scope="module")
def repro(tmp_path_factory):
    proj = tmp_path_factory.mktemp("project")
    for item in ("dvc.yaml", "pipelines", "conf", "src"):
        src = ROOT / item
        (shutil.copytree if src.is_dir() else shutil.copy)(src, proj / item)
    cfg = OmegaConf.to_container(compose(["profile=smoke"], config_dir=ROOT / "conf"), resolve=True)
    (proj / "params.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
    env = {**os.environ, "PATH": f"{os.path.dirname(sys.executable)}{os.pathsep}{os.environ['PATH']}",
           "MLFLOW_TRACKING_URI": f"sqlite:///{proj / 'mlflow.db'}", "DVC_NO_ANALYTICS": "1"}
    dvc = [sys.executable, "-m", "dvc"]
    run = lambda *cmd: subprocess.run(cmd, cwd=proj, env=env, capture_output=True, text=True)
    for cmd in (["git", "init", "-q"], [*dvc, "init", "-q"], [*dvc, "repro"]):
        res = run(*cmd)
        assert res.returncode == 0, f"{cmd}: {res.stdout[-3000:]}\n{res.stderr[-3000:]}"
    return proj, env, run, dvc


def test_repro_produces_the_labelled_dataset(repro):
    proj, _, run, dvc = repro
    assert (proj / "data/labelled/labels.parquet").is_file()
    assert (proj / "data/dataset/frames.npy").is_file()
    assert (proj / "plots/label_timelines.png").is_file()
    metrics = yaml.safe_load((proj / "metrics/label.json").read_text())
    assert metrics["episodes"] == 14 and metrics["episodes_by_split"]["train"] >= 6
    status = run(*dvc, "status")
    assert "up to date" in status.stdout, status.stdout
    dag = run(*dvc, "dag").stdout
    assert all(stage in dag for stage in ("episodes", "ingest", "label"))


def test_each_stage_is_an_mlflow_run_with_params_metrics_artifacts_and_tags(repro):
    from mlflow.tracking import MlflowClient

    proj, env, _, _ = repro
    client = MlflowClient(tracking_uri=env["MLFLOW_TRACKING_URI"])
    exp = client.get_experiment_by_name("ehil")
    runs = {r.data.tags["dvc.stage"]: r for r in client.search_runs([exp.experiment_id])}
    assert set(runs) == {"episodes", "ingest", "label"}
    label = runs["label"]
    assert label.data.params["data.label.n_states"] == "8" and label.data.params["profile"] == "smoke"
    assert label.data.metrics["episodes"] == 14 and "phase_2_frames" in label.data.metrics
    assert len(label.data.tags["data.hash"]) == 32 and "git.commit" in label.data.tags
    artifacts = {a.path for a in client.list_artifacts(label.info.run_id)}
    assert {"config.yaml", "episodes.csv", "deploy_stats.json", "label_timelines.png", "report.md"} <= artifacts
    assert runs["episodes"].data.metrics["teleop_success_rate_seen"] >= 0.5
