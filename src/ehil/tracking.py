"""MLflow tracking for every stage run: a local SQLite store by default, any
server through ``MLFLOW_TRACKING_URI``."""

from __future__ import annotations

import contextlib
import fnmatch
import hashlib
import json
import os
import re
import socket
import subprocess
import sys
import urllib.parse
from contextlib import contextmanager
from pathlib import Path

from ehil.config import paths, repo_root, to_dict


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


LARGE_FILE = 64 << 20
SAMPLES = 256


def digest_files(paths) -> str:
    """md5 over the names and contents of the given files (folders walked in sorted order).

    Files over 64 MiB (the frame array) are fingerprinted by their size and 256 evenly spaced
    64 KiB blocks: a re-rendered or re-ingested dataset changes nearly every block."""
    h = hashlib.md5()
    for p in sorted(Path(p) for p in paths):
        files = sorted(q for q in p.rglob("*") if q.is_file()) if p.is_dir() else [p]
        for f in files:
            h.update(str(f.relative_to(p.parent)).encode())
            size = f.stat().st_size
            with open(f, "rb") as fh:
                if size > LARGE_FILE:
                    h.update(str(size).encode())
                    for i in range(SAMPLES):
                        fh.seek(i * (size - (1 << 16)) // (SAMPLES - 1))
                        h.update(fh.read(1 << 16))
                else:
                    for chunk in iter(lambda: fh.read(1 << 20), b""):
                        h.update(chunk)
    return h.hexdigest()


class TrackingError(RuntimeError):
    """The MLflow store could not be reached or written; says which, and what was kept."""


# MLflow retries an unreachable server 7 times with exponential backoff, minutes in all; a stage
# should say so in seconds. MLFLOW_HTTP_REQUEST_* set in the environment win.
BOUNDED_HTTP = {"MLFLOW_HTTP_REQUEST_MAX_RETRIES": "2", "MLFLOW_HTTP_REQUEST_BACKOFF_FACTOR": "1",
                "MLFLOW_HTTP_REQUEST_TIMEOUT": "20"}


def _said(e: Exception) -> str:
    return f"{type(e).__name__}: {' '.join(str(e).split())[:300]}"


def data_hash(cfg, dataset=None) -> str:
    """What a training read: the labels, the index and the frames (fingerprinted) of ``dataset``
    (default: the ingested whole frames)."""
    p = paths(cfg)
    d = p["dataset"] if dataset is None else Path(dataset)
    return digest_files([p["labels"] / "labels.parquet", d / "index.parquet", d / "frames.npy"])


BREAKDOWNS = Path("breakdowns")


def select(doc: dict, patterns) -> dict:
    """The part of a nested metrics document that the dotted ``patterns`` name, nested as in
    ``doc``; each part is a key or a shell pattern of keys (``success.*.overall.rate``,
    ``*_adjacent_fraction``). A pattern may name a leaf or a whole sub-document."""
    out: dict = {}
    for pattern in patterns:
        _select(doc, pattern.split("."), out)
    return out


def _select(doc, parts, out: dict) -> None:
    if not isinstance(doc, dict):
        return
    head, rest = parts[0], parts[1:]
    for key in [k for k in doc if fnmatch.fnmatchcase(str(k), head)]:
        value = doc[key]
        if not rest:
            out[key] = value
        elif isinstance(value, dict):
            sub = out.setdefault(key, {})
            _select(value, rest, sub)
            if not sub:
                del out[key]


def write_metrics(stage: str, metrics: dict, json_default=None, headline=None) -> Path:
    """``metrics/<stage>.json``, the stage's figures file: ``{"<stage>": figures}``, so that
    a figure's name in `dvc metrics show <file>` and `dvc exp show` is ``<stage>.<key>``
    (``online.success.ehil.overall.rate``), the name it has in every MLflow run (``numbers``).
    With ``headline`` (dotted patterns, see ``select``) it holds only those figures, and the whole
    document goes to ``breakdowns/<stage>.json`` (per scene, per case, sizes, checksums: a
    cache: false output that git versions beside it; a figure there is ``<stage>.<its key>``)."""
    path = Path("metrics") / f"{stage}.json"
    path.parent.mkdir(exist_ok=True)
    doc = json.loads(json.dumps(metrics, default=json_default))
    if headline is not None:
        BREAKDOWNS.mkdir(exist_ok=True)
        (BREAKDOWNS / f"{stage}.json").write_text(json.dumps(doc, indent=2) + "\n")
        doc = select(doc, headline)
    path.write_text(json.dumps({stage: doc}, indent=2) + "\n")
    return path


def read_metrics(stage: str, root: Path = Path(".")) -> dict:
    """The figures of ``metrics/<stage>.json`` (what ``write_metrics`` wrote), without the stage's key."""
    path = Path(root) / "metrics" / f"{stage}.json"
    doc = json.loads(path.read_text())
    if not isinstance(doc, dict) or stage not in doc:
        raise ValueError(f"{path}: no field {stage!r}; the file was written by another version: rerun its stage")
    return doc[stage]


def numbers(metrics: dict, document: str | None = None) -> dict:
    """Every number in a nested metrics dict, flattened to MLflow metric names (a.b.c), under
    ``document`` where given: ``numbers(doc, "online")`` names ``online.success.ehil.overall.rate``,
    as DVC names it. One figure, one name, in DVC and in every MLflow run."""
    flat = flatten({document: metrics} if document else metrics)
    return {re.sub(r"[^\w./ -]", "_", k): float(v) for k, v in flat.items()
            if isinstance(v, (int, float)) and not isinstance(v, bool)}


def publish(stage: str, cfg, metrics: dict, *, metrics_name: str | None = None, data_hash: str | None = None,
            logged=None, artifacts=(), metrics_artifact: str | None = None, inside=None,
            json_default=None, headline=None) -> str:
    """The end of every stage that is not a training: ``metrics/<metrics_name>.json`` (default:
    the stage's name; only the ``headline`` figures where given, the whole document then in
    ``breakdowns/``) first (it is the stage's result, kept whatever happens to the tracking
    server), then the stage's MLflow run with the config, the figures ``logged`` names (dotted
    patterns, see ``select``; default: every number of ``metrics``), each named
    ``<metrics_name>.<key>`` as in DVC, ``artifacts`` (paths, or (path, folder) pairs) and the
    whole metrics as a JSON artefact. The headline figures also go to the pipeline's parent run. ``inside(run)`` does
    more in the run (it may add to ``metrics``, which is then written again). Returns the run's id."""
    import mlflow

    name = metrics_name or stage
    path = write_metrics(name, metrics, json_default, headline)
    try:
        with stage_run(stage, cfg, data_hash) as run:
            if inside is not None:
                inside(run)
                path = write_metrics(name, metrics, json_default, headline)
            mlflow.log_metrics(numbers(metrics if logged is None else select(metrics, logged), name))
            for a in artifacts:
                file, folder = (a, None) if isinstance(a, (str, Path)) else a
                mlflow.log_artifact(str(file), folder)
            mlflow.log_dict(json.loads(json.dumps(metrics, default=json_default)), metrics_artifact or f"{name}.json")
            log_to_parent(numbers(json.loads(path.read_text())))
    except Exception as e:  # noqa: BLE001 - the stage's results are kept; say so
        what = str(e) if isinstance(e, TrackingError) else f"stage {stage}: MLflow: {_said(e)}"
        raise TrackingError(f"{what}; the stage's outputs are kept and {path} is written: rerun the stage "
                            f"(dvc repro {stage}) when the store is back") from e
    return run.info.run_id


def log_to_parent(figures: dict) -> None:
    """The active stage run's headline figures, on its parent run too, by the same names: a
    `dvc repro` run in the MLflow UI then shows the pipeline's results, and runs of two pipelines
    compare in one table."""
    import mlflow
    from mlflow.entities import Metric

    active = mlflow.active_run()
    parent = active.data.tags.get("mlflow.parentRunId") if active is not None else None
    if not parent or not figures:
        return
    ts = _now_ms()
    batch = [Metric(k, v, ts, 0) for k, v in figures.items()]
    client = mlflow.MlflowClient()
    for i in range(0, len(batch), 1000):  # MLflow takes at most 1000 metrics a call
        client.log_batch(parent, metrics=batch[i:i + 1000])


def _now_ms() -> int:
    import time

    return int(time.time() * 1000)


def _process_start_ms(proc=None) -> int | None:
    """When this process (or ``proc``) started: a stage's run lasts from then, not from when it
    opened its run after the work."""
    try:
        import psutil

        return int((proc or psutil.Process()).create_time() * 1000)
    except Exception:  # noqa: BLE001 - no psutil: the run starts now
        return None


EXPERIMENT_KIND = {"mlflow.experimentKind": "custom_model_development"}  # the UI's model-training view


ARTIFACTS = "mlartifacts"  # the default store's artefacts, beside mlflow.db


def relocate_store(root: Path | None = None) -> list[str]:
    """Point the default store (``<root>/mlflow.db``) at its own checkout's artefacts. MLflow writes
    absolute artefact locations into the store; a copied or moved checkout would read (and write)
    the old checkout's ``mlartifacts/``. An earlier checkout is one whose ``mlartifacts/`` an
    experiment names; every location under it is rewritten to this checkout (experiments, runs,
    logged models, the registry's versions). Returns the earlier roots it moved from; nothing to do returns []. Runs before
    every stage's run; ``python -m ehil.tracking relocate`` runs it by hand (before ``mlflow ui``)."""
    import sqlite3

    root = Path(root or repo_root()).resolve()
    db = root / "mlflow.db"
    if tracking_uri(root) != f"sqlite:///{db}" or not db.is_file():
        return []  # a server, or a store of the user's choosing: its locations are its own
    with contextlib.closing(sqlite3.connect(db, timeout=30)) as con:
        try:
            found = [r[0] for r in con.execute("SELECT DISTINCT artifact_location FROM experiments")]
        except sqlite3.DatabaseError:
            return []  # not a store yet (or not MLflow's): MLflow says what is wrong when it opens it
        earlier = sorted({Path(urllib.parse.unquote(urllib.parse.urlparse(a).path)).parent for a in found
                          if a and a.startswith("file://") and a.rstrip("/").endswith("/" + ARTIFACTS)} - {root})
        if not earlier:
            return []
        tables = [r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type = 'table'")]
        with con:
            for old in earlier:  # the old checkout's paths, as URIs and as plain paths (MLflow's Default's mlruns/)
                for a, b in ((old.as_uri() + "/", root.as_uri() + "/"), (f"{old}/", f"{root}/")):
                    for table in tables:
                        for col in [c[1] for c in con.execute(f'PRAGMA table_info("{table}")')
                                    if any(t in str(c[2]).upper() for t in ("CHAR", "TEXT", "CLOB"))]:
                            con.execute(f'UPDATE "{table}" SET "{col}" = ? || substr("{col}", ?) '
                                        f'WHERE substr("{col}", 1, ?) = ?', (b, len(a) + 1, len(a), a))
    return [str(r) for r in earlier]


def _experiment_id(mlflow, name: str, root: Path) -> str:
    exp = mlflow.get_experiment_by_name(name)
    if exp is not None:
        if not any(exp.tags.get(k) for k in EXPERIMENT_KIND):  # a user's own choice stays
            for k, v in EXPERIMENT_KIND.items():
                mlflow.MlflowClient().set_experiment_tag(exp.experiment_id, k, v)
        return exp.experiment_id
    location = None
    if mlflow.get_tracking_uri().startswith("sqlite:"):
        location = (root / ARTIFACTS).as_uri()  # artefacts beside the local store (relocate_store)
    return mlflow.create_experiment(name, artifact_location=location, tags=EXPERIMENT_KIND)


def _dvc_invocation():
    """The `dvc repro` / `dvc exp run` process this stage runs under, if any (walks up the process tree)."""
    try:
        import psutil

        proc = psutil.Process().parent()
        while proc is not None:
            cmd = " ".join(proc.cmdline())
            if "dvc" in cmd and (" repro" in cmd or " exp" in cmd):
                return proc, cmd
            proc = proc.parent()
    except Exception:  # no psutil, or a process we may not inspect: no grouping, nothing lost
        return None
    return None


def _dvc_parent_run(mlflow, exp_id: str, profile: str = "") -> str | None:
    """One parent run per `dvc repro`: its stages (separate processes) find it by the dvc process's
    identity. It starts when dvc started, carries the profile and the git commit, is RUNNING
    while a stage runs and ends when the last stage ended (each stage moves its end on)."""
    found = _dvc_invocation()
    if found is None:
        return None
    proc, cmd = found
    key = f"{socket.gethostname()}:{proc.pid}:{int(proc.create_time())}"
    client = mlflow.MlflowClient()
    runs = client.search_runs([exp_id], filter_string=f"tags.`ehil.repro_key` = '{key}'", max_results=1)
    if runs:
        run_id = runs[0].info.run_id
        client.update_run(run_id, status="RUNNING")
        return run_id
    args = cmd.split()
    after = args[next((i for i, a in enumerate(args) if a == "dvc" or a.endswith("/dvc")), 0) + 1:]
    name = "dvc " + " ".join(a for a in after if not a.startswith("/"))[:80]  # `dvc repro`, `dvc exp run -S ...`
    run = client.create_run(exp_id, start_time=_process_start_ms(proc), run_name=name.strip(),
                            tags={"ehil.repro_key": key, "ehil.kind": "dvc-repro", "git.commit": git_commit(),
                                  "profile": profile, "dvc.command": cmd[:250], **machine_tags()})
    client.log_param(run.info.run_id, "profile", profile)
    return run.info.run_id


# The libraries whose kernels make the numbers (constraints.txt pins their versions).
NUMERIC_LIBRARIES = ("numpy", "opencv-python-headless", "torch", "onnxruntime", "av", "lightning")


def machine_tags() -> dict:
    """What besides the code and the data makes a run's low bits: the CPU, the instruction set
    its libraries were pinned to (ehil.cpu_dispatch), their versions. Two runs that differ here
    may differ in their figures' last digits, and in the closed loop's trials near a threshold."""
    from importlib.metadata import PackageNotFoundError, version

    from ehil import cpu_dispatch

    def ver(name):
        try:
            return version(name)
        except PackageNotFoundError:
            return "-"
    return {"ehil.cpu": cpu_dispatch.cpu_model()[:250], "ehil.cpu_dispatch": cpu_dispatch.describe()[:250],
            "ehil.libraries": " ".join(f"{n}=={ver(n)}" for n in NUMERIC_LIBRARIES)}


@contextmanager
def stage_run(stage: str, cfg, data_hash: str | None = None, *, from_process_start: bool = True):
    """One MLflow run for one stage, from the stage process's start: resolved config as params
    and artefact, tags naming the git commit, the DVC stage and a hash of the data read.
    ``EHIL_PARENT_RUN_ID`` nests it (a sweep); under `dvc repro` it nests in the pipeline's run.
    ``from_process_start=False``: the run starts now (a sweep's job: its process runs every job)."""
    import mlflow

    root = repo_root()
    uri = tracking_uri(root)
    for name, value in BOUNDED_HTTP.items():  # a user's own setting wins
        os.environ.setdefault(name, value)
    repro_parent = None
    try:
        moved = relocate_store(root)
        if moved:
            print(f"the MLflow store {root / 'mlflow.db'} pointed at the artefacts of {', '.join(moved)}: "
                  f"it now points at {root / ARTIFACTS}", file=sys.stderr)
        mlflow.set_tracking_uri(uri)
        params = to_dict(cfg)
        exp_id = _experiment_id(mlflow, params.get("mlflow", {}).get("experiment", "ehil"), root)
        tags = {"ehil.stage": stage, "dvc.stage": stage, "git.commit": git_commit(root),
                "profile": str(params.get("profile", "")), **machine_tags()}
        if data_hash:
            tags["data.hash"] = data_hash
        parent = os.environ.get("EHIL_PARENT_RUN_ID")
        if not parent:
            parent = repro_parent = _dvc_parent_run(mlflow, exp_id, tags["profile"])
        if parent:
            tags["mlflow.parentRunId"] = parent
        start = _process_start_ms() if from_process_start else _now_ms()
        created = mlflow.MlflowClient().create_run(exp_id, start_time=start, tags=tags, run_name=stage)
        mlflow.set_experiment(experiment_id=exp_id)  # the run's own: a process's earlier active experiment would refuse it
        run = mlflow.start_run(run_id=created.info.run_id)
    except Exception as e:  # noqa: BLE001 - any failure to reach the store, named
        raise TrackingError(f"stage {stage}: the MLflow tracking store at {uri} cannot be used: "
                            f"{_said(e)}") from e
    status = "FAILED"
    try:
        with run:
            flat = {k: (str(v)[:500]) for k, v in flatten(params).items()}
            items = list(flat.items())
            for i in range(0, len(items), 100):  # MLflow takes at most 100 params a call
                mlflow.log_params(dict(items[i:i + 100]))
            mlflow.log_dict(params, "config.yaml")
            yield run
        status = "FINISHED"
    finally:
        if repro_parent:  # the pipeline's run lasts until its last stage ends
            try:
                mlflow.MlflowClient().set_terminated(repro_parent, status=status, end_time=_now_ms())
            except Exception:  # noqa: BLE001 - the stage's own run is what matters
                pass


def child_run(name: str, tags: dict | None = None):
    """A run nested under the active one (a hierarchy inside an experiment job)."""
    import mlflow

    parent = mlflow.active_run()
    return mlflow.start_run(run_name=name, nested=True, experiment_id=parent.info.experiment_id,
                            tags={"ehil.stage": name, **(tags or {})})


try:
    from hydra.experimental.callback import Callback as _HydraCallback
except ImportError:  # pragma: no cover - hydra is a dependency
    _HydraCallback = object


class SweepParentRun(_HydraCallback):
    """Hydra callback: a multirun (``-m``) gets one MLflow parent run; every job's run nests under it
    (through ``EHIL_PARENT_RUN_ID``, which launchers pass on to their worker processes)."""

    def on_multirun_start(self, config, **kwargs) -> None:
        import mlflow

        root = repo_root()
        mlflow.set_tracking_uri(tracking_uri(root))
        exp_id = _experiment_id(mlflow, config.mlflow.experiment, root)
        overrides = " ".join(config.hydra.overrides.task)
        run = mlflow.MlflowClient().create_run(exp_id, run_name=f"sweep {overrides}"[:250],
                                                tags={"ehil.kind": "sweep", "git.commit": git_commit(root),
                                                      "sweep.overrides": overrides})
        os.environ["EHIL_PARENT_RUN_ID"] = run.info.run_id
        self.run_id = run.info.run_id

    def on_multirun_end(self, config, **kwargs) -> None:
        import mlflow

        mlflow.MlflowClient().set_terminated(self.run_id)
        os.environ.pop("EHIL_PARENT_RUN_ID", None)


if __name__ == "__main__":  # python -m ehil.tracking relocate
    if sys.argv[1:] != ["relocate"]:
        sys.exit("usage: python -m ehil.tracking relocate   (point a copied or moved checkout's mlflow.db at its "
                 "own mlartifacts/)")
    moved = relocate_store()
    print(f"moved from {', '.join(moved)} to {repo_root() / ARTIFACTS}" if moved else "nothing to move")
