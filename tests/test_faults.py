"""Faults a user expects to be survived or named: a closed-loop worker process that dies, a
trial that raises, a tracking server that cannot be reached, a disk that fills while frames
are written."""

import errno
import json
import os
from pathlib import Path

import pytest
from test_deploy import tiny_bundle  # noqa: F401 - the module's fixture, reused

from ehil.evaluation.online import TrialError, _run_one, run_trials
from ehil.rollout.trial import Trial
from ehil.sim.world import PhysicsConfig

PHYSICS = PhysicsConfig(time_limit_s=0.4)  # ten steps a trial: the faults are what is tested
TRIALS = [Trial("success", "seen", 18, seed, "ehil") for seed in (1, 2, 3)]


def dies_once(args):
    """A worker's job whose process dies on trial seed 2, the first time only (the marker says so)."""
    marker = Path(os.environ["EHIL_TEST_MARKER"])
    if args[0].seed == 2 and not marker.exists():
        marker.write_text("died")
        os._exit(9)
    return _run_one(args)


def always_dies(args):
    if args[0].seed == 2:
        os._exit(9)
    return _run_one(args)


def raises(args):
    if args[0].seed == 3:
        raise ValueError("a broken scene")
    return _run_one(args)


def test_a_worker_that_dies_once_costs_a_rerun_and_nothing_else(tiny_bundle, tmp_path, monkeypatch):  # noqa: F811
    monkeypatch.setenv("EHIL_TEST_MARKER", str(tmp_path / "marker"))
    records, traces = run_trials(tiny_bundle / "bundle", TRIALS, PHYSICS, (160, 120), workers=2, progress=False,
                                 job=dies_once)
    assert (tmp_path / "marker").exists(), "the worker never died: the test tested nothing"
    assert list(records.seed) == [1, 2, 3] and set(traces.trial_id) == {t.trial_id for t in TRIALS}
    same, _ = run_trials(tiny_bundle / "bundle", TRIALS, PHYSICS, (160, 120), workers=1, progress=False)
    assert records.drop(columns=[]).equals(same), "a rerun trial gives what it gives in one process"


def test_a_trial_whose_worker_always_dies_fails_the_stage_by_name(tiny_bundle):  # noqa: F811
    with pytest.raises(TrialError, match=f"trial {TRIALS[1].trial_id}: its worker process died, twice"):
        run_trials(tiny_bundle / "bundle", TRIALS, PHYSICS, (160, 120), workers=2, progress=False, job=always_dies)


@pytest.mark.parametrize("workers", [1, 2])
def test_a_trial_that_raises_is_named(tiny_bundle, workers):  # noqa: F811
    with pytest.raises(TrialError, match=f"trial {TRIALS[2].trial_id}: ValueError: a broken scene"):
        run_trials(tiny_bundle / "bundle", TRIALS, PHYSICS, (160, 120), workers=workers, progress=False, job=raises)


def test_an_unreachable_tracking_server_fails_the_stage_clearly_after_writing_its_metrics(tmp_path, monkeypatch,
                                                                                           smoke_cfg):
    import time

    from ehil.tracking import TrackingError, publish

    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MLFLOW_TRACKING_URI", "http://127.0.0.1:9")  # nothing listens there
    t0 = time.monotonic()
    with pytest.raises(TrackingError, match=r"http://127.0.0.1:9.*metrics/ingest.json is written"):
        publish("ingest", smoke_cfg, {"episodes": 3})
    assert time.monotonic() - t0 < 60, "it hung"
    assert json.loads((tmp_path / "metrics" / "ingest.json").read_text()) == {"ingest": {"episodes": 3}}


def test_a_disk_that_fills_while_frames_are_written_leaves_no_dataset_that_looks_complete(recorded, tmp_path,
                                                                                          monkeypatch):
    from ehil.data import ingest as ingest_module

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", str(tmp_path / "ds.partial" / "frames.npy"))

    monkeypatch.setattr(ingest_module, "_write_frames", full)
    src, _ = recorded
    (tmp_path / "ds").mkdir()
    (tmp_path / "ds" / "index.parquet").write_text("the last good dataset")
    with pytest.raises(ingest_module.IngestError, match="No space left on device.*frames.npy"):
        ingest_module.ingest(src, tmp_path / "ds", (64, 48), workers=1, progress=False)
    assert (tmp_path / "ds" / "index.parquet").read_text() == "the last good dataset", "the good dataset was lost"
    assert not (tmp_path / "ds.partial").exists()


def test_a_locked_tracking_store_fails_the_stage_in_bounded_time_after_writing_its_metrics(tmp_path, monkeypatch,
                                                                                          smoke_cfg):
    import sqlite3
    import time

    from ehil.tracking import TrackingError, publish

    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{tmp_path / 'mlflow.db'}")
    publish("ingest", smoke_cfg, {"episodes": 1})  # the store exists and works
    lock = sqlite3.connect(tmp_path / "mlflow.db", isolation_level=None)
    lock.execute("BEGIN EXCLUSIVE")  # another process holds it
    t0 = time.monotonic()
    try:
        with pytest.raises(TrackingError, match="database is locked.*metrics/ingest.json is written"):
            publish("ingest", smoke_cfg, {"episodes": 2})
    finally:
        lock.close()
    assert time.monotonic() - t0 < 90, "it hung"
    assert json.loads((tmp_path / "metrics" / "ingest.json").read_text()) == {"ingest": {"episodes": 2}}


def dies_on_the_second_episode(args):
    """A recording worker's job whose process dies on one episode."""
    from ehil.sim.record import _record_one

    if args[0].episode_id.endswith("trial01"):
        os._exit(9)
    return _record_one(args)


def test_a_recording_worker_that_dies_fails_the_stage_by_episode_in_bounded_time(smoke_cfg, tmp_path, bounded):
    from omegaconf import OmegaConf

    from ehil.parallel import WorkerError
    from ehil.sim.record import record_demonstration_set

    cfg = OmegaConf.merge(smoke_cfg, {"data": {"episodes": {"seen_scenes": [1], "trials_per_seen_scene": 3,
                                                            "unseen_scenes": [], "workers": 2}},
                                      "world": {"physics": {"time_limit_s": 0.4}}})
    with bounded(120), pytest.raises(WorkerError, match=r"episode scene01_trial01: its worker process died, twice"):
        record_demonstration_set(cfg, tmp_path / "episodes", progress=False, job=dies_on_the_second_episode)
