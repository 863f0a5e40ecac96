"""What a stage writes and logs: a headline metrics file beside its whole breakdown, a run that
lasts as long as the stage's process, an experiment in the UI's model-training view."""

import json

import pytest

from ehil.tracking import publish, select

DOC = {"trials": 4, "success": {"ehil": {"seen": {"rate": 0.5, "ci95": [0.1, 0.9], "per_scene": {"17": {"rate": 1}}},
                                        "overall": {"rate": 0.5, "trials": 4}},
                                "bc": {"seen": {"rate": 0.0}, "overall": {"rate": 0.25, "trials": 4}}},
       "bundle_files_sha256": {"phase.onnx": "ab12"}}


def test_select_keeps_what_the_patterns_name_nested_as_in_the_document():
    assert select(DOC, ["success.*.seen.rate", "trials"]) == {
        "success": {"ehil": {"seen": {"rate": 0.5}}, "bc": {"seen": {"rate": 0.0}}}, "trials": 4}
    assert select(DOC, ["success.ehil.overall"]) == {"success": {"ehil": {"overall": {"rate": 0.5, "trials": 4}}}}
    assert select(DOC, ["success.*.unseen.rate", "nothing"]) == {}  # no empty branches left behind


def test_publish_writes_the_headline_and_the_whole_breakdown(tmp_path, monkeypatch, smoke_cfg):
    from mlflow.tracking import MlflowClient

    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{tmp_path / 'mlflow.db'}")
    run_id = publish("evaluate_online", smoke_cfg, DOC, metrics_name="online",
                     headline=("trials", "success.*.overall.rate"))
    assert json.loads((tmp_path / "metrics/online.json").read_text()) == {
        "trials": 4, "success": {"ehil": {"overall": {"rate": 0.5}}, "bc": {"overall": {"rate": 0.25}}}}
    assert json.loads((tmp_path / "breakdowns/online.json").read_text()) == DOC  # nothing lost
    client = MlflowClient()
    run = client.get_run(run_id)
    assert run.data.metrics["success.ehil.seen.per_scene.17.rate"] == 1  # the stage's run has every number
    # The run starts when the stage's process started, not when it opened the run after its work.
    import psutil

    assert run.info.start_time == pytest.approx(psutil.Process().create_time() * 1000, abs=2)
    assert client.get_experiment(run.info.experiment_id).tags["mlflow.experimentKind"] == "custom_model_development"


def test_a_users_experiment_kind_is_kept(tmp_path, monkeypatch, smoke_cfg):
    import mlflow

    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{tmp_path / 'mlflow.db'}")
    mlflow.set_tracking_uri(f"sqlite:///{tmp_path / 'mlflow.db'}")
    exp = mlflow.create_experiment("ehil", tags={"mlflow.experimentKind": "finetuning"})
    publish("ingest", smoke_cfg, {"episodes": 1})
    assert mlflow.MlflowClient().get_experiment(exp).tags["mlflow.experimentKind"] == "finetuning"
