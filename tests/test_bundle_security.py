"""A bundle tried as an attacker would (docs/deployment.md, threat model): a re-digested manifest
with limits no robot has, pickles in place of the networks, an extra file, a bundle that is
not signed or signed with another key, and a BC-only load that must not read EHIL's files."""

import io
import json
import pickle
import shutil
import zipfile

import numpy as np
import pytest
from test_deploy import limits, tiny_bundle  # noqa: F401 - the module's fixture, reused

from ehil.deploy.bundle import KEY_ENV, KEY_FILE_ENV, BundleError, RobotLimits, load_bundle, manifest_digest, sha256
from ehil.deploy.export import write_bundle
from ehil.deploy.runtime import Runtime

FRAME = np.zeros((48, 64, 3), np.uint8)


@pytest.fixture()
def bundle_copy(tiny_bundle, tmp_path):  # noqa: F811
    dst = tmp_path / "bundle"
    shutil.copytree(tiny_bundle / "bundle", dst)
    return dst


def rewrite(bundle, edit, files=None):
    """What an attacker with write access does: edit the manifest (and files), recompute the
    checksums and the unkeyed digest, so that every accident check passes."""
    m = json.loads((bundle / "manifest.json").read_text())
    edit(m)
    for name in files or ():
        m["files"][name] = sha256(bundle / name)
    m["manifest_digest"] = manifest_digest(m)
    (bundle / "manifest.json").write_text(json.dumps(m))


class Payload:
    """Unpickling this writes a marker file: proof that code from the bundle ran."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


@pytest.mark.parametrize("field,value,message", [
    ("lambda", 0.9 + 0.2, "field 'lambda'"),
    ("theta_max", 6.0, "constraints.theta_max' is 6 rad, outside the robot's"),
    ("omega", 50.0, "constraints.omega_bounds_per_state.3' is \\[-50, 50\\] rad/s, outside the robot's"),
    ("omega_leave", -9.0, "constraints.omega_leave' is -9 rad/s, beyond the robot's"),
    ("nan", float("nan"), "expected a finite number"),
])
def test_a_re_digested_manifest_outside_the_robots_limits_is_refused(bundle_copy, field, value, message):
    def edit(m):
        c = m["constraints"]
        if field == "lambda":
            m["lambda"] = value
        elif field == "theta_max":
            c["theta_max"] = value
        elif field == "omega":
            c["omega_bounds_per_state"]["3"] = [-value, value]
        elif field == "omega_leave":
            c["omega_leave"] = value
        else:
            c["omega_bounds_per_state"]["2"] = [value, 0.1]

    rewrite(bundle_copy, edit)
    with pytest.raises(BundleError, match=message):
        load_bundle(bundle_copy)
    # a robot that can do more accepts more: the limits are the robot's, not a constant
    if field == "omega":
        assert load_bundle(bundle_copy, robot=RobotLimits(omega_max=60.0)).manifest["constraints"]


@pytest.mark.parametrize("layout", ["old torch zip", "bare pickle"])
def test_a_pickle_in_place_of_a_network_is_never_unpickled(bundle_copy, tmp_path, layout):
    marker = tmp_path / "pwned"
    payload = pickle.dumps(Payload(marker))
    if layout == "old torch zip":  # what torch.export's loader falls back to torch.load(weights_only=False) for
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w") as z:
            z.writestr("archive/data.pkl", payload)
            z.writestr("archive/version", "3\n")
        payload = buf.getvalue()
    (bundle_copy / "phase.onnx").write_bytes(payload)
    rewrite(bundle_copy, lambda m: None, files=["phase.onnx"])
    with pytest.raises(BundleError, match="phase.onnx: not an ONNX model"):
        Runtime.load(bundle_copy)
    assert not marker.exists(), "the bundle's pickle ran"


def test_an_extra_file_is_refused_by_name(bundle_copy):
    (bundle_copy / "helper.py").write_text("print('hi')\n")
    with pytest.raises(BundleError, match="helper.py: not listed in the manifest"):
        load_bundle(bundle_copy)


def test_a_bc_only_load_reads_no_file_of_ehil(bundle_copy, tmp_path):
    marker = tmp_path / "pwned"
    (bundle_copy / "state.onnx").write_bytes(pickle.dumps(Payload(marker)))  # checksum now wrong, too
    rt = Runtime.load(bundle_copy, method="bc")
    assert set(rt.bundle.models) == {"bc"} and rt.step(FRAME).rules[0] == "theta = BC(o_t)"
    with pytest.raises(BundleError, match="state.onnx: checksum mismatch"):
        Runtime.load(bundle_copy)  # EHIL reads it, and refuses it
    assert not marker.exists()


def test_with_a_key_configured_only_bundles_signed_with_it_load(tiny_bundle, tmp_path, monkeypatch):  # noqa: F811
    models = tiny_bundle / "models"
    unsigned = load_bundle(tiny_bundle / "bundle").path
    monkeypatch.setenv(KEY_ENV, "the robot's secret")
    with pytest.raises(BundleError, match="field 'signature' is missing"):
        load_bundle(unsigned)
    signed = write_bundle(tmp_path / "signed", models, limits(3.5), 0.2, (64, 48), methods=("bc",))
    assert json.loads((signed / "manifest.json").read_text())["signature"]["algorithm"] == "HMAC-SHA256"
    assert load_bundle(signed).manifest["lambda"] == 0.2
    rewrite(signed, lambda m: m.update({"lambda": 0.05}))  # the attacker can recompute the digest, not the HMAC
    with pytest.raises(BundleError, match="field 'signature' does not match"):
        load_bundle(signed)
    monkeypatch.delenv(KEY_ENV)
    key_file = tmp_path / "key"
    key_file.write_text("another key\n")
    monkeypatch.setenv(KEY_FILE_ENV, str(key_file))
    resigned = write_bundle(tmp_path / "resigned", models, limits(3.5), 0.2, (64, 48), methods=("bc",))
    assert load_bundle(resigned).manifest["signature"]
    monkeypatch.setenv(KEY_ENV, "the robot's secret")  # the environment's key wins over the file
    with pytest.raises(BundleError, match="does not match"):
        load_bundle(resigned)
