"""The deployment bundle: what a robot needs to run EHIL (and the BC baseline).

    bundle/
      manifest.json   schema version, N, k, lambda, constraints and velocities, image
                      preprocessing, class names, ONNX opset, SHA-256 of every file, git
                      commit, data hash, offline and online metrics, optional signature
      phase.onnx      F1: image batch -> phase probabilities
      state.onnx      F2: image batch -> state probabilities, f(.)
      action.onnx     F3: f(.) -> omega in rad/s
      bc.onnx         BC: image batch -> theta in rad
      state_target.onnx  F2 on the target's view (method ehil_target_view): view batch -> P(s)
      fill.onnx       the target's fill from its view (method ehil_fill_stop): view batch -> V / V_all

The networks are ONNX models (a protobuf of operators and tensors: no code, nothing pickled)
run by ONNX Runtime; ``ehil.deploy.export`` writes them. Loading (threat model in
docs/deployment.md) checks, before any network is parsed: the format and schema version,
the manifest's digest, its signature when a key is configured (``EHIL_BUNDLE_KEY`` or
``EHIL_BUNDLE_KEY_FILE``: an unsigned or wrongly signed bundle is then refused), that the
folder holds exactly the files the manifest lists, the checksums of the files of the
methods asked for (only those are read), and that lambda and every constraint lie within
the robot's physical limits (``RobotLimits``). Each refusal is a BundleError naming the file
and the field.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import onnxruntime as ort

from ehil.policy.methods import get_method, method_from_config, networks_of

SCHEMA_VERSION = 2  # 2: ONNX networks (1 held torch.export programs, which torch may unpickle)
FORMAT = "ehil-deployment-bundle"
MANIFEST = "manifest.json"
KEY_ENV, KEY_FILE_ENV = "EHIL_BUNDLE_KEY", "EHIL_BUNDLE_KEY_FILE"
SIGNATURE_ALGORITHM = "HMAC-SHA256"


class BundleError(ValueError):
    pass


@dataclass(frozen=True)
class RobotLimits:
    """The robot's physical limits; a bundle whose constraints leave them is refused.

    Defaults: the paper's UR16e arm (Section II-A) with the source cup in its gripper: the
    pouring tilt runs from upright (0) to the lip straight down at most (90 deg), and a wrist
    joint turns at most 180 deg/s (pi rad/s, the UR16e's technical specifications)."""

    theta_max: float = math.radians(90.0)  # rad
    omega_max: float = math.pi  # rad/s


def model_file(name: str) -> str:
    """The bundle's file of a network (phase, state, action, bc)."""
    return f"{name}.onnx"


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _canonical(manifest: dict, leave_out: tuple[str, ...]) -> bytes:
    body = {k: v for k, v in manifest.items() if k not in leave_out}
    return json.dumps(body, sort_keys=True, separators=(",", ":")).encode()


def manifest_digest(manifest: dict) -> str:
    """SHA-256 of the manifest without its digest and signature: it detects accidents, not attacks
    (anyone can recompute it); the signature is what an attacker without the key cannot forge."""
    return hashlib.sha256(_canonical(manifest, ("manifest_digest", "signature"))).hexdigest()


def signing_key() -> bytes | None:
    """The configured key: ``EHIL_BUNDLE_KEY`` (the key itself) or ``EHIL_BUNDLE_KEY_FILE`` (a file
    holding it); None when neither is set."""
    if os.environ.get(KEY_ENV):
        return os.environ[KEY_ENV].encode()
    if os.environ.get(KEY_FILE_ENV):
        path = Path(os.environ[KEY_FILE_ENV])
        try:
            key = path.read_bytes().strip()
        except OSError as e:
            raise BundleError(f"{path}: the signing key file ({KEY_FILE_ENV}) cannot be read: {e}") from None
        if not key:
            raise BundleError(f"{path}: the signing key file ({KEY_FILE_ENV}) is empty")
        return key
    return None


def sign(manifest: dict, key: bytes) -> dict:
    """The manifest's signature: an HMAC over everything but the signature (the checksums in it
    cover the networks)."""
    value = hmac.new(key, _canonical(manifest, ("signature",)), hashlib.sha256).hexdigest()
    return {"algorithm": SIGNATURE_ALGORITHM, "value": value}


def check_signature(manifest: dict, key: bytes, where: Path) -> None:
    sig = manifest.get("signature")
    if not isinstance(sig, dict) or "value" not in sig:
        raise BundleError(f"{where}: field 'signature' is missing; a signing key is configured, so only signed "
                          f"bundles load (export with {KEY_ENV} or {KEY_FILE_ENV} set)")
    if sig.get("algorithm") != SIGNATURE_ALGORITHM:
        raise BundleError(f"{where}: field 'signature.algorithm' is {sig.get('algorithm')!r}, expected "
                          f"{SIGNATURE_ALGORITHM!r}")
    if not hmac.compare_digest(str(sig["value"]), sign(manifest, key)["value"]):
        raise BundleError(f"{where}: field 'signature' does not match (signed with another key, or changed since)")


def _number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise BundleError(f"{where} is {value!r}, expected a finite number")
    return float(value)


def check_limits(manifest: dict, robot: RobotLimits, where: Path) -> None:
    """lambda and the constraints within what B(.) and the robot allow, field by field."""
    lam = manifest.get("lambda")
    if lam is not None and not 0.0 <= _number(lam, f"{where}: field 'lambda'") < 1.0:
        raise BundleError(f"{where}: field 'lambda' is {lam!r}, expected a lead in [0, 1)")
    c = manifest.get("constraints")
    if not isinstance(c, dict):
        raise BundleError(f"{where}: field 'constraints' is missing")
    theta_max = _number(c.get("theta_max"), f"{where}: field 'constraints.theta_max'")
    if not 0.0 < theta_max <= robot.theta_max:
        raise BundleError(f"{where}: field 'constraints.theta_max' is {theta_max:.4g} rad, outside the robot's "
                          f"(0, {robot.theta_max:.4g}] rad")

    def within(key, low, high, unit):
        table = c.get(key)
        if not isinstance(table, dict) or not table:
            raise BundleError(f"{where}: field 'constraints.{key}' is {table!r}, expected a table of [low, high]")
        for k, pair in table.items():
            field = f"constraints.{key}.{k}"
            if not isinstance(pair, (list, tuple)) or len(pair) != 2:
                raise BundleError(f"{where}: field '{field}' is {pair!r}, expected [low, high]")
            lo, hi = (_number(v, f"{where}: field '{field}'") for v in pair)
            if not low <= lo <= hi <= high:
                raise BundleError(f"{where}: field '{field}' is [{lo:.4g}, {hi:.4g}] {unit}, outside the robot's "
                                  f"[{low:.4g}, {high:.4g}] {unit}")

    within("omega_bounds_per_state", -robot.omega_max, robot.omega_max, "rad/s")
    within("theta_bounds_per_phase", 0.0, theta_max, "rad")
    for key in ("omega_approach", "omega_leave"):
        if abs(_number(c.get(key), f"{where}: field 'constraints.{key}'")) > robot.omega_max:
            raise BundleError(f"{where}: field 'constraints.{key}' is {c[key]:.4g} rad/s, beyond the robot's "
                              f"{robot.omega_max:.4g} rad/s")
    alpha = c.get("alpha_max")
    if alpha is not None and not _number(alpha, f"{where}: field 'constraints.alpha_max'") > 0:
        raise BundleError(f"{where}: field 'constraints.alpha_max' is {alpha!r}, expected a positive rad/s^2 or null")


def check_views(manifest: dict, method, where: Path) -> None:
    """Each view the method's networks read is described: a box inside the frame and a resolution."""
    for network, name in method.views.items():
        field = f"views.{name}"
        view = (manifest.get("views") or {}).get(name)
        if not isinstance(view, dict):
            raise BundleError(f"{where}: field '{field}' is missing (network {network!r} of {method.name!r} reads it)")
        box, size = view.get("box"), view.get("resize")
        if not isinstance(box, list) or len(box) != 4:
            raise BundleError(f"{where}: field '{field}.box' is {box!r}, expected [x0, y0, x1, y1]")
        x0, y0, x1, y1 = (_number(b, f"{where}: field '{field}.box'") for b in box)
        if not (0.0 <= x0 < x1 <= 1.0 and 0.0 <= y0 < y1 <= 1.0):
            raise BundleError(f"{where}: field '{field}.box' is {box!r}, expected fractions of the frame with "
                              f"0 <= x0 < x1 <= 1 and 0 <= y0 < y1 <= 1")
        if (not isinstance(size, list) or len(size) != 2
                or not all(isinstance(v, int) and not isinstance(v, bool) and 8 <= v <= 4096 for v in size)):
            raise BundleError(f"{where}: field '{field}.resize' is {size!r}, expected [width, height] in pixels "
                              f"(8 to 4096)")


def manifest_methods(manifest: dict, where, names=None) -> dict:
    """Name -> Method of the methods a manifest holds (``names``: these): each preset of the
    fill-paced EHIL from its config in ``method_configs`` (its rules checked as they are built),
    any other by its name (the paper's; a method the bundle does not list runs on its networks if
    they are there)."""
    configs = manifest.get("method_configs") or {}
    if not isinstance(configs, dict):
        raise BundleError(f"{where}: field 'method_configs' is {configs!r}, expected name -> config")
    out = {}
    for name in (manifest.get("methods") or []) if names is None else names:
        cfg = configs.get(name)
        try:
            out[name] = get_method(name) if cfg is None else method_from_config(cfg)
        except (ValueError, TypeError, KeyError) as e:
            field = "methods" if cfg is None else f"method_configs.{name}"
            raise BundleError(f"{where}: field '{field}': {e}") from None
        if out[name].name != name:
            raise BundleError(f"{where}: field 'method_configs.{name}.name' is {out[name].name!r}, expected {name!r}")
    return out


def read_manifest(path, methods=None, robot: RobotLimits | None = None, key: bytes | None = None) -> dict:
    """The manifest of a bundle, checked (see the module's doc) for ``methods`` (default: all it
    holds). ``key``: the signing key (default: the configured one, ``signing_key()``)."""
    path = Path(path)
    mf = path / MANIFEST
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
    key = signing_key() if key is None else key
    if key is not None:
        check_signature(manifest, key, mf)
    held = manifest.get("methods") or []
    if not held or not isinstance(held, list) or not all(isinstance(m, str) for m in held):
        raise BundleError(f"{mf}: field 'methods' is {held!r}, expected a list of method names")
    # Only the methods asked for are built (a preset's rules checked): a bad one does not stop the others.
    wanted = list(manifest_methods(manifest, mf, held if methods is None else list(methods)).values())
    files = manifest.get("files")
    if not isinstance(files, dict):
        raise BundleError(f"{mf}: field 'files' is missing")
    present = {p.name for p in path.iterdir()} - {MANIFEST}
    unknown = sorted(present - set(files))
    if unknown:
        raise BundleError(f"{path / unknown[0]}: not listed in the manifest (a bundle holds only what it lists; "
                          f"unknown: {unknown})")
    for meth in wanted:
        lacking = [k for k in meth.networks if model_file(k) not in files]
        if lacking:
            raise BundleError(f"{path}: the bundle holds {manifest['methods']} (networks {sorted(files)}), not the "
                              f"{lacking} that {meth.name!r} needs")
    for meth in wanted:
        check_views(manifest, meth, mf)
        problems = meth.manifest_problems(manifest)
        if problems:
            raise BundleError(f"{mf}: {problems[0]} (method {meth.name!r})")
    for name in map(model_file, networks_of(wanted)):
        f = path / name  # only the files of the methods asked for are read
        if not f.is_file():
            raise BundleError(f"{f}: missing (listed in the manifest)")
        if sha256(f) != files[name]:
            raise BundleError(f"{f}: checksum mismatch (the file was changed after export)")
    check_limits(manifest, robot or RobotLimits(), mf)
    return manifest


class OnnxNetwork:
    """One network of the bundle in ONNX Runtime: a float32 batch in, its outputs (numpy) out."""

    def __init__(self, path: Path, threads: int = 1):
        options = ort.SessionOptions()
        options.intra_op_num_threads = int(threads)  # a control loop steps one frame at a time
        options.inter_op_num_threads = 1
        options.log_severity_level = 3
        self.session = ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
        self.input = self.session.get_inputs()[0].name
        self.outputs = [o.name for o in self.session.get_outputs()]

    def __call__(self, x: np.ndarray) -> list[np.ndarray]:
        return self.session.run(None, {self.input: np.ascontiguousarray(x, dtype=np.float32)})


@dataclass
class Bundle:
    path: Path
    manifest: dict
    models: dict  # network name -> OnnxNetwork

    @property
    def n_states(self) -> int:
        return int(self.manifest["n_states"])


def load_bundle(path, methods=None, robot: RobotLimits | None = None, key: bytes | None = None,
                threads: int = 1) -> Bundle:
    """A checked bundle (``read_manifest``) with the networks of ``methods`` (default: all it holds)."""
    path = Path(path)
    manifest = read_manifest(path, methods, robot, key)
    models = {}
    for name in networks_of(manifest_methods(manifest, path / MANIFEST, methods or manifest["methods"]).values()):
        try:
            models[name] = OnnxNetwork(path / model_file(name), threads)
        except Exception as e:  # a checksum-verified file that is no ONNX model this runtime reads
            raise BundleError(f"{path / model_file(name)}: not an ONNX model ONNX Runtime can run "
                              f"(exported with opset {manifest.get('onnx_opset')}): {str(e)[:300]}") from None
    return Bundle(path, manifest, models)
