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
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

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


def predict_success(phases, states, n_states: int, max_jump: int = 3, min_run: int = 1) -> dict:
    violations = failure_criteria(phases, states, n_states, max_jump, min_run)
    return {"predicted_success": not violations,
            "criteria": sorted({v.criterion for v in violations}),
            "violations": [asdict(v) for v in violations[:20]],
            "n_violations": len(violations)}
