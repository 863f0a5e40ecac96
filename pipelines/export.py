"""DVC stage `export`: the deployment bundle (ONNX networks and a manifest
with constraints, lambda, preprocessing, checksums, provenance and the offline and online
metrics), checked by loading it back, logged to MLflow and registered in its model registry."""

import json
import shutil
import sys
from pathlib import Path

import mlflow
import mlflow.onnx
from tqdm import tqdm

from ehil.config import load_params, paths
from ehil.deploy.bundle import load_bundle
from ehil.deploy.export import write_bundle
from ehil.deploy.pyfunc_model import log_pouring_model
from ehil.evaluation.lambda_tuning import read_tuned_lambda
from ehil.policy.constraints import limits_from_labels
from ehil.policy.methods import configure, networks_of, read_demonstrators
from ehil.tracking import data_hash, digest_files, git_commit, publish
from ehil.vocabulary import model_path

# What `dvc metrics show` lists; file sizes and the bundle's path are in breakdowns/export.json.
HEADLINE = ("lambda", "matches_evaluated_bundle", "registered.version")


def log_networks(bundle_dir: Path) -> dict:
    """Every ONNX network of the bundle as a logged model of the run (MLflow's onnx flavour: the
    .onnx file, no code, nothing pickled), with its signature from one all-zero frame through
    ONNX Runtime: the run's Models tab lists them, `mlflow.onnx.load_model` and
    `mlflow.pyfunc.load_model` load each one by its models:/ URI."""
    import numpy as np
    import onnx
    import onnxruntime as ort
    from mlflow.models import infer_signature

    uris = {}
    for path in tqdm(sorted(Path(bundle_dir).glob("*.onnx")), desc="logging networks to MLflow", unit="network"):
        session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        inp = session.get_inputs()[0]
        x = np.zeros([d if isinstance(d, int) else 1 for d in inp.shape], np.float32)
        y = dict(zip([o.name for o in session.get_outputs()], session.run(None, {inp.name: x})))
        info = mlflow.onnx.log_model(onnx.load(str(path)), name=path.stem, signature=infer_signature({inp.name: x}, y))
        uris[path.stem] = info.model_uri
    return uris


def register(report: dict, bundle, name: str):
    """The bundle as the run's artefacts and as a logged MLflow model (pyfunc, with its signature),
    registered as a new version of ``name``: ``mlflow.pyfunc.load_model("models:/<name>/<version>")``
    and ``mlflow models serve`` run it."""
    def inside(run):
        mlflow.log_artifacts(str(bundle.path), "bundle")
        client = mlflow.MlflowClient()
        log_networks(bundle.path)
        _, version = log_pouring_model(bundle.path, name)
        version = str(version)
        for k, v in {"lambda": str(bundle.manifest["lambda"]), "git.commit": bundle.manifest["git_commit"],
                     "methods": ",".join(bundle.manifest["methods"])}.items():
            client.set_model_version_tag(name, version, k, v)
        report["registered"] = {"name": name, "version": int(version), "model_uri": f"models:/{name}/{version}"}
    return inside


def shipped_table3(offline: dict, methods) -> dict:
    """Table III's figures of the bundle's networks only (evaluate_offline evaluates every trained one)."""
    keys = offline.get("table3_keys", {})
    missing = [m for m in methods if m not in keys]
    if missing:
        raise ValueError(f"breakdowns/offline.json: field 'table3_keys' has no {missing} (deploy.methods): run "
                         f"evaluate_offline again (dvc repro evaluate_offline)")
    shipped = {k for m in methods for k in keys[m]}
    return {split: {k: v for k, v in row.items() if k in shipped} for split, row in offline["table3"].items()}


def main() -> None:
    cfg = load_params(overrides=sys.argv[1:])
    configure(cfg)  # the config's method (with a run's overrides) in place of its preset file
    p, dep = paths(cfg), cfg.deploy
    tuning = json.loads(Path("breakdowns/tune_lambda.json").read_text())
    offline = json.loads(Path("breakdowns/offline.json").read_text())
    online = json.loads(Path("breakdowns/online.json").read_text())
    limits = limits_from_labels(p["labels"], dep.alpha_quantile)
    out = Path(dep.bundle_dir)
    if out.exists():
        shutil.rmtree(out)
    online_summary = {k: online[k] for k in ("success", "adaptability", "manipulability",
                                             "robustness", "drawn", "trials") if k in online}
    methods = list(dep.methods)
    extra = {"git_commit": git_commit(), "data_hash": data_hash(cfg), "profile": str(cfg.profile),
             "lambda_tuning": {k: tuning[k] for k in ("lambda", "episodes", "per_scene_helps")},
             "metrics": {"offline": shipped_table3(offline, methods), "online": online_summary}}
    write_bundle(out, p["models"], limits, read_tuned_lambda(p["models"]), cfg.data.ingest.resolution,
                 int(cfg.data.ingest.fps), extra, methods=methods,
                 demonstrators=read_demonstrators(p["labels"], required=False), progress=True)
    bundle = load_bundle(out)  # refuse to ship what does not load
    same = {f: bundle.manifest["files"][f] == h for f, h in online.get("bundle_files_sha256", {}).items()}
    report = {"bundle": str(out), "files": {f: (out / f).stat().st_size for f in bundle.manifest["files"]},
              "lambda": bundle.manifest["lambda"], "matches_evaluated_bundle": all(same.values()) if same else None}
    publish("export", cfg, report, headline=HEADLINE, logged=(), metrics_artifact="export.json",
            data_hash=digest_files([model_path(p["models"], k) for k in networks_of(methods)]),
            inside=register(report, bundle, str(dep.registered_model)))
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
