"""Explainability: the failure criteria (the paper's three, the goal transition, the rehearsal's
majority) on hand-made sequences and their score, the logical graph and its editing (the
controller's s_goal, one code path), failure traces, and Grad-CAM maps that have the frame's
size and follow the decisive region."""

import json

import numpy as np
import pandas as pd
import pytest
import torch

from ehil.explain.graph import LogicalGraph
from ehil.explain.prediction import (
    failure_criteria,
    first_held,
    goal_offset,
    goal_tolerance,
    goal_violation,
    rehearsal_predicts_success,
    score,
    suppress_flicker,
)
from ehil.explain.tracing import failure_trace, initial_state
from ehil.policy.constraints import SafetyLimits
from ehil.policy.controller import EhilController
from ehil.policy.transition import desired_states, goal_state

N = 8
GOOD_PHASES = [0] * 5 + [1] * 14 + [2] * 3 + [3] * 3
GOOD_STATES = [0] * 5 + [1, 1, 2, 2, 3, 3, 4, 4, 5, 5, 6, 6, 7, 7] + [N] * 3 + [N + 1] * 3


def test_a_sequence_that_follows_the_logic_predicts_success():
    assert failure_criteria(GOOD_PHASES, GOOD_STATES, N) == []


def test_criterion_1_a_transition_backwards():
    states = list(GOOD_STATES)
    states[12:16] = [3, 3, 3, 3]  # 4, 4 -> back to 3 for four frames
    v = failure_criteria(GOOD_PHASES, states, N)
    assert [x.criterion for x in v] == [1] and "state goes back 4 -> 3" in v[0].detail
    phases = list(GOOD_PHASES)
    phases[20] = 1  # slowing down -> pouring for one frame
    assert {x.criterion for x in failure_criteria(phases, GOOD_STATES, N)} == {1}


def test_criterion_2_a_phase_skipped():
    phases = [0] * 5 + [2] * 17 + [3] * 3  # approaching straight to slowing down
    v = failure_criteria(phases, GOOD_STATES, N)
    assert 2 in {x.criterion for x in v} and any("skips 0 -> 2" in x.detail for x in v)
    v = failure_criteria([0] * 10 + [3] * 15, [0] * 10 + [N + 1] * 15, N)
    assert any("never determined" in x.detail for x in v)


def test_criterion_3_a_jump_of_more_than_three_states_below_n():
    states = list(GOOD_STATES)
    states[7:11] = [6, 6, 6, 6]  # 1, 1 -> 6: five states in one frame
    v = failure_criteria(GOOD_PHASES, states, N)
    assert 3 in {x.criterion for x in v}
    # Jumping to N (the slowing down) is no violation of criterion 3: the robot decided to stop.
    states = [0] * 5 + [1] * 14 + [N] * 3 + [N + 1] * 3
    assert 3 not in {x.criterion for x in failure_criteria(GOOD_PHASES, states, N)}
    assert 3 not in {x.criterion for x in failure_criteria(GOOD_PHASES, GOOD_STATES, N, max_jump=3)}


def test_flicker_shorter_than_min_run_is_ignored():
    states = list(GOOD_STATES)
    states[13] = 2  # a single frame back to 2
    assert failure_criteria(GOOD_PHASES, states, N, min_run=1)
    assert failure_criteria(GOOD_PHASES, states, N, min_run=3) == []
    assert suppress_flicker([1, 1, 5, 1, 1, 2, 2, 2], 2).tolist() == [1, 1, 1, 1, 1, 2, 2, 2]


def test_criterion_4_the_goal_transition_against_the_label():
    labelled = np.array(GOOD_STATES)  # N first labelled at frame 19
    at_n = labelled >= N
    late = labelled.copy()
    late[19:24] = 7  # F2 keeps reading 7 for five frames after the label's N
    assert goal_offset(at_n, at_n) == 0
    assert goal_offset(late >= N, at_n) == 5
    early = labelled.copy()
    early[15:19] = N
    assert goal_offset(early >= N, at_n) == -4
    assert goal_offset(np.zeros_like(at_n), at_n) == len(labelled) - 19  # never: late by the rest
    assert goal_offset(at_n, np.zeros_like(at_n)) is None  # the label never reaches N: nothing to compare
    flicker = labelled.copy()
    flicker[10] = N  # one frame of N long before the label: flicker (or a fill stop's frames), not the goal
    assert goal_offset(flicker >= N, at_n, frames=3) == 0 and goal_offset(flicker >= N, at_n) == -9
    assert first_held([1, 0, 1, 1, 0, 1, 1, 1], 3) == 5 and first_held([1, 1], 3) is None
    tol = goal_tolerance([1, 2, 2, -3, None, 2], 0.8)
    assert 2.0 < tol <= 3.0
    assert goal_violation(2, tol) is None and goal_violation(None, tol) is None
    v = goal_violation(5, tol, 19)
    assert v.criterion == 4 and v.step == 24 and "F2 reaches N 5 frames late" in v.detail
    assert "fill reads 0.93 full 4 frames early" in goal_violation(-4, tol, reading="fill reads 0.93 full").detail
    with pytest.raises(ValueError, match="held-out"):
        goal_tolerance([None, None], 0.95)
    with pytest.raises(ValueError, match="goal_quantile"):
        goal_tolerance([1, 2], 0.0)


def test_criterion_5_and_the_score_against_what_happened():
    assert rehearsal_predicts_success(3, 5) and not rehearsal_predicts_success(2, 5)
    assert not rehearsal_predicts_success(1, 2)  # a tie is no majority
    with pytest.raises(ValueError):
        rehearsal_predicts_success(0, 0)
    s = score([True, False, False, True], [True, False, True, False])
    assert (s["correct"], s["failures_foreseen"], s["false_alarms"], s["actual_failures"]) == (2, 1, 1, 2)
    assert s["correct_if_all_predicted_to_succeed"] == 2 and s["accuracy"] == 0.5


def sequence(states, phases, p_right=0.9):
    n = len(states)
    pp = np.full((n, 4), (1 - p_right) / 3)
    ps = np.full((n, N + 2), (1 - p_right) / (N + 1))
    pp[np.arange(n), phases] = p_right
    ps[np.arange(n), states] = p_right
    return pp, ps


def test_graph_nodes_edges_skips_and_uncertainty():
    phases = [0, 0, 1, 1, 1, 1, 2, 3]
    states = [0, 0, 1, 1, 4, 4, N, N + 1]
    pp, ps = sequence(states, phases)
    ps[4:6, 4] = 0.4  # state 4 was reached with low probability
    g = LogicalGraph.from_sequence(phases, states, pp, ps, np.arange(8) / 25, N)
    assert [(n.phase, n.state) for n in g.nodes] == [(0, 0), (1, 1), (1, 4), (2, N), (3, N + 1)]
    assert g.skipped == [2, 3, 5, 6, 7]
    jump = g.edges[1]
    assert jump.skipped == [2, 3] and jump.low_probability and jump.step == 4
    assert g.nodes[2].uncertain and not g.nodes[1].uncertain
    doc = json.loads(json.dumps(g.to_dict()))
    assert doc["visited"] == [0, 1, 4, N, N + 1] and doc["edges"][1]["skipped"] == [2, 3]


def test_editing_the_graph_is_the_controllers_s_goal():
    # The paper's scene 28 example: 90 of 150 ml skips s = 5, 6, 7.
    phases = [0, 1, 1, 1, 1, 2, 3]
    states = [0, 1, 2, 3, 4, N, N + 1]
    pp, ps = sequence(states, phases)
    g = LogicalGraph.from_sequence(phases, states, pp, ps, np.arange(7) / 25, N)
    assert g.skipped == [5, 6, 7]
    edited = g.edit_goal(goal_state(90, 150, N))
    assert edited.skipped == [] and edited.desired == [0, 1, 2, 3, 4, N, N + 1]
    stats = {"n_states": N, "omega_bounds_per_state": {str(s): [-1, 1] for s in range(N + 2)},
             "theta_bounds_per_phase": {str(c): [0, 1.5] for c in range(4)}, "omega_approach": 0.5, "omega_leave": -0.5}
    ctl = EhilController(SafetyLimits.from_stats(stats), 0.2)
    ctl.reset(goal_ml=90, capacity_ml=150)
    assert ctl.desired == edited.desired == desired_states(N, 1, 5)


def test_graph_renders_a_picture(tmp_path):
    phases, states = GOOD_PHASES, GOOD_STATES
    pp, ps = sequence(states, phases)
    out = LogicalGraph.from_sequence(phases, states, pp, ps, np.arange(len(states)) / 25, N).render(tmp_path / "g.png")
    import cv2

    img = cv2.imread(str(out))
    assert img is not None and img.shape[1] > 600


def test_failure_trace_explains_an_overflow():
    steps = 40
    states = [0] * 5 + [1] * 5 + [3] * 5 + [5] * 5 + [7] * 12 + [N] * 4 + [N + 1] * 4
    phases = [0] * 5 + [1] * 27 + [2] * 4 + [3] * 4
    pp, ps = sequence(states, phases)
    cap = 100.0
    fill = np.minimum(np.maximum(np.arange(steps) - 5, 0) * 3.5, cap)  # full at step 34, inside state 7... then N
    trace = pd.DataFrame({"trial_id": "t", "step": np.arange(1, steps + 1), "t": np.arange(1, steps + 1) / 25,
                          "phase": phases, "state": states, "omega": 0.04, "theta": 1.0, "rules": "pouring",
                          "true_target_ml": fill, "true_spilled_ml": np.maximum(fill - 99.0, 0) * 0 +
                          np.where(np.arange(steps) > 33, 2.0, 0.0),
                          **{f"p_phase_{i}": pp[:, i] for i in range(4)},
                          **{f"p_state_{i}": ps[:, i] for i in range(N + 2)}})
    record = {"trial_id": "t", "capacity_ml": cap, "success": False, "failure_causes": "overflow",
              "fill_fraction": 1.0, "s_goal": N, "initial_fill_ml": 0.0}
    doc, graph = failure_trace(record, trace, N)
    kinds = [e["kind"] for e in doc["events"]]
    assert "spill_onset" in kinds and "target_full" in kinds and "stop_pouring" in kinds
    text = " ".join(doc["explanation"])
    assert "spilling began (overflow)" in text and "never visited: [2, 4, 6]" in text
    assert doc["explanation"][-1].startswith("desired states never visited")
    assert graph.skipped == [2, 4, 6]
    assert initial_state(45, 100, N) == 4 and initial_state(0, 100, N) == 1


def test_grad_cam_has_the_frames_size_and_follows_the_decisive_region():
    from ehil.explain.gradcam import grad_cam, roi_view
    from ehil.models.networks import FeatureTrunk, PhaseNet

    rng = np.random.default_rng(0)
    torch.manual_seed(0)
    h, w = 64, 96

    def batch(n):
        x = rng.normal(0, 0.3, (n, 3, h, w)).astype(np.float32)
        y = rng.integers(0, 4, n)
        for i, c in enumerate(y):  # the class is where a bright square is: one of four quadrants
            r0, c0 = (c // 2) * (h // 2) + 8, (c % 2) * (w // 2) + 12
            x[i, :, r0:r0 + 16, c0:c0 + 20] = 2.5
        return torch.from_numpy(x), torch.from_numpy(y)

    net = PhaseNet(FeatureTrunk((8, 16, 16, 32), (1, 1, 1, 1), 8, 3), (16,), 4)
    opt = torch.optim.Adam(net.parameters(), 3e-3)
    for _ in range(80):
        x, y = batch(16)
        loss = torch.nn.functional.cross_entropy(net(x), y)
        opt.zero_grad()
        loss.backward()
        opt.step()
    x, _ = batch(1)
    x[0] = torch.from_numpy(rng.normal(0, 0.3, (3, h, w)).astype(np.float32))
    x[0, :, 8:24, 12:32] = 2.5  # the square in quadrant 0
    cam, c, probs = grad_cam(net, x)
    assert cam.shape == (h, w) and c == 0 and probs[0] > 0.8
    assert 0.0 <= cam.min() and cam.max() == pytest.approx(1.0)
    inside = cam[8:24, 12:32].mean()
    assert inside > 2 * cam[h // 2:, w // 2:].mean()  # the map sits on the square, not the opposite corner
    assert grad_cam(net, x, size=(96, 64))[0].shape == (64, 96)  # resized to another frame size
    masked = x.clone()
    masked[0, :, 8:24, 12:32] = 0.0  # mask the decisive region
    cam2, c2, probs2 = grad_cam(net, masked, class_index=0)
    assert probs2[0] < probs[0] - 0.3
    assert np.corrcoef(cam.ravel(), cam2.ravel())[0, 1] < 0.9
    frame = (rng.random((h, w, 3)) * 255).astype(np.uint8)
    view = roi_view(frame, cam, (0.0, 0.0, 0.5, 0.5), scale=2)
    assert view.shape == (2 * 32, 2 * 48, 3)


def test_precision_and_recall_of_failure_predictions():
    from ehil.explain.prediction import precision_recall

    # four tasks predicted to fail, three of them failed; five failed in all
    predicted = [False] * 4 + [True] * 6
    actual = [False, False, False, True, False, False, True, True, True, True]
    pr = precision_recall(predicted, actual)
    assert pr["precision"] == pytest.approx(3 / 4) and pr["recall"] == pytest.approx(3 / 5)
    assert pr["precision_ci95"][0] < 0.75 < pr["precision_ci95"][1] and pr["recall_ci95"][0] < 0.6 < pr["recall_ci95"][1]
    quiet = precision_recall([True] * 3, [True, False, True])  # nothing predicted to fail: no precision
    assert quiet["precision"] is None and quiet["precision_ci95"] is None and quiet["recall"] == 0.0
    assert precision_recall([False], [True])["recall"] is None  # nothing failed: no recall
    s = score(predicted, actual)
    assert (s["precision"], s["recall"]) == (pr["precision"], pr["recall"])


def test_the_drawn_tasks_are_the_first_scenes_of_a_draw():
    from omegaconf import OmegaConf

    from ehil.explain.experiments import drawn_tasks

    assert drawn_tasks(OmegaConf.create({"draw": "report", "scenes": 3})) == [{"scene": 2000}, {"scene": 2001},
                                                                              {"scene": 2002}]
    assert drawn_tasks(None) == []
    with pytest.raises(ValueError, match="explain.prediction.drawn.draw: 'nope'; the draws are design 1000-1999"):
        drawn_tasks(OmegaConf.create({"draw": "nope", "scenes": 3}))
    with pytest.raises(ValueError, match="explain.prediction.drawn.scenes: 0"):
        drawn_tasks(OmegaConf.create({"draw": "design", "scenes": 0}))
