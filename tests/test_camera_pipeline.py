"""A real camera's pipeline in the world (issue 38): MJPEG, auto-exposure, sensor noise and a late
frame, each drawn per episode, each leaving the physics and the undisturbed picture of the seed as
they are."""

import numpy as np
import pytest

from ehil.evaluation.online import plan_trials
from ehil.sim.render import EXPOSURE_SWING, MJPEG_QUALITY, NOISE_FACTOR
from ehil.sim.world import CAMERA_PIPELINE as PIPELINE
from ehil.sim.world import Perturbations, PouringWorld, ResetOptions


def _pour(names, steps=60, scene=18, seed=11):
    w = PouringWorld(resolution=(160, 120))
    r = w.reset(scene, seed=seed, options=ResetOptions(perturbations=Perturbations.from_names(names)))
    frames, truths = [r.frame], [r.truth]
    for k in range(steps):
        r = w.step(0.35 if k < 40 else -0.2)
        frames.append(r.frame)
        truths.append(r.truth)
    return w, np.array(frames).astype(int), truths


@pytest.mark.parametrize("name", PIPELINE)
def test_a_degradation_changes_the_picture_not_the_physics(name):
    _, plain, truth = _pour([])
    w, seen, truth2 = _pour([name])
    assert truth2 == truth  # the same pour, step for step
    assert not np.array_equal(seen, plain)
    cam = w._renderer
    if name == "mjpeg":
        assert MJPEG_QUALITY[0] <= cam.jpeg_quality <= MJPEG_QUALITY[1]
        assert 0.3 < np.abs(seen - plain).mean() < 8  # blocks and ringing, not another picture
    if name == "auto_exposure":
        ratio = seen.reshape(len(seen), -1).mean(1) / plain.reshape(len(plain), -1).mean(1)
        swing = cam.exposure[0]
        assert EXPOSURE_SWING[0] <= swing <= EXPOSURE_SWING[1] and ratio.max() - ratio.min() > 0.3 * swing
        assert 1 - 1.1 * swing < ratio.min() and ratio.max() < 1 + 1.1 * swing
    if name == "sensor_noise":
        extra = (seen - plain)[:, 10:-10, 10:-10].std()  # the added noise (clipped at 0 and 255 a little)
        lo, hi = (cam.noise_sigma * (f * f - 1) ** 0.5 for f in NOISE_FACTOR)
        assert 0.8 * lo < extra < 1.1 * hi


def test_a_late_frame_is_the_undisturbed_frame_of_a_step_or_two_before():
    _, plain, _ = _pour([])
    w, seen, _ = _pour(["frame_delay"])
    k = w._renderer.delay
    assert k in (1, 2)
    assert np.array_equal(seen[k:], plain[:-k])  # the picture the camera took k steps before
    assert all(np.array_equal(seen[i], plain[0]) for i in range(k))  # until then, the first


def test_the_robustness_suite_reads_each_case_against_its_own_seeds_undisturbed():
    from ehil.config import compose
    from pathlib import Path

    cfg = compose([], config_dir=Path(__file__).resolve().parents[1] / "conf")
    trials = [t for t in plan_trials(cfg.evaluate, 8, methods=("ehil",)) if t.suite == "robustness"]
    by = {}
    for t in trials:
        by.setdefault(t.case, []).append((t.scene, t.seed, t.perturbations))
    assert set(PIPELINE) <= set(by) and by["none"] and all(p == () for *_, p in by["none"])
    for case, rows in by.items():
        assert [r[:2] for r in rows] == [r[:2] for r in by["none"]], case  # the same scenes and world seeds
        assert case == "none" or all(p == (case,) for *_, p in rows)


def test_training_meets_the_camera_pipeline_where_its_config_asks():
    import torch

    from ehil.training.data import CameraPipeline, FrameDataset, jpeg_roundtrip

    rng = np.random.default_rng(0)
    frames = np.repeat(np.linspace(0, 255, 48, dtype=np.uint8)[None, :, None], 32, axis=0)
    frames = np.repeat(frames[None], 4, axis=0).repeat(3, axis=3)
    frames[:, 10:20, 10:30] = rng.integers(0, 255, (4, 10, 20, 3))  # detail for the JPEG to lose
    low = jpeg_roundtrip(frames[0], 20)
    assert low.shape == frames[0].shape and low.dtype == np.uint8 and not np.array_equal(low, frames[0])
    assert np.abs(jpeg_roundtrip(frames[0], 95).astype(int) - frames[0]).mean() < np.abs(low.astype(int) - frames[0]).mean()
    plain = FrameDataset(frames, np.zeros(4), {})
    torch.manual_seed(0)
    before = torch.get_rng_state()
    x0, _ = plain[0]
    assert torch.equal(torch.get_rng_state(), before)  # unset: no draw, other trainings' draws stay as they were
    both = FrameDataset(frames, np.zeros(4), {"jpeg": {"p": 1.0, "quality": [20, 20]}, "noise": {"p": 1.0, "sigma": [8, 8]}})
    x1, _ = both[0]
    assert not torch.equal(x0, x1)
    jpeg_only = FrameDataset(frames, np.zeros(4), {"jpeg": {"p": 1.0, "quality": [20, 20]}})
    from ehil.models.inference import normalise

    expect = normalise(torch.from_numpy(low).permute(2, 0, 1).float() / 255.0)
    assert torch.allclose(jpeg_only[0][0], expect)
    for bad, field in (({"jpeg": {"p": 2.0}}, "augment.jpeg.p"), ({"jpeg": {"quality": [50, 20]}}, "augment.jpeg.quality"),
                       ({"noise": {"sigma": [-1, 2]}}, "augment.noise.sigma"), ({"jpeg": {"q": 3}}, "unknown keys")):
        with pytest.raises(ValueError, match=field):
            CameraPipeline.from_config(bad)
