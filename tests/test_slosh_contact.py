"""The world against independent physics: the slosh mode's frequency and response, contact between
the cup and the target, where a jet lands, the tilt limit and the end of a pour, and the spills the
camera sees. Every reference number is computed here, not read from the world."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ehil.sim.geometry import ML
from ehil.sim.record import plan_demonstrations, run_teleop
from ehil.sim.render import ONE, PITCH
from ehil.sim.world import Layout, PouringWorld, ResetOptions

DEG = math.pi / 180
G = 9.81
XI = 1.8412  # first zero of J1' (Abramson, NASA SP-106, table 2.1)


def settle_at(w, angle, rate=5 * DEG, steps=50):
    while w.theta < angle - 1e-9:
        w.step(min(rate, (angle - w.theta) / w.dt))
    for _ in range(steps):
        w.step(0.0)


@pytest.mark.parametrize("source_ml", [140.0, 330.0])
def test_slosh_frequency_matches_the_cylinder_formula(source_ml):
    w = PouringWorld(render=False)
    w.reset(3, seed=0, options=ResetOptions(source_ml=source_ml))
    w.step(20 * DEG)  # one jolt, then watch the surface ring
    w.step(0.0)
    t, eta = [], []
    for _ in range(100):
        w.step(0.0)
        t.append(w.t)
        eta.append(w.slosh)
    eta = np.array(eta)
    crossings = np.flatnonzero(np.sign(eta[1:]) != np.sign(eta[:-1]))
    measured = (len(crossings) - 1) / (2 * (t[crossings[-1]] - t[crossings[0]]))
    r = w.cup.radius
    h = source_ml * ML / (math.pi * r * r)
    formula = math.sqrt(G * XI / r * math.tanh(XI * h / r)) / (2 * math.pi)
    assert 3.0 < formula < 4.0  # about 3.6 Hz for this cup
    assert measured == pytest.approx(formula, rel=0.10)


@pytest.mark.parametrize("scene", [1, 2, 3, 28])
def test_a_fast_small_wobble_below_the_critical_angle_spills_nothing(scene):
    # +-0.2 deg at 12.5 Hz (alternate steps), far above the 3.6 Hz mode, 3 deg below the critical angle.
    w = PouringWorld(render=False)
    w.reset(scene, seed=0)
    settle_at(w, w.cup.critical_angle(w.source) - 3 * DEG)
    before = sum(w.spilled.values())
    rate = 0.4 * DEG / w.dt
    for i in range(50):
        w.step(rate if i % 2 == 0 else -rate)
    assert sum(w.spilled.values()) - before < 0.1 * ML
    assert abs(w.slosh) < 1e-3  # under a millimetre of crest


def test_a_single_15_deg_s_step_from_rest_spills_nothing():
    w = PouringWorld(render=False)
    w.reset(3, seed=0)
    for _ in range(25):
        w.step(15 * DEG)
    for _ in range(25):
        w.step(0.0)
    assert sum(w.spilled.values()) == 0.0
    assert w.outcome()["spilled_ml"] == 0.0


def shake(w, amplitude_deg, frequency_factor=1.0, seconds=3.0):
    """Rock the cup about its current tilt at ``frequency_factor`` times the slosh mode's frequency."""
    th0 = w.theta
    w1, _ = w.slosh_mode()
    for i in range(int(seconds / w.dt)):
        want = th0 + amplitude_deg * DEG * math.sin(frequency_factor * w1 * (i + 1) * w.dt)
        w.step((want - w.theta) / w.dt)


def test_shaking_at_the_first_mode_throws_drink_over_the_lip():
    # Held 4 deg below the critical angle, nothing flows; shaken by 3 deg at the mode's frequency,
    # the crest climbs over the lip. Over the table (the cup moved 7.5 cm away from the target) it spills.
    w = PouringWorld(render=False)
    w.reset(3, seed=0)
    w.layout = Layout(w.layout.base, (w.layout.pivot[0] - 0.075, w.layout.pivot[1]), w.layout.grip_height)
    settle_at(w, w.cup.critical_angle(w.source) - 4 * DEG)
    assert w.outflow == 0.0 and sum(w.spilled.values()) == 0.0
    shake(w, 3.0)
    crest = 0.218 * math.pi * w.cup.radius / XI  # breaking: height / wavelength 0.218 (Penney & Price)
    assert w.spilled["surge"] > 1.0 * ML
    # The same shake at a third of the frequency (far below resonance) throws out far less.
    calm = PouringWorld(render=False)
    calm.reset(3, seed=0)
    calm.layout = w.layout
    settle_at(calm, calm.cup.critical_angle(calm.source) - 4 * DEG)
    shake(calm, 3.0, frequency_factor=1 / 3)
    assert sum(calm.spilled.values()) < 0.1 * sum(w.spilled.values())
    assert abs(w.slosh) <= crest + 1e-12


def cup_overlaps_target(w, n=400):
    """Independent check: points along the target's walls (as drawn) strictly inside the cup's body."""
    tgt = w.target
    hs = np.linspace(0.0, tgt.height, n)
    rs = np.array([tgt.radius(h) for h in hs])
    pts = []
    for side in (-1, 1):
        for off in (0.0, 0.001, 0.002):
            pts.append(np.stack([side * (rs + off), hs + w.layout.base], 1))
    pts = np.concatenate(pts)
    c, s = math.cos(w.theta), math.sin(w.theta)
    d = pts - np.array(w.layout.pivot)
    u = d[:, 0] * c - d[:, 1] * s
    v = d[:, 0] * s + d[:, 1] * c + w.layout.grip_height
    inside = (np.abs(u) < w.cup.radius - 1e-6) & (v > 1e-6) & (v < w.cup.height - 1e-6)
    return bool(inside.any())


def test_contact_stops_the_wrist_and_is_reported():
    w = PouringWorld(render=False)
    w.reset(5, seed=0)
    # Hold the cup 4 cm lower than the operator would: tilting far brings its body onto the near rim.
    w.layout = Layout(w.layout.base, (w.layout.pivot[0], w.layout.pivot[1] - 0.04), w.layout.grip_height)
    contacts = 0
    for _ in range(120):
        r = w.step(60 * DEG)
        contacts += r.truth.contact
        assert not cup_overlaps_target(w)
    assert contacts > 0 and w.theta < 85 * DEG  # stopped short of the wrist's limit
    held = w.theta
    r = w.step(60 * DEG)
    assert w.theta == pytest.approx(held, abs=1e-3 * DEG) and r.truth.contact == 1
    assert abs(r.kinematics[5]) < 0.01 and r.truth.omega_cmd == pytest.approx(60 * DEG)  # motion, not command
    r = w.step(-30 * DEG)  # backing off is free
    assert r.truth.contact == 0 and w.theta < held


def test_no_cup_target_overlap_in_any_demonstration():
    specs = plan_demonstrations(0, range(1, 21), 2, range(21, 35), 1, 3)
    for spec in specs:
        w = PouringWorld(render=False)
        for _, _, truth, _ in run_teleop(w, spec):
            assert truth.contact == 0, spec.episode_id
            assert not cup_overlaps_target(w), (spec.episode_id, w.t)


@given(u=st.floats(-0.95, 0.95), depth=st.floats(0.0, 0.9), vx=st.floats(-0.5, 1.5), vy=st.floats(-1.0, 0.5),
       scene=st.sampled_from([1, 3, 13, 23, 28]))
@settings(max_examples=200, deadline=None)
def test_a_jet_from_a_lip_inside_the_rim_is_never_a_miss(u, depth, vx, vy, scene):
    w = PouringWorld(render=False)
    w.reset(scene, seed=0)
    y = w.rim_height - depth * w.target.height
    x = u * w.target.radius(y - w.layout.base)
    inside, _, _, _ = w._landing(x, y, vx, vy, 20 * ML)
    assert inside == 1.0


def test_the_source_can_empty_at_the_tilt_limit_and_the_episode_then_ends():
    w = PouringWorld(render=False)
    w.reset(3, seed=0, options=ResetOptions(source_ml=120.0))
    while not w.done:
        w.step(min(20 * DEG, (w.physics.theta_max_deg * DEG - w.theta) / w.dt))
    # What is left is a wetting film's worth (a 3.5 x 11 cm cup's inside holds 2-3 ml as film).
    assert w.source < 3.0 * ML and w.t < 20.0


def test_a_held_tilt_ends_once_the_trickle_has():
    w = PouringWorld(render=False)
    w.reset(3, seed=0)
    settle_at(w, w.cup.critical_angle(w.source) + 6 * DEG, steps=0)
    while not w.done:
        w.step(0.0)
    assert w.t < 20.0 and w.outflow < w.physics.trickle_ml_s * ML and w.in_flight < 0.1 * ML
    assert w.source > 100 * ML  # most of the drink is still in the cup: the pour just stopped


def test_kinematics_report_the_motion_that_happened():
    w = PouringWorld(render=False)
    w.reset(3, seed=0)
    r = w.step(-0.5)  # upright already: the wrist cannot tilt back further
    assert w.theta == 0.0 and r.kinematics[5] == 0.0 and r.truth.omega == 0.0 and r.truth.omega_cmd == -0.5
    while w.theta < w.physics.theta_max_deg * DEG - 1e-9:
        r = w.step(2.0)
    r = w.step(2.0)  # at the limit
    assert r.kinematics[5] == 0.0 and r.truth.omega == 0.0


def test_a_spill_changes_the_picture_where_it_lands():
    """Drink that misses the target lands on the table: its puddle darkens the table there, the
    background far from it is untouched."""
    def episode(pour):
        w = PouringWorld(resolution=(160, 120))
        w.reset(28, seed=3)
        om = 0.0
        tc = w.cup.critical_angle(w.source)
        for i in range(200):
            want = 60 * DEG if (pour and w.t < 3 and w.theta < tc + 30 * DEG) else -40 * DEG
            om = om + max(min(want - om, 5.5 * w.dt), -5.5 * w.dt)
            r = w.step(om)
        return w, r.frame.astype(float)

    spilled, with_spill = episode(True)
    _, without = episode(False)
    assert spilled.spilled["miss"] > 1.0 * ML and spilled.puddles
    puddle = max(spilled.puddles, key=lambda p: p.volume)
    rend = spilled._renderer
    radius = puddle.radius(spilled.physics.puddle_depth_mm * 1e-3)
    cx, cy = rend.px([(puddle.x, -0.5 * PITCH * radius)])[0] / ONE  # fixed-point pixels to pixels
    ys, xs = np.mgrid[0:120, 0:160]
    # The inner half of the puddle's drawn half-ellipse.
    near = (((xs - cx) / (0.5 * radius * rend.px_per_m)) ** 2
            + ((ys - cy) / max(0.25 * PITCH * radius * rend.px_per_m, 0.6)) ** 2) < 1.0
    diff = np.abs(with_spill - without).mean(axis=2)
    assert near.sum() > 3 and diff[near].mean() > 20.0
    assert diff[:20, :40].mean() < 3.0  # the wall far from the spill: sensor noise only


@pytest.mark.slow
def test_no_cup_target_overlap_in_the_default_demonstration_set():
    """Every step of every pour `dvc repro` records (conf/data: seed 0, 16 per seen scene, 2 per unseen)."""
    from ehil.config import compose

    cfg = compose()
    ep = cfg.data.episodes
    specs = plan_demonstrations(int(cfg.seed), list(ep.seen_scenes), int(ep.trials_per_seen_scene),
                                list(ep.unseen_scenes), int(ep.trials_per_unseen_scene), int(ep.operators))
    assert len(specs) == 348
    for spec in specs:
        w = PouringWorld(render=False)
        for _, _, truth, _ in run_teleop(w, spec):
            assert truth.contact == 0 and not cup_overlaps_target(w), (spec.episode_id, w.t)
