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

SCHEMA_VERSION = 1
FORMAT = "ehil-deployment-bundle"
MODEL_FILES = {"phase": "phase.pt2", "state": "state.pt2", "action": "action.pt2", "bc": "bc.pt2"}
METHOD_MODELS = {"ehil": ("phase", "state", "action"), "bc": ("bc",)}
MEAN, STD = 0.5, 0.25  # must match ehil.training.data.to_tensor (a test checks it)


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


def _export_modules(models_dir: Path, methods):
    """The trained networks of ``methods`` wrapped to take preprocessed images and give outputs
    in SI units; the number of states, the size of f(.) and BC's horizon."""
    import torch
    from torch import nn

    from ehil.models import io

    class Probabilities(nn.Module):
        def __init__(self, net):
            super().__init__()
            self.net = net

        def forward(self, x):
            return torch.softmax(self.net(x), dim=-1)

    class StateAndFeatures(nn.Module):
        def __init__(self, net):
            super().__init__()
            self.net = net

        def forward(self, x):
            f = self.net.embed(x)
            return torch.softmax(self.net.out(self.net.fc(f)), dim=-1), f

    class Scaled(nn.Module):
        def __init__(self, net, scale: float):
            super().__init__()
            self.net, self.scale = net, float(scale)

        def forward(self, x):
            return self.net(x) * self.scale

    modules, info = {}, {"n_features": 0, "bc_horizon_s": 0.0}
    if "ehil" in methods:
        phase_net, _ = io.load(models_dir / "phase" / "model.pt")
        state_net, sdoc = io.load(models_dir / "state" / "model.pt")
        action_net, adoc = io.load(models_dir / "action" / "model.pt")
        modules.update(phase=Probabilities(phase_net), state=StateAndFeatures(state_net),
                       action=Scaled(action_net, float(adoc["output_scale"])))
        info.update(n_states=int(sdoc["n_states"]), n_features=state_net.embed_features)
    if "bc" in methods:
        bc_net, bdoc = io.load(models_dir / "bc" / "model.pt")
        modules["bc"] = Scaled(bc_net, float(bdoc["output_scale"]))
        info.setdefault("n_states", int(bdoc["n_states"]))
        info["bc_horizon_s"] = float(bdoc.get("horizon_s", 0.0))
    return modules, info


def write_bundle(out_dir, models_dir, limits, lam: float, resolution, fps: int = 25, extra: dict | None = None,
                 methods=("ehil", "bc")) -> Path:
    """Export the trained networks of ``models_dir`` for ``methods`` and write the manifest.
    ``resolution`` is the networks' input (width, height); ``extra`` adds provenance and metrics."""
    import torch
    from torch.export import Dim

    from ehil.data.label import PHASE_NAMES

    out_dir, models_dir = Path(out_dir), Path(models_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    unknown = set(methods) - set(METHOD_MODELS)
    if unknown or not methods:
        raise ValueError(f"methods {sorted(methods)}: expected some of {sorted(METHOD_MODELS)}")
    modules, info = _export_modules(models_dir, methods)
    n_states, n_features, bc_horizon_s = info["n_states"], info["n_features"], info["bc_horizon_s"]
    w, h = (int(v) for v in resolution)
    batch = Dim("batch", min=1, max=4096)
    image = torch.zeros(2, 3, h, w)
    examples = {"phase": image, "state": image, "action": torch.zeros(2, n_features), "bc": image}
    files = {}
    for name, module in modules.items():  # torch.export: a graph and its weights, no Python code
        program = torch.export.export(module.eval(), (examples[name],), dynamic_shapes=({0: batch},))
        path = out_dir / MODEL_FILES[name]
        torch.export.save(program, path)
        files[path.name] = sha256(path)
    manifest = {
        "format": FORMAT,
        "schema_version": SCHEMA_VERSION,
        "n_states": n_states,
        "k": f"V_all / {n_states} (state width, a fraction 1/{n_states} of the target's capacity)",
        "k_fraction_of_capacity": 1.0 / n_states,
        "lambda": float(lam),
        "fps": int(fps),
        "constraints": limits.to_dict(),
        "preprocessing": {
            "input": "uint8 array H x W x 3, BGR (as OpenCV gives camera frames)",
            "resize": [w, h], "interpolation": "cv2.INTER_AREA", "color_order": "RGB",
            "scale": 1.0 / 255.0, "mean": MEAN, "std": STD, "layout": "NCHW float32",
        },
        "classes": {"phase": list(PHASE_NAMES),
                    "state": ["0 approaching", *[f"{s} pouring" for s in range(1, n_states)],
                              f"{n_states} slowing down", f"{n_states + 1} leaving"]},
        "methods": list(methods),
        "models": {name: doc for name, doc in {
            "phase": {"file": MODEL_FILES["phase"], "input": "image batch", "output": "P(c), 4"},
            "state": {"file": MODEL_FILES["state"], "input": "image batch",
                      "output": f"P(s), {n_states + 2}; f(.), {n_features}"},
            "action": {"file": MODEL_FILES["action"], "input": f"f(.), {n_features}", "output": "omega' rad/s"},
            "bc": {"file": MODEL_FILES["bc"], "input": "image batch", "output": "theta rad, horizon_s ahead",
                   "horizon_s": bc_horizon_s},
        }.items() if name in modules},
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
    if not methods or set(methods) - set(METHOD_MODELS):
        raise BundleError(f"{mf}: field 'methods' is {methods!r}, expected some of {sorted(METHOD_MODELS)}")
    for name in (MODEL_FILES[m] for meth in methods for m in METHOD_MODELS[meth]):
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
    import torch

    path = Path(path)
    manifest = read_manifest(path)
    models = {}
    for name in (m for meth in manifest["methods"] for m in METHOD_MODELS[meth]):
        fname = MODEL_FILES[name]
        try:
            models[name] = torch.export.load(path / fname).module()
        except Exception as e:  # a checksum-verified file that still fails: another torch version
            raise BundleError(f"{path / fname}: cannot be loaded by torch {torch.__version__} "
                              f"(exported with {manifest.get('torch_version')}): {e}") from None
    return Bundle(path, manifest, models)
