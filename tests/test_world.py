"""The world as a bench: deterministic for a seed, a camera picture that carries the fill."""

import numpy as np

from ehil.sim.record import plan_demonstrations, run_teleop
from ehil.sim.world import Perturbations, PouringWorld, ResetOptions


def _episode(spec, resolution=(96, 72)):
    w = PouringWorld(resolution=resolution)
    return [(f.copy(), k.copy(), t.target_ml) for f, k, t, _ in run_teleop(w, spec)]


def test_deterministic_for_a_seed():
    spec = plan_demonstrations(7, [2], 1, [], 0, 3, pour_time_scale=0.5)[0]
    a, b = _episode(spec), _episode(spec)
    assert len(a) == len(b)
    assert all(np.array_equal(x[0], y[0]) and np.array_equal(x[1], y[1]) for x, y in zip(a, b))
    other = plan_demonstrations(8, [2], 1, [], 0, 3, pour_time_scale=0.5)[0]
    assert not np.array_equal(_episode(other)[0][0], a[0][0])


def test_step_interface_returns_frame_kinematics_and_truth():
    w = PouringWorld(resolution=(160, 120))
    r = w.reset(17, seed=0, options=ResetOptions(initial_fill_ml=40.0, goal_ml=150.0))
    assert r.frame.shape == (120, 160, 3) and r.frame.dtype == np.uint8
    assert r.truth.target_ml == 40.0 and r.truth.spilled_ml == 0.0
    r = w.step(0.3)
    assert r.kinematics.shape == (7,) and r.kinematics[5] == -0.3  # tilting towards the target is -wz
    assert r.truth.theta > 0 and not r.done


def test_picture_shows_how_full_the_target_is():
    """The target region darkens as coffee fills it: the picture carries the label's information."""
    def target_region(fill_ml):
        w = PouringWorld(resolution=(160, 120))
        return w.reset(17, seed=0, options=ResetOptions(initial_fill_ml=fill_ml)).frame[75:108, 82:114].astype(float)

    empty, half, full = target_region(0.0), target_region(120.0), target_region(240.0)
    assert empty.mean() > half.mean() + 5 > full.mean() + 10


def test_perturbations_change_the_picture_but_not_the_physics():
    base = PouringWorld(resolution=(160, 120))
    base.reset(5, seed=0)
    for _ in range(150):
        f0 = base.step(0.0).frame
    for name in ("hand", "stirring_stick", "plate", "occluder", "camera_shift", "lighting"):
        w = PouringWorld(resolution=(160, 120))
        r = w.reset(5, seed=0, options=ResetOptions(perturbations=Perturbations.from_names([name])))
        for _ in range(150):
            r = w.step(0.0)
        assert w.source == base.source  # same seed, same cup
        assert np.abs(r.frame.astype(int) - f0.astype(int)).mean() > 0.5, name


def test_the_lighting_table_lights_a_frame_as_multiplying_by_the_gain_does():
    """The camera's lighting is a per-channel table (cv2.LUT) built from cv2.multiply by the gain:
    every value 0..255 of every channel comes out as multiplying the frame would, so the recordings'
    pixels do not depend on which of the two ran."""
    import cv2

    w = PouringWorld(resolution=(160, 120))
    for scene, pert in ((5, Perturbations()), (21, Perturbations.from_names(["lighting"]))):
        w.reset(scene, seed=3, options=ResetOptions(perturbations=pert))
        cam = w._renderer
        every = np.repeat(np.arange(256, dtype=np.uint8)[:, None, None], 3, axis=2)  # 256 x 1 x 3
        assert np.array_equal(cv2.LUT(every, cam.lighting_lut), cv2.multiply(every, cam.gain_bgr))
        frame = cam.static.copy()
        assert np.array_equal(cv2.LUT(frame, cam.lighting_lut), cv2.multiply(frame, cam.gain_bgr))
    assert max(cam.gain_bgr[:3]) != 1.0  # a gain that changes the picture
