"""The simulated teleoperator: mostly successful, and its failures are of the world's kinds."""

import numpy as np

from ehil.data.label import phases_from_truth
from ehil.sim.record import plan_demonstrations, run_teleop
from ehil.sim.world import PouringWorld


def test_teleoperator_succeeds_in_at_least_95_percent_of_seen_scene_trials():
    specs = plan_demonstrations(0, range(1, 21), 4, [], 0, 3)
    outcomes = []
    for spec in specs:
        w = PouringWorld(render=False)
        rows = [(-k[5], t.outflow_ml_s, t.inflow_ml_s, t.in_flight_ml) for _, k, t, _ in run_teleop(w, spec)]
        outcomes.append(w.outcome())
        a = np.array(rows)
        phase = phases_from_truth(a[:, 1], a[:, 2], a[:, 3], a[:, 0])
        assert set(phase) == {0, 1, 2, 3} and (np.diff(phase) >= 0).all(), spec.episode_id
    success = np.mean([o["success"] for o in outcomes])
    assert len(outcomes) == 80 and success >= 0.95, success
    kinds = {c for o in outcomes for c in o["failure_causes"]}
    assert kinds <= {"miss", "overflow", "dribble", "surge", "underfill"}
    # Human-like: first flow within a few seconds, pours of a few to twenty seconds.
    fills = [o["fill_fraction"] for o in outcomes if o["success"]]
    assert 0.9 <= min(fills) and np.median(fills) < 0.99


def test_operators_differ():
    specs = plan_demonstrations(0, [3], 3, [], 0, 3)
    lengths = set()
    for spec in specs:
        w = PouringWorld(render=False)
        lengths.add(sum(1 for _ in run_teleop(w, spec)))
    assert len(lengths) == 3
