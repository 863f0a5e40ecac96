"""The target's view (method ehil_target_view, issue 12): the crop, its ingest, its F2 in the
bundle and runtime, and its trials beside the paper's EHIL."""

import json
import shutil

import cv2
import numpy as np
import pandas as pd
import pytest
import torch

from ehil.data.ingest import check_aligned
from ehil.deploy.bundle import BundleError, load_bundle, manifest_digest
from ehil.deploy.runtime import Runtime
from ehil.evaluation.online import plan_trials
from ehil.models.inference import to_tensor
from ehil.vocabulary import crop_view

N = 8
BOX = [0.365, 0.513, 0.865, 0.974]  # conf/data/default.yaml's


def test_a_view_is_the_same_region_of_the_frame_at_any_resolution():
    img = np.zeros((240, 320, 3), np.uint8)
    img[123:234, 117:277] = 200  # the box's pixels at 320x240
    v = crop_view(img, BOX)
    assert v.shape == (111, 160, 3) and (v == 200).all()
    half = cv2.resize(img, (160, 120), interpolation=cv2.INTER_AREA)
    vh = crop_view(half, BOX)
    assert vh.shape[:2] == (55, 80) and vh.mean() > 190  # the same region, at half the resolution
    for bad in ([0.5, 0.5, 0.4, 0.9], [-0.1, 0.0, 0.5, 0.5], [0.0, 0.0, 1.2, 1.0]):
        with pytest.raises(ValueError, match="view box"):
            crop_view(img, bad)


def test_the_target_view_shows_the_target_of_every_scene(smoke_cfg):
    """The box from the camera's calibration holds the target's rim, whole, in the world's frames."""
    from ehil.sim.render import VIEW_X, VIEW_Y
    from ehil.sim.scenes import load_scenes

    x0, y0, x1, y1 = BOX
    width, height = VIEW_X[1] - VIEW_X[0], VIEW_Y[1] - VIEW_Y[0]
    for s in load_scenes().values():  # metres of the camera plane the box holds, against each target
        r, top = s.container.rim_radius, s.container.height + 0.004
        assert VIEW_X[0] + x0 * width < -r - 0.01 and VIEW_X[0] + x1 * width > r + 0.01, s.id
        assert VIEW_Y[1] - y1 * height < 0.0 and VIEW_Y[1] - y0 * height > top + 0.01, s.id


def test_ingest_of_a_view_writes_the_same_frames_cropped(recorded, dataset, tmp_path):
    from ehil.data.ingest import ingest, load_frames

    src, _ = recorded
    view = ingest(src, tmp_path / "view", (36, 25), workers=1, progress=False, box=BOX)
    frames = load_frames(view.out_dir)
    assert frames.shape[1:] == (25, 36, 3) and len(frames) == len(load_frames(dataset))
    check_aligned(dataset, view.out_dir)  # the labels index both by sample
    # Frame 10 of the first episode: the crop of the decoded video frame, resized.
    first = json.loads((view.out_dir / "episodes.json").read_text())[0]
    cap = cv2.VideoCapture(str(src / first["path"] / "video.mp4"))
    for _ in range(11):
        ok, img = cap.read()
    cap.release()
    want = cv2.cvtColor(cv2.resize(crop_view(img, BOX), (36, 25), interpolation=cv2.INTER_AREA), cv2.COLOR_BGR2RGB)
    assert np.array_equal(frames[first["first_sample"] + 10], want)
    assert "view: the box" in (view.out_dir / "report.md").read_text()
    # A view of other episodes is refused, naming the file.
    other = tmp_path / "other"
    shutil.copytree(view.out_dir, other)
    idx = pd.read_parquet(other / "index.parquet")
    idx.iloc[:-3].to_parquet(other / "index.parquet", index=False)
    with pytest.raises(ValueError, match=r"other/index\.parquet.*not those of"):
        check_aligned(dataset, other)


@pytest.fixture(scope="module")
def view_bundle(tmp_path_factory, smoke_cfg):
    """Untrained networks of the smoke profile's size, the target-view F2 among them, exported."""
    from conftest import write_view_bundle

    from ehil.config import to_dict

    return write_view_bundle(tmp_path_factory.mktemp("view_bundle"), to_dict(smoke_cfg.model), N, BOX,
                             ("ehil", "bc", "ehil_target_view"), seed=1)


def test_the_variant_reads_its_state_from_the_target_view(view_bundle):
    from ehil.models import io
    from ehil.sim.world import PouringWorld

    bundle = load_bundle(view_bundle / "bundle")
    m = bundle.manifest
    assert m["views"]["target"]["box"] == BOX and m["views"]["target"]["resize"] == [36, 25]
    assert "state_target.onnx" in m["files"] and m["models"]["state_target"]["view"] == "target"
    frame = PouringWorld(resolution=(160, 120)).reset(18, 0).frame
    net = io.load(view_bundle / "models" / "state_target" / "model.pt")[0]
    rgb = cv2.cvtColor(cv2.resize(crop_view(frame, BOX), (36, 25), interpolation=cv2.INTER_AREA), cv2.COLOR_BGR2RGB)
    with torch.no_grad():
        want = torch.softmax(net(to_tensor(rgb[None])), -1)[0].numpy()
    variant, paper = Runtime(bundle, "ehil_target_view"), Runtime(bundle, "ehil")
    got, base = variant.infer(frame), paper.infer(frame)
    assert np.abs(got["state_probs"] - want).max() < 1e-5  # the view's F2, through ONNX Runtime
    assert np.abs(got["state_probs"] - base["state_probs"]).max() > 1e-4  # not the paper's F2
    assert np.array_equal(got["phase_probs"], base["phase_probs"]) and got["omega"] == base["omega"]
    d = variant.step(frame)
    assert len(d.state_probs) == N + 2 and d.rules
    # The same frame at another camera resolution crops the same region.
    assert Runtime(bundle, "ehil_target_view").infer(cv2.resize(frame, (320, 240)))["state_probs"].shape == (N + 2,)


def test_a_bundle_with_a_bad_or_missing_view_is_refused_by_field(view_bundle, tmp_path):
    for i, (edit, match) in enumerate([
            (lambda m: m["views"]["target"].update(box=[0.6, 0.5, 0.4, 0.9]), r"views\.target\.box"),
            (lambda m: m["views"]["target"].update(resize=[36, 2]), r"views\.target\.resize"),
            (lambda m: m.pop("views"), r"views\.target' is missing")]):
        b = tmp_path / f"b{i}"
        shutil.copytree(view_bundle / "bundle", b)
        m = json.loads((b / "manifest.json").read_text())
        edit(m)
        m["manifest_digest"] = manifest_digest(m)
        (b / "manifest.json").write_text(json.dumps(m))
        with pytest.raises(BundleError, match=match):
            load_bundle(b, methods=["ehil_target_view"])
        load_bundle(b, methods=["ehil"])  # the paper's EHIL reads no view: it still loads


def test_the_variant_runs_on_the_paper_ehils_trials(smoke_cfg):
    ev = smoke_cfg.evaluate
    trials = plan_trials(ev, N, methods=("ehil", "bc", "ehil_target_view"))
    by = lambda suite, method: [(t.case, t.scene, t.seed) for t in trials if t.suite == suite and t.method == method]  # noqa: E731
    for suite in ("success", "adaptability", "manipulability"):
        assert by(suite, "ehil") and by(suite, "ehil_target_view") == by(suite, "ehil"), suite
    assert by("success", "bc") == by("success", "ehil") and not by("adaptability", "bc")
    assert by("lambda", "ehil") and not by("lambda", "ehil_target_view")
    paper = plan_trials(ev, N)  # the default: the paper's two methods, as before
    assert {t.method for t in paper} == {"ehil", "bc"}
    assert [t for t in trials if t.method != "ehil_target_view"] == paper
