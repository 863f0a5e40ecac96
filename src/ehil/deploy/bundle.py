"""The deployment bundle: what a robot needs to run EHIL (and the BC baseline), loadable
without this project's training stack.

    bundle/
      manifest.json   schema version, N, k, lambda, constraints and velocities, image
                      preprocessing, class names, SHA-256 of every file, git commit,
                      data hash, offline and online metrics
      phase.pt2       F1: image batch -> phase probabilities            (torch.export)
      state.pt2       F2: image batch -> state probabilities, f(.)      (torch.export)
      action.pt2      F3: f(.) -> omega in rad/s                        (torch.export)
      bc.pt2          BC: image batch -> theta in rad                   (torch.export)

Loading checks the schema version, the manifest's own digest and every file's checksum
before anything is deserialised, and refuses a bundle that fails with a BundleError that
names the file. Networks are torch.export programs (graphs and tensors), not pickled
Python objects.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import torch
from torch.export import Dim

from ehil.policy.methods import METHODS, get_method
from ehil.vocabulary import FPS, PHASE_NAMES, PIXEL_MAX, PIXEL_MEAN, PIXEL_STD, state_names

SCHEMA_VERSION = 1
FORMAT = "ehil-deployment-bundle"


def model_file(name: str) -> str:
    """The bundle's file of a network (phase, state, action, bc)."""
    return f"{name}.pt2"


def method_files(method) -> list[str]:
    return [model_file(kind) for kind in get_method(method).networks]


class BundleError(ValueError):
    pass


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def manifest_digest(manifest: dict) -> str:
    body = {k: v for k, v in manifest.items() if k != "manifest_digest"}
    return hashlib.sha256(json.dumps(body, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def write_bundle(out_dir, models_dir, limits, lam: float | None, resolution, fps: int = FPS, extra: dict | None = None,
                 methods=("ehil", "bc")) -> Path:
    """Export the trained networks of ``models_dir`` for ``methods`` and write the manifest.
    ``resolution`` is the networks' input (width, height); ``lam`` B(.)'s lambda (None only for
    methods that read none, such as BC alone); ``extra`` adds provenance and metrics."""
    out_dir, models_dir = Path(out_dir), Path(models_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if not methods or set(methods) - set(METHODS):
        raise ValueError(f"methods {sorted(methods)}: expected some of {sorted(METHODS)}")
    if lam is None and any(get_method(m).uses_lambda for m in methods):
        raise ValueError(f"methods {list(methods)}: a lambda for B(.) is needed (stage tune_lambda chooses it)")
    exported, info = [], {}
    for method in methods:
        modules, minfo = get_method(method).export_modules(models_dir)
        exported += modules
        for k, v in minfo.items():
            info.setdefault(k, v)
    n_states = info["n_states"]
    w, h = (int(v) for v in resolution)
    batch = Dim("batch", min=1, max=4096)
    examples = {"image": torch.zeros(2, 3, h, w), "features": torch.zeros(2, info.get("n_features", 0))}
    files = {}
    for e in exported:  # torch.export: a graph and its weights, no Python code
        program = torch.export.export(e.module.eval(), (examples[e.example],), dynamic_shapes=({0: batch},))
        path = out_dir / model_file(e.name)
        torch.export.save(program, path)
        files[path.name] = sha256(path)
    manifest = {
        "format": FORMAT,
        "schema_version": SCHEMA_VERSION,
        "n_states": n_states,
        "k": f"V_all / {n_states} (state width, a fraction 1/{n_states} of the target's capacity)",
        "k_fraction_of_capacity": 1.0 / n_states,
        "lambda": None if lam is None else float(lam),
        "fps": int(fps),
        "constraints": limits.to_dict(),
        "preprocessing": {
            "input": "uint8 array H x W x 3, BGR (as OpenCV gives camera frames)",
            "resize": [w, h], "interpolation": "cv2.INTER_AREA", "color_order": "RGB",
            "scale": 1.0 / PIXEL_MAX, "mean": PIXEL_MEAN, "std": PIXEL_STD, "layout": "NCHW float32",
        },
        "classes": {"phase": list(PHASE_NAMES), "state": state_names(n_states)},
        "methods": list(methods),
        "models": {e.name: e.doc for e in exported},
        "files": files,
        "torch_version": torch.__version__,
        **(extra or {}),
    }
    manifest["manifest_digest"] = manifest_digest(manifest)
    (out_dir / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n")
    return out_dir


@dataclass
class Bundle:
    path: Path
    manifest: dict
    models: dict  # name -> callable torch module

    @property
    def n_states(self) -> int:
        return int(self.manifest["n_states"])


def read_manifest(path) -> dict:
    """The manifest of a bundle, checked (format, schema version, digest, file checksums)."""
    path = Path(path)
    mf = path / "manifest.json"
    if not mf.is_file():
        raise BundleError(f"{mf}: no manifest (is {path} a deployment bundle? `dvc repro export` writes one)")
    try:
        manifest = json.loads(mf.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise BundleError(f"{mf}: not valid JSON ({e})") from None
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise BundleError(f"{mf}: field 'format' is {manifest.get('format') if isinstance(manifest, dict) else None!r},"
                          f" expected {FORMAT!r}")
    version = manifest.get("schema_version")
    if version != SCHEMA_VERSION:
        raise BundleError(f"{mf}: field 'schema_version' is {version!r}; this runtime reads schema version "
                          f"{SCHEMA_VERSION} (re-export the bundle with this version of ehil)")
    if manifest.get("manifest_digest") != manifest_digest(manifest):
        raise BundleError(f"{mf}: the manifest was changed after export (its digest does not match)")
    files = manifest.get("files") or {}
    methods = manifest.get("methods") or []
    if not methods or set(methods) - set(METHODS):
        raise BundleError(f"{mf}: field 'methods' is {methods!r}, expected some of {sorted(METHODS)}")
    for name in (f for meth in methods for f in method_files(meth)):
        if name not in files:
            raise BundleError(f"{mf}: field 'files' lists no checksum for {name}")
    for name, digest in files.items():
        f = path / name
        if not f.is_file():
            raise BundleError(f"{f}: missing (listed in the manifest)")
        if sha256(f) != digest:
            raise BundleError(f"{f}: checksum mismatch (the file was changed after export)")
    return manifest


def load_bundle(path) -> Bundle:
    path = Path(path)
    manifest = read_manifest(path)
    models = {}
    for name in (kind for meth in manifest["methods"] for kind in get_method(meth).networks):
        fname = model_file(name)
        try:
            models[name] = torch.export.load(path / fname).module()
        except Exception as e:  # a checksum-verified file that still fails: another torch version
            raise BundleError(f"{path / fname}: cannot be loaded by torch {torch.__version__} "
                              f"(exported with {manifest.get('torch_version')}): {e}") from None
    return Bundle(path, manifest, models)
