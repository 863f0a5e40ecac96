"""Transition determination B(.) (paper Section II-D-1) and the goal state s_goal.

B(.) takes the classifier's probabilities and the previous class c(t-1):
c'(t) = argmax{P(c(t-1)), ..., P(last)}, accepted as c(t) only when
P(c'(t)) - P(c(t-1)) >= lambda; otherwise c(t) = c(t-1). The class therefore never
goes backwards. Probabilities a model should never give (NaN, infinities, negative,
all zero) carry no information: B(.) then keeps c(t-1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Transition:
    value: int  # c(t)
    candidate: int  # c'(t)
    lead: float  # Delta P = P(c') - P(c(t-1)); NaN when the probabilities were unusable
    accepted: bool  # c(t) = c'(t) != c(t-1)
    valid: bool  # the probabilities were usable


def sanitize_probabilities(p) -> np.ndarray | None:
    """A probability vector, or None when ``p`` holds no usable information.

    Non-finite entries count as 0, negative ones as 0, and the rest is renormalised
    (a model's softmax may be slightly off; an unnormalised score vector is scaled)."""
    p = np.asarray(p, dtype=np.float64).ravel()
    if p.size == 0:
        return None
    p = np.where(np.isfinite(p) & (p > 0.0), p, 0.0)
    total = float(p.sum())
    if not math.isfinite(total) or total <= 0.0:
        return None
    return p / total


def determine(probs, previous: int, lam: float, last: int | None = None, n_classes: int | None = None) -> Transition:
    """B(.): the class at time t from the probabilities over classes 0..len-1 and c(t-1).

    ``last`` caps the candidates (the paper's state B(.) looks at s(t-1)..N, not N+1);
    with ``n_classes``, a vector of another length counts as unusable."""
    if not 0.0 <= lam < 1.0:
        raise ValueError(f"lambda must lie in [0, 1) (the paper: [0, 0.5)), got {lam}")
    p = sanitize_probabilities(probs)
    if p is None or previous >= len(p) or (n_classes is not None and len(p) != n_classes):
        return Transition(previous, previous, float("nan"), False, False)
    last = len(p) - 1 if last is None else min(int(last), len(p) - 1)
    if previous >= last:
        return Transition(previous, previous, 0.0, False, True)
    window = p[previous:last + 1]
    candidate = previous + int(np.argmax(window))  # ties: the earliest, i.e. stay
    lead = float(p[candidate] - p[previous])
    if candidate != previous and lead >= lam:
        return Transition(candidate, candidate, lead, True, True)
    return Transition(previous, candidate, lead, False, True)


def goal_state(goal_ml: float | None, capacity_ml: float, n_states: int) -> int:
    """s_goal for pouring ``goal_ml`` into a container of ``capacity_ml``: the robot stops pouring
    (clamps by state N, i.e. starts slowing down) once s >= s_goal. None or a full pour: N.

    The paper's scene 28 example: 90 of 150 ml with N = 8 (k = 18.75 ml) skips s = 5, 6, 7,
    i.e. s_goal = 5 = round(90 / 18.75); what is still in the air and above the lip when the
    robot backs off makes up the rest."""
    if goal_ml is None:
        return n_states
    if not (math.isfinite(goal_ml) and 0.0 < goal_ml <= capacity_ml):
        raise ValueError(f"goal volume {goal_ml} ml must lie in (0, {capacity_ml}] ml (the container's capacity)")
    k = capacity_ml / n_states
    return int(min(max(round(goal_ml / k), 1), n_states))


def desired_states(n_states: int, initial_state: int = 1, s_goal: int | None = None) -> list[int]:
    """The desired sequence of states of a task (its logical graph): 0, the pouring states from
    ``initial_state`` below ``s_goal``, then N (slowing down) and N+1 (leaving).

    Editing the graph to a new goal (skipping the last pouring states) is this with s_goal < N;
    a target not empty at the start skips the first ones (initial_state > 1)."""
    s_goal = n_states if s_goal is None else s_goal
    if not 1 <= s_goal <= n_states:
        raise ValueError(f"s_goal = {s_goal} must lie in [1, N] = [1, {n_states}]")
    first = min(max(int(initial_state), 1), n_states)
    return [0, *range(first, s_goal), n_states, n_states + 1]
