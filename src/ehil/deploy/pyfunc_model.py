"""The deployment bundle as an MLflow model (pyfunc flavour), so the registry's versions load and
serve the way MLflow users expect:

    model = mlflow.pyfunc.load_model("models:/ehil-pouring/3")
    decisions = model.predict(frames, params={"method": "ehil", "goal_ml": 90, "capacity_ml": 150})

    mlflow models serve -m models:/ehil-pouring/3 --env-manager local -p 5001
    curl -d '{"inputs": [...frames...], "params": {"method": "bc"}}' -H 'Content-Type: application/json' \
         localhost:5001/invocations

It is logged as an MLflow *model from code*: this file is the model's code, executed when the
model loads (``mlflow.models.set_model`` below), so nothing is pickled (a ``PythonModel``
instance would be, with cloudpickle). The bundle folder is the model's one artefact and loads
through ``load_bundle`` with every check it makes (checksums, limits, signature). The ``ehil``
package travels with the model (``code_paths``), so a machine with the pip requirements
alone serves it.

Input: the camera frames of one pour, in order, as one array (n, H, W, 3) uint8 BGR; every
call starts a new task. Params: ``method`` (a method the bundle holds; default its first),
``goal_ml`` and ``capacity_ml`` (a goal volume and the container's capacity; 0: fill up),
``lambda`` (B(.)'s; -1: the bundle's). Output: one row per frame: the step, t, omega and
theta commanded, phase and state (-1 for a method without them), whether the robot held
still, and the decision's reasons.
"""

from __future__ import annotations

from pathlib import Path

import mlflow
import numpy as np
import pandas as pd
from mlflow.models.signature import ModelSignature
from mlflow.types.schema import ColSpec, ParamSchema, ParamSpec, Schema, TensorSpec

from ehil.deploy.bundle import load_bundle, read_manifest
from ehil.deploy.runtime import Runtime

ARTIFACT = "bundle"
OUTPUT_COLUMNS = (("step", "long"), ("t", "double"), ("omega", "double"), ("theta", "double"), ("phase", "long"),
                  ("state", "long"), ("held", "boolean"), ("rules", "string"))
PIP_REQUIREMENTS = ("numpy", "pandas", "opencv-python-headless", "onnxruntime", "pyyaml")


def signature(methods) -> ModelSignature:
    """Frames in, one decision per frame out; the task as params."""
    params = ParamSchema([ParamSpec("method", "string", str(methods[0])), ParamSpec("goal_ml", "double", 0.0),
                          ParamSpec("capacity_ml", "double", 0.0), ParamSpec("lambda", "double", -1.0)])
    return ModelSignature(inputs=Schema([TensorSpec(np.dtype(np.uint8), (-1, -1, -1, 3))]),
                          outputs=Schema([ColSpec(t, name) for name, t in OUTPUT_COLUMNS]), params=params)


class PouringController(mlflow.pyfunc.PythonModel):
    """One pour per call: a fresh task on the runtime of the asked method, stepped on every frame."""

    def load_context(self, context) -> None:
        self.bundle = load_bundle(Path(context.artifacts[ARTIFACT]))
        self.runtimes: dict[str, Runtime] = {}

    def predict(self, context, model_input, params=None) -> pd.DataFrame:
        methods = self.bundle.manifest["methods"]
        p = {"method": methods[0], "goal_ml": 0.0, "capacity_ml": 0.0, "lambda": -1.0, **(params or {})}
        if p["method"] not in methods:
            raise ValueError(f"params.method is {p['method']!r}; this model's bundle holds {methods}")
        frames = np.asarray(model_input)
        if frames.ndim == 3:
            frames = frames[None]
        if frames.dtype != np.uint8 or frames.ndim != 4 or frames.shape[-1] != 3:
            raise ValueError(f"input: frames of shape {frames.shape} and dtype {frames.dtype}; expected (n, H, W, 3) "
                             f"uint8, BGR, the frames of one pour in order")
        goal, capacity = float(p["goal_ml"]), float(p["capacity_ml"])
        if goal > 0 and capacity <= 0:
            raise ValueError("params.goal_ml needs params.capacity_ml, the container's capacity in ml")
        rt = self.runtimes.get(p["method"]) or self.runtimes.setdefault(p["method"], Runtime(self.bundle, p["method"]))
        lam = float(p["lambda"])
        rt.reset(goal_ml=goal if goal > 0 else None, capacity_ml=capacity if goal > 0 else None,
                 lam=lam if lam >= 0 else None)
        rows = []
        for frame in frames:
            d = rt.step(np.ascontiguousarray(frame))
            rows.append({"step": d.step, "t": d.t, "omega": d.omega, "theta": d.theta,
                         "phase": -1 if d.phase is None else int(d.phase), "state": -1 if d.state is None else int(d.state),
                         "held": bool(d.held), "rules": "; ".join(d.rules)})
        return pd.DataFrame(rows, columns=[c for c, _ in OUTPUT_COLUMNS])


def log_pouring_model(bundle_dir, registered_name: str | None = None):
    """Log the bundle as this model (inside the active run) and, with ``registered_name``, register
    it as a new version. Returns MLflow's ModelInfo."""
    import ehil

    manifest = read_manifest(bundle_dir)
    return mlflow.pyfunc.log_model(
        name="pouring_controller", python_model=__file__, artifacts={ARTIFACT: str(bundle_dir)},
        code_paths=[str(Path(ehil.__file__).parent)], signature=signature(manifest["methods"]),
        pip_requirements=list(PIP_REQUIREMENTS), registered_model_name=registered_name,
        metadata={"bundle_format": manifest["format"], "schema_version": manifest["schema_version"],
                  "methods": manifest["methods"], "lambda": manifest["lambda"]})


mlflow.models.set_model(PouringController())
