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
from mlflow.types.schema import ColSpec, ParamSchema, ParamSpec, Schema

from ehil.deploy.bundle import load_bundle, read_manifest
from ehil.deploy.runtime import Runtime

ARTIFACT = "bundle"
OUTPUT_COLUMNS = (("step", "long"), ("t", "double"), ("omega", "double"), ("theta", "double"), ("phase", "long"),
                  ("state", "long"), ("held", "boolean"), ("rules", "string"))
PIP_REQUIREMENTS = ("numpy", "pandas", "opencv-python-headless", "onnxruntime", "pyyaml")


def signature(methods) -> ModelSignature:
    """One decision per frame out; the task as params. The frames in are checked by ``check_frames``,
    not by an input schema: MLflow's schema check answers a wrong frame with the whole array
    before the reason (thousands of characters); ``check_frames`` says what is wrong in one line."""
    params = ParamSchema([ParamSpec("method", "string", str(methods[0])), ParamSpec("goal_ml", "double", 0.0),
                          ParamSpec("capacity_ml", "double", 0.0), ParamSpec("lambda", "double", -1.0)])
    return ModelSignature(inputs=None, outputs=Schema([ColSpec(t, name) for name, t in OUTPUT_COLUMNS]), params=params)


def check_frames(model_input) -> np.ndarray:
    """The frames of one pour as (n, H, W, 3) uint8, or a ValueError that says what is wrong in
    its first line (never the array: a pour is megabytes)."""
    frames = np.asarray(model_input)
    if frames.ndim == 3:
        frames = frames[None]
    if frames.ndim != 4 or frames.shape[-1] != 3 or not frames.size:
        raise ValueError(f"input: frames of shape {tuple(frames.shape)}; expected (n, H, W, 3), BGR, the frames of "
                         f"one pour in order")
    if np.issubdtype(frames.dtype, np.integer) and frames.dtype != np.uint8:  # JSON's integers (models serve)
        if frames.min() < 0 or frames.max() > 255:
            raise ValueError(f"input: pixel values {frames.min()}..{frames.max()}; expected 0..255 (uint8 frames)")
        frames = frames.astype(np.uint8)
    if frames.dtype != np.uint8:
        raise ValueError(f"input: frames of dtype {frames.dtype}; expected uint8 pixels 0..255, BGR (a float frame "
                         f"is ambiguous: 0..1 or 0..255)")
    return frames


class PouringController(mlflow.pyfunc.PythonModel):
    """One pour per call: a fresh task on the runtime of the asked method, stepped on every frame."""

    def load_context(self, context) -> None:
        self.bundle = load_bundle(Path(context.artifacts[ARTIFACT]))
        self.runtimes: dict[str, Runtime] = {}

    def predict(self, context, model_input: np.ndarray, params: dict | None = None) -> pd.DataFrame:
        methods = self.bundle.manifest["methods"]
        p = {"method": methods[0], "goal_ml": 0.0, "capacity_ml": 0.0, "lambda": -1.0, **(params or {})}
        if p["method"] not in methods:
            raise ValueError(f"params.method is {p['method']!r}; this model's bundle holds {methods}")
        frames = check_frames(model_input)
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
    """Log the bundle as this model (inside the active run) and, with ``registered_name``, make it a
    new version of that registered model (created where there is none). Returns MLflow's ModelInfo and the
    version (None without a name). The input example is one black frame at the networks' input."""
    import ehil

    manifest = read_manifest(bundle_dir)
    w, h = manifest["preprocessing"]["resize"]
    info = mlflow.pyfunc.log_model(
        name="pouring_controller", python_model=__file__, artifacts={ARTIFACT: str(bundle_dir)},
        code_paths=[str(Path(ehil.__file__).parent)], signature=signature(manifest["methods"]),
        input_example=np.zeros((1, int(h), int(w), 3), np.uint8), pip_requirements=list(PIP_REQUIREMENTS),
        metadata={"bundle_format": manifest["format"], "schema_version": manifest["schema_version"],
                  "methods": manifest["methods"], "lambda": manifest["lambda"]})
    if registered_name is None:
        return info, None
    client = mlflow.MlflowClient()
    if not client.search_registered_models(f"name = '{registered_name}'"):  # asked, not tried: no "already exists"
        client.create_registered_model(registered_name, description="EHIL pouring controller: the deployment "
                                       "bundle (manifest.json + ONNX networks) as a pyfunc model")
    version = client.create_model_version(registered_name, info.model_uri, run_id=info.run_id, model_id=info.model_id)
    return info, version.version


mlflow.models.set_model(PouringController())
