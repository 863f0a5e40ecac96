"""MLflow tracking for every stage run: a local SQLite store by default, any
server through ``MLFLOW_TRACKING_URI``."""

from __future__ import annotations

import hashlib
import os
import subprocess
from contextlib import contextmanager
from pathlib import Path

from ehil.config import repo_root, to_dict


def tracking_uri(root: Path | None = None) -> str:
    """``MLFLOW_TRACKING_URI`` if set, else ``sqlite:///<repo>/mlflow.db`` (the ./mlruns file store is refused by MLflow 3.13+)."""
    uri = os.environ.get("MLFLOW_TRACKING_URI")
    if uri:
        return uri
    return f"sqlite:///{(root or repo_root()) / 'mlflow.db'}"


def flatten(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


def git_commit(root: Path | None = None) -> str:
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], cwd=root or repo_root(), capture_output=True,
                              text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def digest_files(paths) -> str:
    """md5 over the names and contents of the given files (folders walked in sorted order)."""
    h = hashlib.md5()
    for p in sorted(Path(p) for p in paths):
        files = sorted(q for q in p.rglob("*") if q.is_file()) if p.is_dir() else [p]
        for f in files:
            h.update(str(f.relative_to(p.parent)).encode())
            with open(f, "rb") as fh:
                for chunk in iter(lambda: fh.read(1 << 20), b""):
                    h.update(chunk)
    return h.hexdigest()


def _experiment_id(mlflow, name: str, root: Path) -> str:
    exp = mlflow.get_experiment_by_name(name)
    if exp is not None:
        return exp.experiment_id
    location = None
    if mlflow.get_tracking_uri().startswith("sqlite:"):
        location = (root / "mlartifacts").as_uri()  # artefacts beside the local store
    return mlflow.create_experiment(name, artifact_location=location)


@contextmanager
def stage_run(stage: str, cfg, data_hash: str | None = None):
    """One MLflow run for one stage: resolved config as params and artefact, tags naming the
    git commit, the DVC stage and a hash of the data read. ``EHIL_PARENT_RUN_ID`` nests it."""
    import mlflow

    root = repo_root()
    mlflow.set_tracking_uri(tracking_uri(root))
    params = to_dict(cfg)
    exp_id = _experiment_id(mlflow, params.get("mlflow", {}).get("experiment", "ehil"), root)
    tags = {"ehil.stage": stage, "dvc.stage": stage, "git.commit": git_commit(root),
            "profile": str(params.get("profile", ""))}
    if data_hash:
        tags["data.hash"] = data_hash
    parent = os.environ.get("EHIL_PARENT_RUN_ID")
    if parent:
        tags["mlflow.parentRunId"] = parent
    with mlflow.start_run(experiment_id=exp_id, run_name=stage, tags=tags) as run:
        flat = {k: (str(v)[:500]) for k, v in flatten(params).items()}
        items = list(flat.items())
        for i in range(0, len(items), 100):  # MLflow takes at most 100 params a call
            mlflow.log_params(dict(items[i:i + 100]))
        mlflow.log_dict(params, "config.yaml")
        yield run
