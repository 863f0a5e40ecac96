"""`dvc repro` of the smoke profile, from a fresh copy of the project, tracked in MLflow."""

import json
import os
import shutil
import subprocess
import sys

import pytest
import yaml
from conftest import ROOT
from omegaconf import OmegaConf

from ehil.config import compose

STAGES = ("episodes", "world_failure_modes", "ingest", "ingest_target_view", "label", "train_phase", "train_state",
          "train_state_target", "train_action", "train_bc", "evaluate_offline", "tune_lambda", "evaluate_online",
          "export", "explain", "diagnose")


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
    # Smoke pours take half the time: about half of the 12 seen-scene pours overflow (late stops) and
    # the label stage keeps them out; at least min_good_episodes (4) remain for training.
    assert metrics["episodes"] == 14 and metrics["episodes_by_split"]["train"] >= 4
    status = run(*dvc, "status")
    assert "up to date" in status.stdout, status.stdout
    dag = run(*dvc, "dag").stdout
    assert all(stage in dag for stage in STAGES)
    offline = yaml.safe_load((proj / "metrics/offline.json").read_text())
    assert {"hierarchy1_accuracy", "hierarchy2_accuracy", "hierarchy3_mse", "bc_mse",
            "hierarchy2_target_view_accuracy"} <= set(offline["table3"]["test"])
    # test accuracy over every test frame, train accuracy over the frames trained on (smoke: every 4th)
    import pandas as pd

    labels = pd.read_parquet(proj / "data/labelled/labels.parquet")
    train = labels[labels.split == "train"]
    assert offline["frames"] == {"train": int((train.frame % 4 == 0).sum()), "test": int((labels.split == "test").sum())}
    # BC's target (the tilt some frames ahead) comes from every frame of the pour, not from the subsample
    from ehil.data.label import add_tilt_ahead
    from ehil.models import io

    horizon = io.load(proj / "models/bc/model.pt")[1]["horizon_frames"]
    ahead = add_tilt_ahead(labels, horizon)
    ahead = ahead[(ahead.split == "train") & (ahead.frame % 4 == 0)].tilt_ahead
    assert offline["table3"]["train"]["theta_variance"] == pytest.approx(float(ahead.var(ddof=0)), rel=1e-6)
    assert (proj / "plots/confusion_state.png").is_file() and (proj / "models/action/model.pt").is_file()


def test_repro_tunes_lambda_evaluates_closed_loop_and_exports_a_bundle(repro):
    import pandas as pd

    from ehil.deploy.bundle import load_bundle

    proj, _, _, _ = repro
    tuning = yaml.safe_load((proj / "metrics/tune_lambda.json").read_text())
    assert tuning["lambda"] in (0.0, 0.2, 0.4) and set(tuning["grid"]) == {"0", "0.2", "0.4"}
    # the choice is a stage output beside the networks, what evaluation and export read
    assert yaml.safe_load((proj / "models/lambda.json").read_text())["lambda"] == tuning["lambda"]
    online = yaml.safe_load((proj / "metrics/online.json").read_text())
    trials = pd.read_csv(proj / "data/online/trials.csv")
    # smoke: 1 trial per scene, seen 18 + unseen 21, every method of the bundle on the same seeds
    assert len(trials[trials.suite == "success"]) == 6
    assert set(trials[trials.method == "ehil"].seed) >= set(trials[trials.method == "bc"].seed)
    assert set(trials[trials.method == "ehil"].seed) == set(trials[trials.method == "ehil_target_view"].seed)
    for method in ("ehil", "bc", "ehil_target_view"):
        r = online["success"][method]["overall"]
        assert r["trials"] == 2 and 0.0 <= r["ci95"][0] <= r["rate"] <= r["ci95"][1] <= 1.0
        assert set(online["success"][method]["failures"]) == {"miss", "overflow", "dribble", "surge", "underfill"}
    assert set(online["adaptability"]) == {"ehil", "ehil_target_view"}  # the methods with a logical graph
    assert set(online["adaptability"]["ehil"]) == {"C2", "C5"} and online["lambda_ablation"]["0.3"]["trials"] == 1
    assert online["manipulability"]["ehil"]["28@90ml"]["goal_ml"] == 90
    traces = pd.read_parquet(proj / "data/online/traces.parquet")
    assert set(traces.trial_id) == set(trials.trial_id)
    assert list((proj / "data/online/videos").glob("*.mp4"))
    bundle = load_bundle(proj / "bundle")
    assert bundle.manifest["lambda"] == tuning["lambda"]
    assert bundle.manifest["metrics"]["online"]["success"]["ehil"]["overall"]["trials"] == 2
    assert "state_target.onnx" in bundle.manifest["files"] and bundle.manifest["views"]["target"]["resize"] == [72, 50]
    assert yaml.safe_load((proj / "metrics/export.json").read_text())["matches_evaluated_bundle"] is True


def test_repro_diagnoses_the_closed_loop_with_a_ladder_on_the_same_trials(repro):
    import pandas as pd

    proj, _, _, _ = repro
    ladder = yaml.safe_load((proj / "metrics/diagnose.json").read_text())
    rungs = ladder["rungs"]
    assert list(rungs) == ["operator", "oracle_both", "oracle_state", "oracle_phase", "ehil", "bc", "ehil_target_view"]
    for name, r in rungs.items():
        assert r["overall"]["trials"] == 2 and 0.0 <= r["overall"]["ci95"][0] <= r["overall"]["ci95"][1] <= 1.0
        assert r["diagnostic"] == name.startswith("oracle")
    trials = pd.read_csv(proj / "data/diagnose/ladder_trials.csv")
    online = pd.read_csv(proj / "data/online/trials.csv")
    online = online[online.suite == "success"]
    for rung, g in trials.groupby("rung"):  # every rung on the success suite's scenes and seeds
        assert sorted(zip(g.scene, g.seed)) == sorted(zip(online[online.method == "ehil"].scene,
                                                          online[online.method == "ehil"].seed)), rung
    assert trials[trials.rung.str.startswith("oracle")].diagnostic.all()
    assert 0.5 < ladder["slow_fill"] < 1.0
    assert (proj / "plots/diagnose_ladder.png").is_file()


def test_repro_explains_predictions_perturbations_and_failures(repro):
    import pandas as pd

    proj, _, _, _ = repro
    explain = yaml.safe_load((proj / "metrics/explain.json").read_text())
    pred = explain["prediction"]
    assert pred["predictions"] == 2 and 0 <= pred["correct"] <= 2  # smoke: scenes 18 and 21 (camera shifted)
    table = pd.read_csv(proj / "data/explain/prediction.csv")
    assert set(table.columns) >= {"predicted_success", "actual_success", "correct", "criteria"}
    assert (table.correct == (table.predicted_success == table.actual_success)).all()
    assert set(explain["perturbations"]) == {"hand", "occluder", "baseline"}
    assert 0.0 <= explain["perturbations"]["occluder"]["state_changed_frac"] <= 1.0
    assert (proj / "data/explain/perturbations/gradcam_occluder.png").is_file()
    failed = pd.read_csv(proj / "data/online/trials.csv").query("method == 'ehil' and not success")
    assert explain["failure_traces"]["failed_trials"] == len(failed)
    for trial_id in failed.trial_id:
        doc = yaml.safe_load((proj / "data/explain/traces" / f"{trial_id}.json").read_text())
        assert doc["explanation"] and doc["graph"]["desired"][0] == 0


def test_explain_notebook_walks_through_one_trial(repro, monkeypatch):
    import nbformat
    from nbclient import NotebookClient

    proj, env, _, _ = repro
    nb = nbformat.read(ROOT / "notebooks/explain_trial.ipynb", as_version=4)
    monkeypatch.setenv("MLFLOW_TRACKING_URI", env["MLFLOW_TRACKING_URI"])
    NotebookClient(nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(proj)}}).execute()
    images = [o for cell in nb.cells for o in cell.get("outputs", []) if "image/png" in o.get("data", {})]
    assert len(images) >= 2  # the logical graph and the Grad-CAM sheet
    text = "".join(o.get("text", "") for cell in nb.cells for o in cell.get("outputs", []))
    assert "EHIL trials of the success suite" in text and "desired" in text


def test_each_stage_is_an_mlflow_run_with_params_metrics_artifacts_and_tags(repro):
    from mlflow.tracking import MlflowClient

    proj, env, _, _ = repro
    client = MlflowClient(tracking_uri=env["MLFLOW_TRACKING_URI"])
    exp = client.get_experiment_by_name("ehil")
    all_runs = client.search_runs([exp.experiment_id])
    runs = {r.data.tags["dvc.stage"]: r for r in all_runs if "dvc.stage" in r.data.tags}
    assert set(runs) == set(STAGES)
    # One `dvc repro`, one parent run holding every stage's run.
    parents = {r.data.tags.get("mlflow.parentRunId") for r in runs.values()}
    assert len(parents) == 1 and client.get_run(parents.pop()).data.tags["ehil.kind"] == "dvc-repro"
    train = runs["train_state"]
    assert {"train_loss", "val_loss", "train_acc", "val_acc"} <= set(train.data.metrics)
    assert len(client.get_metric_history(train.info.run_id, "val_loss")) == 1  # one per epoch (smoke: 1 epoch)
    assert {"model", "checkpoint", "training_curves.png", "config.yaml"} <= {a.path for a in client.list_artifacts(train.info.run_id)}
    label = runs["label"]
    assert label.data.params["data.label.n_states"] == "8" and label.data.params["profile"] == "smoke"
    assert label.data.metrics["episodes"] == 14 and "phase_2_frames" in label.data.metrics
    assert len(label.data.tags["data.hash"]) == 32 and "git.commit" in label.data.tags
    artifacts = {a.path for a in client.list_artifacts(label.info.run_id)}
    assert {"config.yaml", "episodes.csv", "deploy_stats.json", "label_timelines.png", "report.md"} <= artifacts
    online = runs["evaluate_online"]
    assert "success.ehil.overall.rate" in online.data.metrics and "success.bc.unseen.trials" in online.data.metrics
    assert {"trials.csv", "online_success.png", "videos"} <= {a.path for a in client.list_artifacts(online.info.run_id)}
    export = runs["export"]
    assert "manifest.json" in {a.path for a in client.list_artifacts(export.info.run_id, "bundle")} | {
        a.path.split("/")[-1] for a in client.list_artifacts(export.info.run_id, "bundle")}
    versions = client.search_model_versions("name = 'ehil-pouring'")
    assert [v.run_id for v in versions] == [export.info.run_id]
    assert runs["episodes"].data.metrics["teleop_success_rate_seen"] >= 0.5


def test_a_multirun_of_two_jobs_gives_two_child_runs_under_one_parent(repro):
    from mlflow.tracking import MlflowClient

    proj, env, run, _ = repro
    res = run(sys.executable, "pipelines/experiment.py", "-m", "method=ehil,bc", "profile=smoke",
              "trainer.enable_progress_bar=false")
    assert res.returncode == 0, res.stderr[-3000:]
    client = MlflowClient(tracking_uri=env["MLFLOW_TRACKING_URI"])
    exp = client.get_experiment_by_name("ehil")
    sweeps = client.search_runs([exp.experiment_id], "tags.`ehil.kind` = 'sweep'")
    assert len(sweeps) == 1
    jobs = client.search_runs([exp.experiment_id], f"tags.`mlflow.parentRunId` = '{sweeps[0].info.run_id}'")
    assert sorted(r.data.tags["method"] for r in jobs) == ["bc", "ehil"]
    ehil = next(r for r in jobs if r.data.tags["method"] == "ehil")
    assert "test_hierarchy2_accuracy" in ehil.data.metrics and "online_overall_success_rate" in ehil.data.metrics
    assert ehil.data.metrics["lambda"] in (0.0, 0.2, 0.4)  # the job tunes lambda for its networks, as the pipeline does
    hierarchies = client.search_runs([exp.experiment_id], f"tags.`mlflow.parentRunId` = '{ehil.info.run_id}'")
    assert sorted(r.info.run_name for r in hierarchies) == ["train_action", "train_phase", "train_state"]


def test_compare_notebook_reads_the_sweep_runs(repro, monkeypatch):
    import nbformat
    from nbclient import NotebookClient

    proj, env, run, _ = repro
    if not any((proj / "multirun").glob("*")):
        res = run(sys.executable, "pipelines/experiment.py", "-m", "method=ehil,bc", "profile=smoke",
                  "trainer.enable_progress_bar=false")
        assert res.returncode == 0, res.stderr[-3000:]
    nb = nbformat.read(ROOT / "notebooks/compare_methods.ipynb", as_version=4)
    monkeypatch.setenv("MLFLOW_TRACKING_URI", env["MLFLOW_TRACKING_URI"])  # the kernel inherits it
    NotebookClient(nb, timeout=120, kernel_name="python3", resources={"metadata": {"path": str(proj)}}).execute()
    text = "".join(o.get("text", "") for cell in nb.cells for o in cell.get("outputs", []))
    assert "2 experiment runs: " in text and "ehil: 1" in text and "bc: 1" in text
    assert any("image/png" in o.get("data", {}) for cell in nb.cells for o in cell.get("outputs", []))


def test_git_versions_the_metrics_so_dvc_compares_revisions(repro):
    """metrics/*.json are cache: false outputs: git holds them, so `dvc metrics diff HEAD` and
    `dvc exp show` read every revision's figures, not only the workspace's."""
    proj, env, run, dvc = repro
    shutil.copy(ROOT / ".gitignore", proj / ".gitignore")
    for cmd in (["git", "add", "-A"], ["git", "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "smoke"]):
        res = run(*cmd)
        assert res.returncode == 0, res.stderr
    tracked = run("git", "ls-files").stdout.split()
    assert "metrics/online.json" in tracked and not [f for f in tracked if f.startswith(("data/", "models/", "bundle/"))]
    diff = run(*dvc, "metrics", "diff", "HEAD", "--json")
    assert diff.returncode == 0 and "failed to load" not in diff.stderr, diff.stderr
    shown = run(*dvc, "exp", "show", "--json")
    assert shown.returncode == 0, shown.stderr
    commit = [r for r in json.loads(shown.stdout) if r["rev"] != "workspace"]
    assert len(commit) == 1, shown.stdout[:2000]
    online = commit[0]["data"]["metrics"]["metrics/online.json"]["data"]
    assert online["success"]["ehil"]["overall"]["trials"] == 2  # the committed revision's own figures
