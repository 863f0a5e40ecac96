"""Pouring physics: mass conservation and each failure mechanism, triggered by scripted policies."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ehil.sim.geometry import ML
from ehil.sim.world import Addition, PouringWorld, ResetOptions

DEG = math.pi / 180


def run(scene, policy, options=None, seconds=30.0, seed=3):
    w = PouringWorld(render=False)
    w.reset(scene, seed=seed, options=options)
    omega = 0.0
    while not w.done and w.t < seconds:
        omega = policy(w, omega)
        w.step(omega)
        assert abs(w.mass_balance_error_ml()) < 1e-6
    return w, w.outcome()


def smooth(target, accel=5.5):
    """Chase a target angular velocity with bounded acceleration (no slosh surge)."""
    def policy(w, om):
        return om + max(min(target(w) - om, accel * w.dt), -accel * w.dt)
    return policy


@given(omegas=st.lists(st.floats(-2.0, 3.0), min_size=20, max_size=120), scene=st.sampled_from([1, 2, 3, 21]))
@settings(max_examples=25, deadline=None)
def test_mass_is_conserved_every_step(omegas, scene):
    w = PouringWorld(render=False)
    w.reset(scene, seed=1, options=ResetOptions(initial_fill_ml=10.0, additions=(Addition(0.5, 20.0),)))
    for om in omegas:
        w.step(om)
        total = w.source + w.in_flight + w.target_vol + sum(w.spilled.values())
        assert total == pytest.approx(w.initial_total + w.added, abs=1e-12)
        assert w.source >= 0 and w.target_vol <= w.target.capacity + 1e-15 and w.in_flight >= 0


def test_no_flow_below_the_critical_angle():
    w = PouringWorld(render=False)
    w.reset(3, seed=0)
    tc = w.cup.critical_angle(w.source)
    while w.theta < tc - 2 * DEG:
        w.step(2 * DEG / w.dt * 0.02)
        assert w.outflow == 0.0
    for _ in range(50):
        w.step(5 * DEG)
    assert w.outflow > 0.0


def test_stopping_the_wrist_does_not_stop_the_flow_at_once():
    # The drain lag: the reason the 'slowing down' phase exists. The stop also rings the slosh
    # mode, so the flow pulses a little on its way down.
    w = PouringWorld(render=False)
    w.reset(3, seed=0)
    while w.outflow / ML < 20.0:
        w.step(15 * DEG)
    flows = []
    for _ in range(28):
        w.step(0.0)
        flows.append(w.outflow / ML)
    assert flows[0] > 5.0 and flows[3] > 1.0
    means = [sum(flows[i:i + 7]) / 7 for i in range(0, 28, 7)]  # over one slosh period (0.28 s) each
    assert all(b < a for a, b in zip(means, means[1:]))


def test_spill_by_over_tilting_misses_the_rim():
    # A fast tip of a full cup over a narrow jug: the gush overshoots the far rim.
    def policy(w, om):
        if not hasattr(w, "_tc0"):
            w._tc0 = w.cup.critical_angle(w.source)
        want = 60 * DEG if (w.t < 3 and w.theta < w._tc0 + 30 * DEG) else -40 * DEG
        return om + max(min(want - om, 5.5 * w.dt), -5.5 * w.dt)

    _, out = run(28, policy)
    assert not out["success"]
    assert out["spilled_by_cause_ml"]["miss"] > 1.0 and "miss" in out["failure_causes"]
    assert out["spilled_by_cause_ml"]["surge"] < 0.1  # smooth: next to no slosh


def test_overflow_by_not_stopping():
    _, out = run(1, smooth(lambda w: 4 * DEG if w.theta < 85 * DEG else 0.0))
    assert out["spilled_by_cause_ml"]["overflow"] > 5.0 and "overflow" in out["failure_causes"]
    assert out["fill_fraction"] == pytest.approx(1.0)


def test_underfill_by_stopping_early():
    def want(w):
        if w.target_vol < 0.4 * w.target.capacity and w.t < 20:
            return 6 * DEG if w.outflow / ML < 15 else 0.0
        return -30 * DEG

    _, out = run(3, smooth(want, accel=3.0))
    assert out["spilled_ml"] < 1.0
    assert out["failure_causes"] == ["underfill"] and out["fill_fraction"] < 0.5


def test_dribble_at_a_long_low_flow():
    def policy(w, om):
        if w.theta < w.cup.critical_angle(w.source) - 1 * DEG:
            return 10 * DEG
        return 0.15 * DEG if w.outflow / ML < 1.0 else 0.0

    _, out = run(3, policy, seconds=40)
    assert out["spilled_by_cause_ml"]["dribble"] > 1.0 and "dribble" in out["failure_causes"]


def test_initial_fill_and_additions_count_towards_the_target():
    w = PouringWorld(render=False)
    w.reset(3, seed=0, options=ResetOptions(initial_fill_ml=50.0, additions=(Addition(0.2, 30.0, "ice", 0.4),)))
    for _ in range(25):
        w.step(0.0)
    assert w.target_vol / ML == pytest.approx(80.0, abs=1e-6)
    assert w.added / ML == pytest.approx(30.0, abs=1e-6)


def test_goal_volume_success_rule():
    w = PouringWorld(render=False)
    w.reset(28, seed=0, options=ResetOptions(goal_ml=90.0, initial_fill_ml=85.0))
    w.step(0.0)
    assert w.outcome()["success"]  # within k = 150 / 8 ml of the goal, no spill
    w.reset(28, seed=0, options=ResetOptions(goal_ml=90.0, initial_fill_ml=130.0))
    w.step(0.0)
    assert not w.outcome()["success"]


def test_nonfinite_command_is_refused():
    w = PouringWorld(render=False)
    w.reset(1, seed=0)
    with pytest.raises(ValueError, match="finite"):
        w.step(float("nan"))
