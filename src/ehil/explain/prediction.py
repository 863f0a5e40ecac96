"""Failure prediction before execution (paper Section III-D-1): run F1 and F2 over a
demonstration of a new task and check the phases and states they give against the task's
logic. Three criteria predict a failure:

1. a transition backwards (c(t+1) < c(t) or s(t+1) < s(t)): pouring cannot be undone;
2. a phase skipped (the phases must run approaching, pouring, slowing down, leaving);
3. a state jump larger than 3 between two frames (s(t+1) - s(t) > 3 while s(t+1) < N).

They are applied to the models' own per-frame decisions (the argmax of F1 and F2), before
B(.): B(.) never goes backwards by construction, so after it criterion 1 could not fire. A
value that lasts fewer than ``min_run`` frames counts as flicker and is ignored (a model's
single-frame slip is not a wrong logic; B(.) absorbs it online).

Two more criteria (issue 12), scored beside the paper's and reported per criterion:

4. the goal transition off: on the demonstration, what the method stops on reaches the goal
   further from the labelled frame than on demonstrations held out from training. For the
   paper's EHIL that is F2's state N (where the operator starts slowing down; Algorithm 2 stops
   on it); for a method that stops on a fill network's reading, that reading at its stop fill
   against the recorded fill. Its stop would come that much late (overflow) or early (underfill);
5. a rehearsal: the method pours the task a few times in the pouring world (other seeds than the
   scored pour), and fewer than half succeed. In this project the world is also the bench the
   prediction is scored on, so criterion 5 is as strong here as it can be; on a real rig it is
   only as good as the world's likeness to the rig.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Violation:
    criterion: int
    step: int
    detail: str


def suppress_flicker(seq, min_run: int) -> np.ndarray:
    """Runs shorter than ``min_run`` frames take the value before them (the first run is kept)."""
    seq = np.asarray(seq, dtype=int)
    if min_run <= 1 or not len(seq):
        return seq.copy()
    out = seq.copy()
    edges = np.flatnonzero(np.diff(seq)) + 1
    starts, ends = np.r_[0, edges], np.r_[edges, len(seq)]
    current = seq[0]
    for s, e in zip(starts, ends):
        if s == 0 or e - s >= min_run:
            current = seq[s]
        out[s:e] = current
    return out


def failure_criteria(phases, states, n_states: int, max_jump: int = 3, min_run: int = 1) -> list[Violation]:
    """Every violation of the three criteria in a sequence of per-frame phases and states."""
    c = suppress_flicker(phases, min_run)
    s = suppress_flicker(states, min_run)
    found = []
    for name, seq, crit in (("phase", c, 1), ("state", s, 1)):
        for f in np.flatnonzero(np.diff(seq) < 0) + 1:
            found.append(Violation(crit, int(f), f"{name} goes back {int(seq[f - 1])} -> {int(seq[f])}"))
    for f in np.flatnonzero(np.diff(c) > 1) + 1:
        found.append(Violation(2, int(f), f"phase skips {int(c[f - 1])} -> {int(c[f])}"))
    missing = sorted({0, 1, 2, 3} - set(int(x) for x in c))
    if missing:
        found.append(Violation(2, -1, f"phases {missing} never determined"))
    jumps = np.flatnonzero((np.diff(s) > max_jump) & (s[1:] < n_states)) + 1
    for f in jumps:
        found.append(Violation(3, int(f), f"state jumps {int(s[f - 1])} -> {int(s[f])} in one frame"))
    return sorted(found, key=lambda v: (v.step, v.criterion))


# Beyond the paper's three criteria (issue 12): what a user would check before a new task runs.
CRITERIA = {
    0: "no demonstration to read: the label stage could not label it",
    1: "a transition backwards (paper)",
    2: "a phase skipped (paper)",
    3: "a state jump of more than max_jump below N (paper)",
    4: "the goal transition off: what the method stops on (F2's N; a fill network's stop fill) reaches the goal further "
       "from the labelled frame than on held-out demonstrations",
    5: "a rehearsal in the pouring world: fewer than half of the method's closed-loop pours of the task succeed",
}
PAPER_CRITERIA = (0, 1, 2, 3)  # 0 is no criterion of the paper's: without a labelled demonstration none can pass
DEMONSTRATION_CRITERIA = (0, 1, 2, 3, 4)


def first_held(mask, frames: int = 1) -> int | None:
    """The first index from which ``mask`` holds ``frames`` frames running, None if it never does."""
    m = np.asarray(mask, dtype=bool)
    frames = max(1, int(frames))
    if len(m) < frames:
        return None
    held = np.convolve(m.astype(int), np.ones(frames, int), "valid") == frames
    hit = np.flatnonzero(held)
    return int(hit[0]) if len(hit) else None


def goal_offset(read_at_goal, labelled_at_goal, frames: int = 1) -> int | None:
    """Frames from the first labelled frame at the goal to the first frame from which the method's
    reading has been at it ``frames`` frames running (F2's state at N, flicker shorter than the
    criteria's min_run ignored; or a fill network's reading at the fill it stops at, for as many
    frames as its stop rule waits): positive when the reading sees the goal late, negative when
    early. None when the label never reaches the goal (the demonstration did not pour to it:
    nothing to compare). A reading that never gets there counts as late by the rest of the
    demonstration."""
    label = first_held(labelled_at_goal)
    if label is None:
        return None
    seen = first_held(read_at_goal, frames)
    return (len(np.asarray(labelled_at_goal)) - label) if seen is None else seen - label


def goal_tolerance(offsets, quantile: float) -> float:
    """Criterion 4's tolerance: the ``quantile`` of |goal offset| over demonstrations held out from
    training (what F2's reading of a known kind of pour does). A new task's demonstration further
    off than this is read unlike any held-out one: the closed loop, which stops on F2's N, would stop
    that many frames late (overflow) or early (underfill)."""
    a = np.abs(np.asarray([o for o in offsets if o is not None], dtype=float))
    if not len(a):
        raise ValueError("criterion 4 needs held-out demonstrations that reach state N; none given")
    if not 0.0 < quantile <= 1.0:
        raise ValueError(f"explain.prediction.goal_quantile must lie in (0, 1], got {quantile}")
    return float(np.quantile(a, quantile))


def goal_violation(offset: int | None, tolerance: float, label_frame: int | None = None,
                   reading: str = "F2 reaches N") -> Violation | None:
    if offset is None or abs(offset) <= tolerance:
        return None
    when = "late" if offset > 0 else "early"
    return Violation(4, -1 if label_frame is None else int(label_frame + offset),
                     f"{reading} {abs(offset)} frames {when} (held-out demonstrations: within {tolerance:g})")


def rehearsal_predicts_success(successes: int, rehearsals: int) -> bool:
    """Criterion 5: the majority of the rehearsal pours succeeded (an odd count never ties)."""
    if rehearsals <= 0:
        raise ValueError("criterion 5 needs at least one rehearsal pour")
    return 2 * int(successes) > int(rehearsals)


def score(predicted_success, actual_success) -> dict:
    """How a set of predictions fared: right, failures foreseen, false alarms, the count right had
    every task been predicted to succeed (what a prediction must beat to say anything), and the
    precision and recall of its failure predictions (``precision_recall``)."""
    p = np.asarray(predicted_success, dtype=bool)
    a = np.asarray(actual_success, dtype=bool)
    n = len(p)
    return {"correct": int((p == a).sum()), "predictions": n, "accuracy": float((p == a).mean()) if n else float("nan"),
            "predicted_failures": int((~p).sum()), "actual_failures": int((~a).sum()),
            "failures_foreseen": int((~p & ~a).sum()), "false_alarms": int((~p & a).sum()),
            "correct_if_all_predicted_to_succeed": int(a.sum()), **precision_recall(p, a)}


def precision_recall(predicted_success, actual_success) -> dict:
    """A failure prediction's precision (of the tasks predicted to fail, the share that failed) and
    recall (of the tasks that failed, the share predicted to), each with its 95 % Wilson interval;
    None (and no interval) where nothing was predicted to fail, or nothing failed."""
    from ehil.evaluation.online import wilson

    p = ~np.asarray(predicted_success, dtype=bool)
    a = ~np.asarray(actual_success, dtype=bool)
    hit = int((p & a).sum())
    out = {}
    for key, n in (("precision", int(p.sum())), ("recall", int(a.sum()))):
        out[key] = hit / n if n else None
        out[f"{key}_ci95"] = list(wilson(hit, n)) if n else None
    return out
