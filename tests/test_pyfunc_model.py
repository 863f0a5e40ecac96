"""The bundle as an MLflow pyfunc model: logged from code (nothing pickled), registered, loaded by
``models:/`` URI and served by ``mlflow models serve``, deciding as the runtime does."""

import json
import os
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import mlflow
import numpy as np
import pytest
import torch
from conftest import write_untrained_networks

from ehil.deploy.export import write_bundle
from ehil.deploy.pyfunc_model import log_pouring_model
from ehil.deploy.runtime import Runtime
from ehil.policy.constraints import SafetyLimits

N = 8
STATS = {"n_states": N, "omega_bounds_per_state": {str(s): [-1.0, 1.0] for s in range(N + 2)},
         "theta_bounds_per_phase": {str(c): [0.0, 1.5] for c in range(4)}, "omega_approach": 0.5, "omega_leave": -0.6}


@pytest.fixture()
def registered(tmp_path, monkeypatch, smoke_cfg):
    """A tiny bundle logged and registered in a private store; the working folder is tmp_path (the
    store's artefacts go there)."""
    from ehil.config import to_dict

    monkeypatch.chdir(tmp_path)
    uri = f"sqlite:///{tmp_path / 'store.db'}"
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    mlflow.set_tracking_uri(uri)
    torch.manual_seed(0)
    write_untrained_networks(tmp_path / "models", to_dict(smoke_cfg.model), N)
    bundle = write_bundle(tmp_path / "bundle", tmp_path / "models", SafetyLimits.from_stats(STATS, alpha_max=3.5), 0.2,
                          (64, 48))
    mlflow.set_experiment("pyfunc")
    with mlflow.start_run():
        info, version = log_pouring_model(bundle, "ehil-pouring")
    return bundle, info, version


def pour_frames(n=6):
    from ehil.sim.world import PouringWorld

    w = PouringWorld(resolution=(160, 120))
    obs = w.reset(18, 0)
    frames = []
    for _ in range(n):
        frames.append(obs.frame)
        obs = w.step(0.3)
    return np.stack(frames)


def test_the_registered_version_loads_by_uri_and_decides_as_the_runtime(registered, tmp_path):
    bundle, info, version = registered
    assert int(version) == 1 and info.signature.params is not None
    model_dir = tmp_path / "mlruns"
    assert not list(model_dir.rglob("*.pkl")), "a model from code: nothing pickled"
    model = mlflow.pyfunc.load_model("models:/ehil-pouring/1")
    frames = pour_frames()
    for method, params in (("ehil", {}), ("bc", {"method": "bc"}),
                           ("ehil", {"goal_ml": 40.0, "capacity_ml": 81.3, "lambda": 0.1})):
        got = model.predict(frames, params=params)
        rt = Runtime.load(bundle, method)
        rt.reset(goal_ml=params.get("goal_ml"), capacity_ml=params.get("capacity_ml"), lam=params.get("lambda"))
        want = [rt.step(f) for f in frames]
        assert list(got.step) == [d.step for d in want]
        assert np.allclose(got.omega, [d.omega for d in want]) and np.allclose(got.theta, [d.theta for d in want])
        assert list(got.state) == [-1 if d.state is None else d.state for d in want]
    with pytest.raises(Exception, match="params.method"):
        model.predict(frames, params={"method": "ehil_target_view"})  # the bundle does not hold it
    with pytest.raises(ValueError, match="uint8") as wrong:
        model.predict(frames.astype(np.float32))
    assert str(wrong.value).startswith("input: frames of dtype float32") and len(str(wrong.value)) < 200
    assert model.predict(frames.astype(np.int64)).equals(model.predict(frames))  # JSON's integers, as served


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_mlflow_models_serve_answers_invocations(registered, tmp_path):
    bundle, _, _ = registered
    port = _free_port()
    mlflow_cli = [sys.executable, "-m", "mlflow", "models", "serve", "-m", "models:/ehil-pouring/1",
                  "--env-manager", "local", "-h", "127.0.0.1", "-p", str(port)]
    # The scoring server is uvicorn, which MLflow starts from PATH: the environment's own.
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"}
    server = subprocess.Popen(mlflow_cli, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        frames = pour_frames(3)
        body = json.dumps({"inputs": frames.tolist(), "params": {"method": "bc"}}).encode()
        deadline, answer = time.time() + 120, None
        while time.time() < deadline and answer is None:
            try:
                req = urllib.request.Request(f"http://127.0.0.1:{port}/invocations", body,
                                             {"Content-Type": "application/json"})
                answer = json.loads(urllib.request.urlopen(req, timeout=30).read())
            except (ConnectionError, urllib.error.URLError):
                assert server.poll() is None, server.stdout.read().decode()[-2000:]
                time.sleep(1)
        assert answer is not None, "the server did not answer in 2 minutes"
        rows = answer["predictions"]
        rt = Runtime.load(bundle, "bc")
        rt.reset()
        want = [rt.step(f) for f in frames]
        assert [r["step"] for r in rows] == [1, 2, 3]
        assert np.allclose([r["theta"] for r in rows], [d.theta for d in want])
        # a method the bundle does not hold: 400, and the reason is the last line of what the server says
        bad = json.dumps({"inputs": frames.tolist(), "params": {"method": "act"}}).encode()
        with pytest.raises(urllib.error.HTTPError) as refused:
            urllib.request.urlopen(urllib.request.Request(f"http://127.0.0.1:{port}/invocations", bad,
                                                          {"Content-Type": "application/json"}), timeout=30)
        said = json.loads(refused.value.read())
        assert refused.value.code == 400
        assert said["stack_trace"].strip().splitlines()[-1].startswith("ValueError: params.method is 'act'")
    finally:
        server.terminate()
        server.wait(30)
