"""Shared fixtures: a handful of short, low-resolution episodes recorded in the world
(the smoke profile's settings), and their ingested dataset."""

import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(autouse=True)
def _isolated_mlflow(tmp_path, monkeypatch):
    # Tests never write into the project's own store.
    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{tmp_path / 'mlflow.db'}")


@pytest.fixture(scope="session")
def smoke_cfg():
    from ehil.config import compose

    return compose(["profile=smoke"], config_dir=ROOT / "conf")


@pytest.fixture(scope="session")
def recorded(tmp_path_factory, smoke_cfg):
    """Episode folders written by the world: scenes 1, 3 and 9, one pour each, plus scene 18."""
    from ehil.sim.record import plan_demonstrations, record_demonstration
    from ehil.sim.world import PhysicsConfig

    out = tmp_path_factory.mktemp("episodes")
    specs = plan_demonstrations(0, [1, 3, 9, 18], 1, [], 0, 3, pour_time_scale=0.5)
    rows = [record_demonstration(s, out, (160, 120), PhysicsConfig()) for s in specs]
    return out, rows


@pytest.fixture()
def episodes_copy(recorded, tmp_path):
    """A private, writable copy of the recorded episodes, for tests that break one."""
    src, _ = recorded
    dst = tmp_path / "episodes"
    shutil.copytree(src, dst)
    return dst


@pytest.fixture(scope="session")
def dataset(recorded, tmp_path_factory):
    from ehil.data.ingest import ingest

    src, _ = recorded
    out = tmp_path_factory.mktemp("dataset") / "dataset"
    ingest(src, out, (64, 48), workers=1, progress=False)
    return out
