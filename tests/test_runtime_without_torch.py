"""The robot-side runtime runs with numpy, OpenCV and ONNX Runtime alone: a fresh virtual
environment holding just those packages (and this project's source) loads a bundle and steps
on camera frames, deciding exactly what the runtime of the full environment decides."""

import importlib.metadata
import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT
from test_deploy import tiny_bundle  # noqa: F401 - the module's fixture, reused

from ehil.deploy.runtime import Runtime

PACKAGES = ("numpy", "opencv-python-headless", "onnxruntime")
HEAVY = ("torch", "pandas", "lightning", "mlflow", "hydra", "yaml", "matplotlib")
STEP = """
import json, sys
import numpy as np
from ehil.deploy.runtime import Runtime
rt = Runtime.load(sys.argv[1], sys.argv[2])
rt.reset()
frames = np.load(sys.argv[3])
out = [[d.phase, d.state, d.omega, d.theta] for d in map(rt.step, frames)]
print(json.dumps({"decisions": out, "heavy": sorted(m for m in %r if m in sys.modules)}))
""" % (HEAVY,)


@pytest.fixture(scope="module")
def bare_python(tmp_path_factory):
    """A venv with only numpy, OpenCV and ONNX Runtime, at this environment's versions."""
    env = tmp_path_factory.mktemp("bare") / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(env)], check=True)
    py = env / "bin" / "python"
    pins = [f"{p}=={importlib.metadata.version(p)}" for p in PACKAGES]
    res = subprocess.run([str(py), "-m", "pip", "install", "-q", *pins], capture_output=True, text=True, timeout=600)
    if res.returncode != 0:
        pytest.skip(f"cannot install {pins} from the package index: {res.stderr[-300:]}")
    have = subprocess.run([str(py), "-m", "pip", "list", "--format=json"], capture_output=True, text=True, check=True)
    names = {p["name"].lower() for p in json.loads(have.stdout)}
    assert not names & {"torch", "pandas", "lightning", "mlflow"}, names
    return py


@pytest.mark.parametrize("method", ["ehil", "bc"])
def test_the_runtime_steps_without_torch_and_decides_as_the_full_one(bare_python, tiny_bundle, tmp_path,  # noqa: F811
                                                                      method):
    from ehil.sim.world import PouringWorld

    world = PouringWorld(resolution=(160, 120))  # real camera frames of a pour, the robot tilting
    obs, frames = world.reset(18, 3), []
    for _ in range(30):
        frames.append(obs.frame)
        obs = world.step(0.6)
    np.save(tmp_path / "frames.npy", np.stack(frames))
    res = subprocess.run([str(bare_python), "-c", STEP, str(tiny_bundle / "bundle"), method, str(tmp_path / "frames.npy")],
                         capture_output=True, text=True, timeout=300, env={"PYTHONPATH": str(ROOT / "src")})
    assert res.returncode == 0, res.stderr[-3000:]
    got = json.loads(res.stdout)
    assert got["heavy"] == [], f"the runtime imported {got['heavy']}"
    rt = Runtime.load(tiny_bundle / "bundle", method)
    rt.reset()
    want = [[d.phase, d.state, d.omega, d.theta] for d in map(rt.step, frames)]
    assert got["decisions"] == want
