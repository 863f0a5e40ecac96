"""The diagnosis ladder: the true phase and state it feeds the oracle rungs agree with the
labels, the oracle is one-hot truth, and no oracle can be exported."""

import numpy as np
import pandas as pd
import pytest

from ehil.data.label import phases_from_truth, states_from_phases
from ehil.evaluation.diagnose import ORACLE_RUNGS, TruePerception, fill_reading_errors, next_true_phase, true_state
from ehil.policy.methods import known_methods
from ehil.sim.record import plan_demonstrations, run_teleop
from ehil.sim.world import PouringWorld


def demonstration(scene=17, trial=0):
    spec = plan_demonstrations(0, [scene], trial + 1, [], 0, 3)[-1]
    w = PouringWorld(render=False)
    rows = [(-k[5], t.outflow_ml_s, t.inflow_ml_s, t.in_flight_ml, t.target_ml) for _, k, t, _ in run_teleop(w, spec)]
    return w, np.array(rows)


@pytest.mark.parametrize("scene", [1, 17, 23])
def test_true_phase_follows_the_labels_where_they_are_defined_by_the_world(scene):
    w, a = demonstration(scene)
    omega, outflow, inflow, in_flight, target = a.T
    labels = phases_from_truth(outflow, inflow, in_flight, omega)
    cap = w.target.capacity * 1e6
    first_slow = int(np.flatnonzero(labels == 2)[0])
    slow_fill = (target[first_slow] + in_flight[first_slow]) / cap  # this pour's own
    phase, truth = 0, []
    for i in range(len(a)):
        phase = next_true_phase(phase, outflow[i], inflow[i], in_flight[i], (target[i] + in_flight[i]) / cap, slow_fill)
        truth.append(phase)
    truth = np.array(truth)
    assert (np.diff(truth) >= 0).all() and set(truth) == {0, 1, 2, 3}
    # Drink leaving the lip and the stream's end are the labels' own rules: the same frames.
    assert np.flatnonzero(truth >= 1)[0] == np.flatnonzero(labels >= 1)[0]
    assert abs(int(np.flatnonzero(truth >= 2)[0]) - first_slow) <= 1
    assert abs(int(np.flatnonzero(truth == 3)[0]) - int(np.flatnonzero(labels == 3)[0])) <= 3
    states = [true_state(p, v, cap, 8) for p, v in zip(truth, target)]
    assert np.mean(np.array(states) == states_from_phases(truth, target, cap, 8)) == 1.0


def test_true_perception_is_one_hot_truth_and_keeps_what_it_does_not_replace():
    w = PouringWorld(render=False)
    w.reset(17, seed=0)
    f1 = np.array([0.1, 0.7, 0.1, 0.1])
    f2 = np.full(10, 0.1)
    only_state = TruePerception(phase=False, state=True, n_states=8, slow_fill=0.9)
    out = only_state(w, {"phase_probs": f1, "state_probs": f2, "omega": 0.1})
    assert out["phase_probs"] is f1 and out["omega"] == 0.1
    assert out["state_probs"].sum() == 1.0 and int(np.argmax(out["state_probs"])) == 0  # upright, nothing poured
    both = TruePerception(phase=True, state=True, n_states=8, slow_fill=0.9)
    out = both(w, {"phase_probs": f1, "state_probs": f2, "omega": 0.1})
    assert int(np.argmax(out["phase_probs"])) == 0 and out["phase_probs"].sum() == 1.0


def test_no_oracle_is_a_method_a_bundle_could_hold():
    assert not set(ORACLE_RUNGS) & set(known_methods())
    from ehil.policy.methods import get_method

    for rung in ORACLE_RUNGS:
        with pytest.raises((KeyError, ValueError)):
            get_method(rung)


def test_the_controller_slows_down_when_either_network_brings_it_to_state_n():
    """Algorithm 2 slows down in state N, set by F1's 'slowing down' or by F2 reaching it: the delay
    is measured from whichever came first, for EHIL and for each variant, per trial."""
    import pandas as pd

    from ehil.evaluation.diagnose import slowing_delays

    n, cap = 8, 100.0
    t = np.arange(10) * 0.04
    # The truth: 94.3 % committed at step 6. Trial a: F2 reaches N at step 4 while F1 still says
    # pouring; trial b: F1 says slowing down at step 8 (the state follows it to N).
    truth = {"true_outflow_ml_s": 5.0, "true_inflow_ml_s": 5.0, "true_in_flight_ml": 0.0,
             "true_target_ml": np.array([20, 40, 60, 80, 90, 92, 95, 96, 97, 97.5])}
    a = pd.DataFrame({"trial_id": "a", "t": t, "phase": [0, 1, 1, 1, 1, 1, 1, 1, 1, 1],
                      "state": [0, 2, 4, 6, 8, 8, 8, 8, 8, 8], **truth})
    b = pd.DataFrame({"trial_id": "b", "t": t, "phase": [0, 1, 1, 1, 1, 1, 1, 1, 2, 2],
                      "state": [0, 2, 4, 6, 7, 7, 7, 7, 8, 8], **truth})
    records = pd.DataFrame({"trial_id": ["a", "b"], "method": ["ehil_target_view", "ehil"], "scene": [18, 18],
                            "capacity_ml": [cap, cap]})
    d = slowing_delays(records, pd.concat([a, b]), 0.943, n).set_index("trial_id")
    assert d.loc["a", "t_controller_s"] == pytest.approx(0.16) and d.loc["b", "t_controller_s"] == pytest.approx(0.32)
    assert d.loc["a", "t_true_s"] == pytest.approx(0.24)
    assert d.loc["a", "delay_s"] == pytest.approx(-0.08) and d.loc["b", "delay_s"] == pytest.approx(0.08)
    assert d.loc["a", "fill_at_controller_slow"] == pytest.approx(0.90) and d.loc["a", "method"] == "ehil_target_view"


def test_the_fill_readings_error_is_read_where_the_stop_acts():
    """Bias and MAE of the fill network's closed-loop readings, on pouring steps at least 80 % full only."""
    records = pd.DataFrame({"trial_id": ["a", "b", "c"], "method": ["ehil_fill_stop", "ehil_fill_stop", "ehil"],
                            "scene": [17, 21, 17], "case": ["seen", "unseen", "seen"], "capacity_ml": 200.0})
    traces = pd.DataFrame({
        "trial_id": ["a"] * 4 + ["b"] * 3 + ["c"] * 2,
        "phase": [1, 1, 1, 2, 1, 1, 0, 1, 1],
        "true_target_ml": [100.0, 170.0, 190.0, 196.0, 180.0, 190.0, 190.0, 180.0, 190.0],
        "fill_reading": [0.2, 0.87, 0.96, 0.1, 0.78, 0.83, 0.0, np.nan, np.nan]})
    got = fill_reading_errors(records, traces)
    assert set(got) == {"ehil_fill_stop"}  # the paper's EHIL reads no fill
    f = got["ehil_fill_stop"]
    assert f["diagnostic"] and f["seen"]["steps"] == 2 and f["unseen"]["steps"] == 2  # < 80 %, slowing, approaching: out
    assert f["seen"]["bias_pts"] == pytest.approx(1.5) and f["seen"]["mae_pts"] == pytest.approx(1.5)
    assert f["unseen"]["bias_pts"] == pytest.approx(-12.0) and f["per_scene"]["21"]["trials"] == 1
    assert fill_reading_errors(records, traces.drop(columns="fill_reading")) == {}
