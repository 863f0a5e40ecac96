"""DAgger of the robot's own frames for F1 and F2 (the laboratory's hierarchy_dagger): the label
stage's causal rules label what the robot poured, with slowing down where the demonstrators began
it; the paper's EHIL on the new networks is paired with the old on the same trials."""

import numpy as np
import pandas as pd
import pytest

from ehil.data.label import LabelError, phases_from_truth
from ehil.evaluation.hierarchy_dagger import expert_labels, paired_on, slowing_lag, summarise_rollouts

N = 8


def rollout(steps=60, first_out=5, retreat=40, stop_flow=50, full_at=30, capacity=100.0):
    """A pour's trace: drink from ``first_out`` to ``stop_flow``, the target filling to ``full_at``
    (at 93 % there), the robot tilting back from ``retreat``."""
    t = np.arange(steps)
    flowing = (t >= first_out) & (t < stop_flow)
    fill = np.clip((t - first_out) / (full_at - first_out), 0, None) * 0.93
    fill = np.where(t < stop_flow, fill, fill[stop_flow - 1])
    omega = np.where(t >= retreat, -0.2, 0.1)
    return pd.DataFrame({"true_outflow_ml_s": np.where(flowing, 5.0, 0.0), "true_inflow_ml_s": np.where(flowing, 5.0, 0.0),
                         "true_in_flight_ml": np.zeros(steps), "omega": omega,
                         "true_target_ml": np.minimum(fill, 1.2) * capacity})


def test_slowing_down_begins_where_the_demonstrators_began_it_when_the_robot_is_late():
    tr = rollout(retreat=40, full_at=30)
    phase, state = expert_labels(tr, 100.0, 0.93, N)
    assert np.flatnonzero(phase == 2)[0] == 30  # at the demonstrators' fill, not the robot's retreat at 40
    assert np.flatnonzero(phase == 1)[0] == 5 and np.flatnonzero(phase == 3)[0] == 50
    assert (state[phase == 2] == N).all() and (state[phase == 3] == N + 1).all() and (state[phase == 0] == 0).all()
    assert (np.diff(phase) >= 0).all() and (np.diff(state) >= 0).all()
    # the robot's own labels (no expert) would say it slowed down at 40
    own = phases_from_truth(tr.true_outflow_ml_s, tr.true_inflow_ml_s, tr.true_in_flight_ml, tr.omega)
    assert np.flatnonzero(own == 2)[0] == 40
    assert slowing_lag(own, phase) == 10 and slowing_lag(phase, phase) == 0


def test_a_robot_that_slows_down_early_keeps_its_own_retreat():
    tr = rollout(retreat=20, full_at=45)
    phase, _ = expert_labels(tr, 100.0, 0.93, N)
    assert np.flatnonzero(phase == 2)[0] == 20
    assert slowing_lag(np.zeros(60), phase) == 60 - 20  # never slowed down: late by the rest of the pour
    assert slowing_lag(np.ones(60), np.ones(60)) is None  # nothing labelled slowing down


def test_a_robot_that_never_tilts_back_is_labelled_by_the_expert_alone():
    tr = rollout(retreat=10_000, full_at=30)
    phase, _ = expert_labels(tr, 100.0, 0.93, N)
    assert np.flatnonzero(phase == 2)[0] == 30
    # demonstrations take no expert: the rule is as before, and a pour with no retreat is refused
    with pytest.raises(LabelError, match="never retreated"):
        phases_from_truth(tr.true_outflow_ml_s, tr.true_inflow_ml_s, tr.true_in_flight_ml, tr.omega)


def test_no_drink_no_labels():
    tr = rollout().assign(true_outflow_ml_s=0.0)
    with pytest.raises(LabelError, match="never came out"):
        expert_labels(tr, 100.0, 0.93, N)


def test_an_expert_retreat_before_the_drink_comes_out_is_ignored():
    tr = rollout(retreat=40)
    phase = phases_from_truth(tr.true_outflow_ml_s, tr.true_inflow_ml_s, tr.true_in_flight_ml, tr.omega,
                              expert_retreat=2)
    assert np.flatnonzero(phase == 2)[0] == 40


def test_the_new_networks_are_paired_with_the_old_on_the_same_trials():
    key = [{"suite": "drawn", "case": "report", "scene": 2000 + s, "seed": 9 + s} for s in range(20)]
    mine = pd.DataFrame([{**k, "method": "ehil", "success": True} for k in key])
    ref = pd.DataFrame([{**k, "method": m, "success": ok} for k in key
                        for m, ok in (("ehil", k["scene"] < 2005), ("bc", False))]).sample(frac=1, random_state=1)
    p = paired_on(mine, ref, "ehil")
    assert (p["successes"], p["trials"]) == (5, 20)
    assert p["gain"]["gain"] == pytest.approx(0.75) and p["gain"]["only_with_dagger"] == 15
    assert 0 < p["gain"]["ci95"][0] < 0.75 < p["gain"]["ci95"][1]
    with pytest.raises(ValueError, match="ehil did not run the trial"):
        paired_on(mine, ref[ref.scene != 2003], "ehil")


def test_a_rounds_summary_says_how_late_the_robot_slowed_down():
    records = pd.DataFrame({"success": [True, False, True], "unlabelled": ["", "", "drink never came out"],
                            "slowing_lag_steps": [2, 6, None]})
    index = pd.DataFrame({"phase": [1, 2, 2, 3], "state": [3, N, N, N + 1], "robot_phase": [1, 1, 2, 3],
                          "robot_state": [3, 7, N, N + 1]})
    s = summarise_rollouts(records, index, N)
    assert s["unlabelled"] == 1 and s["slowing_lag_steps"] == {"median": 4.0, "mean": 4.0, "rollouts": 2}
    assert s["robot_agrees"]["phase"] == 0.75 and s["robot_agrees"]["state_N_frames_labelled"] == 2
    assert s["robot_agrees"]["state_N_frames_decided"] == 1 and s["frames_slowing_down"] == 2
