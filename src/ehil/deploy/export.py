"""Writing a deployment bundle (``ehil.deploy.bundle`` reads it): the trained networks of the
methods, wrapped as each method ships them (``Method.export_modules``), exported to ONNX with
a dynamic batch, and the manifest, signed when a key is configured."""

from __future__ import annotations

import json
import logging
import warnings
from pathlib import Path

import torch
from torch.export import Dim
from tqdm import tqdm

from ehil.deploy.bundle import FORMAT, MANIFEST, SCHEMA_VERSION, manifest_digest, model_file, sha256, sign, signing_key
from ehil.policy.methods import METHODS, FillPacedEhil, get_method
from ehil.vocabulary import FPS, PHASE_NAMES, PIXEL_MAX, PIXEL_MEAN, PIXEL_STD, state_names

ONNX_OPSET = 18  # operators as of ONNX 1.13 (2022): every ONNX Runtime since 1.14 runs them


def export_onnx(module: torch.nn.Module, example: torch.Tensor, path: Path, outputs: list[str]) -> Path:
    """One network as a single-file ONNX model with a dynamic batch (torch.export, then ONNX)."""
    logging.getLogger("torch.onnx").setLevel(logging.ERROR)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(module.eval(), (example,), str(path), input_names=["x"], output_names=list(outputs),
                          dynamo=True, opset_version=ONNX_OPSET, external_data=False, verbose=False,
                          dynamic_shapes=({0: Dim("batch", min=1, max=4096)},))
    _strip_stack_traces(path)
    return path


def _strip_stack_traces(path: Path) -> None:
    """torch.onnx writes each node's Python stack trace into the model (``pkg.torch.onnx.stack_trace``:
    absolute paths of this machine's checkout and virtual environment). They go: a bundle names
    no machine, and the same networks export to the same bytes from any checkout."""
    import onnx

    model = onnx.load(str(path))
    graphs = [model.graph, *(f for f in model.functions)]
    for graph in graphs:
        for node in graph.node:
            kept = [p for p in node.metadata_props if not p.key.endswith("stack_trace")]
            del node.metadata_props[:]
            node.metadata_props.extend(kept)
            graphs.extend(a.g for a in node.attribute if a.type == onnx.AttributeProto.GRAPH)
    onnx.save(model, str(path))


def write_bundle(out_dir, models_dir, limits, lam: float | None, resolution, fps: int = FPS, extra: dict | None = None,
                 methods=("ehil", "bc"), key: bytes | None = None, demonstrators: dict | None = None,
                 progress: bool = False) -> Path:
    """Export the trained networks of ``models_dir`` for ``methods`` (names, or Method objects) and
    write the manifest. ``resolution`` is the networks' input (width, height); ``lam`` B(.)'s
    lambda (None only for methods that read none, such as BC alone); ``demonstrators`` where the
    operators slowed down (``read_demonstrators``: the fill-paced presets stop by it); ``extra``
    adds provenance and metrics; ``key`` signs the manifest (default: the configured key, if any);
    ``progress`` draws a bar over the networks (the export stage's)."""
    out_dir, models_dir = Path(out_dir), Path(models_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if not methods:
        raise ValueError("methods: none given")
    methods = [get_method(m) for m in methods]
    if lam is None and any(m.uses_lambda for m in methods):
        raise ValueError(f"methods {[m.name for m in methods]}: a lambda for B(.) is needed (stage tune_lambda "
                         f"chooses it)")
    paced = [m for m in methods if isinstance(m, FillPacedEhil)]
    if paced and demonstrators is None:
        raise ValueError(f"methods {[m.name for m in paced]}: where the demonstrators slowed down is needed "
                         f"(demonstrators: the label stage's demonstrators.json)")
    exported, info = {}, {}
    for method in methods:
        modules, minfo = method.export_modules(models_dir)
        for e in modules:  # a network several methods run on (every EHIL variant's F1, F2, F3) is exported once
            exported[e.name] = e
        for k, v in minfo.items():
            info.setdefault(k, v)
    exported = list(exported.values())
    n_states = info["n_states"]
    w, h = (int(v) for v in resolution)
    views = info.get("views", {})  # crops of the frame some networks read, each at its own resolution
    examples = {"image": torch.zeros(2, 3, h, w), "features": torch.zeros(2, info.get("n_features", 0)),
                **{name: torch.zeros(2, 3, int(v["resize"][1]), int(v["resize"][0])) for name, v in views.items()}}
    files = {}
    for e in tqdm(exported, desc="exporting to ONNX", unit="network", disable=not progress):
        path = export_onnx(e.module, examples[e.example], out_dir / model_file(e.name), e.outputs)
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
        "views": {name: {"box": [float(b) for b in v["box"]], "resize": [int(r) for r in v["resize"]],
                         "box_units": "x0, y0, x1, y1 as fractions of the frame, cropped before the resize"}
                  for name, v in views.items()},
        "classes": {"phase": list(PHASE_NAMES), "state": state_names(n_states)},
        "methods": [m.name for m in methods],
        # Each preset's config (the runtime builds it from these): a fill-paced one's fill network and its
        # rules with every setting, a BC one's network. The registered methods are named alone.
        "method_configs": {m.name: m.config() for m in methods if m.name not in METHODS},
        **({"demonstrators": {k: demonstrators[k] for k in ("retreat_fill", "overshoot", "episodes")}} if paced else {}),
        "models": {e.name: {**e.doc, "outputs": list(e.outputs)} for e in exported},
        "onnx_opset": ONNX_OPSET,
        "files": files,
        "exported_with": {"torch": torch.__version__},
        **(extra or {}),
    }
    manifest["manifest_digest"] = manifest_digest(manifest)
    key = signing_key() if key is None else key
    if key is not None:
        manifest["signature"] = sign(manifest, key)
    (out_dir / MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n")
    return out_dir
