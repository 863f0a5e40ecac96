"""What a stage writes and logs: a headline metrics file beside its whole breakdown, a run that
lasts as long as the stage's process, an experiment in the UI's model-training view."""

import json
from pathlib import Path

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
    assert json.loads((tmp_path / "metrics/online.json").read_text()) == {"online": {
        "trials": 4, "success": {"ehil": {"overall": {"rate": 0.5}}, "bc": {"overall": {"rate": 0.25}}}}}
    assert json.loads((tmp_path / "breakdowns/online.json").read_text()) == DOC  # nothing lost
    client = MlflowClient()
    run = client.get_run(run_id)
    assert run.data.metrics["online.success.ehil.seen.per_scene.17.rate"] == 1  # the stage's run has every number
    assert run.data.metrics["online.success.ehil.overall.rate"] == 0.5  # by the name `dvc metrics show` gives it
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


def test_select_takes_shell_patterns_of_keys():
    doc = {"f1_test_errors_adjacent_fraction": 0.5, "f2_test_errors_adjacent_fraction": 0.25, "frames": 9}
    assert select(doc, ["*_adjacent_fraction"]) == {"f1_test_errors_adjacent_fraction": 0.5,
                                                     "f2_test_errors_adjacent_fraction": 0.25}


def test_a_figure_has_one_name_in_the_metrics_file_the_stage_run_and_the_parent(tmp_path, monkeypatch, smoke_cfg):
    import mlflow

    from ehil.tracking import flatten, numbers, read_metrics

    monkeypatch.chdir(tmp_path)
    mlflow.set_tracking_uri(f"sqlite:///{tmp_path / 'mlflow.db'}")
    parent = mlflow.MlflowClient().create_run(mlflow.create_experiment("sweep")).info.run_id
    monkeypatch.setenv("EHIL_PARENT_RUN_ID", parent)  # as a sweep's job or `dvc repro` nests its stages
    run_id = publish("evaluate_online", smoke_cfg, DOC, metrics_name="online", headline=("success.*.overall.rate",),
                     logged=("success",))
    client = mlflow.MlflowClient()
    in_dvc = flatten(json.loads((tmp_path / "metrics/online.json").read_text()))  # as `dvc metrics show` names them
    assert in_dvc == {"online.success.ehil.overall.rate": 0.5, "online.success.bc.overall.rate": 0.25}
    stage, top = client.get_run(run_id).data.metrics, client.get_run(parent).data.metrics
    assert {k: stage[k] for k in in_dvc} == in_dvc and top == in_dvc
    assert "online.trials" not in stage  # logged names what the run carries
    assert read_metrics("online") == {"success": {"ehil": {"overall": {"rate": 0.5}}, "bc": {"overall": {"rate": 0.25}}}}
    assert numbers({"a": {"b": 1, "c": "text"}}, "doc") == {"doc.a.b": 1.0}


def test_a_moved_checkout_reads_and_writes_its_own_artefacts(tmp_path, monkeypatch, smoke_cfg):
    import shutil
    import sqlite3

    from mlflow.tracking import MlflowClient

    from ehil.tracking import relocate_store

    monkeypatch.delenv("MLFLOW_TRACKING_URI")  # the default store: <checkout>/mlflow.db, artefacts in mlartifacts/
    first = tmp_path / "first"
    first.mkdir()
    (first / "dvc.yaml").write_text("stages: {}\n")
    (first / "report.md").write_text("the first checkout's report\n")
    monkeypatch.chdir(first)
    old_run = publish("ingest", smoke_cfg, {"episodes": 3}, artifacts=[first / "report.md"])
    moved = tmp_path / "moved"
    shutil.copytree(first, moved)
    shutil.rmtree(first)  # moved, not copied: the old checkout is gone
    monkeypatch.chdir(moved)
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)  # what mlflow.set_tracking_uri set: a new process has none
    assert relocate_store() == [str(first)] and relocate_store() == []  # once is enough
    with sqlite3.connect(moved / "mlflow.db") as con:
        text = " ".join(str(v) for t in ("experiments", "runs") for row in con.execute(f"SELECT * FROM {t}") for v in row)
    assert str(first) not in text and str(moved / "mlartifacts") in text
    client = MlflowClient(f"sqlite:///{moved / 'mlflow.db'}")
    got = client.download_artifacts(old_run, "report.md", str(tmp_path))
    assert Path(got).read_text() == "the first checkout's report\n"
    new_run = publish("ingest", smoke_cfg, {"episodes": 4}, artifacts=[moved / "report.md"])
    assert client.get_run(new_run).info.artifact_uri.startswith((moved / "mlartifacts").as_uri())
