"""The logical graph of a pour: the sequence of (phase, state) nodes F1 and F2 went through,
with the frame, time and probability of each transition, beside the desired graph of the
task (from its initial state and goal state: ``ehil.policy.transition.desired_states``, the
same function the controller's s_goal follows, so editing the graph to a new goal and setting
s_goal are one operation).

Built from a closed-loop trial's trace (``data/online/traces.parquet``) or from F1/F2 run
over a recorded episode; rendered as a picture and as JSON.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ehil.plotting import pyplot, save_figure
from ehil.policy.transition import desired_states
from ehil.vocabulary import PHASE_COLORS, PHASE_NAMES

LOW_PROBABILITY = 0.6  # a node whose state the model gave less than this on average is uncertain


@dataclass
class Node:
    phase: int
    state: int
    first_step: int
    last_step: int
    t_enter: float
    t_leave: float
    mean_p: float  # mean probability the deciding model gave this node's class while in it
    min_p: float

    @property
    def uncertain(self) -> bool:
        return self.mean_p < LOW_PROBABILITY


@dataclass
class Edge:
    src: int
    dst: int
    step: int
    t: float
    p: float  # probability of the new class when the transition was made
    lead: float  # its lead over the previous class
    skipped: list = field(default_factory=list)  # desired states jumped over

    @property
    def low_probability(self) -> bool:
        return self.p < LOW_PROBABILITY


@dataclass
class LogicalGraph:
    n_states: int
    nodes: list
    edges: list
    desired: list  # the desired sequence of states
    source: str = ""

    # --- construction ------------------------------------------------------------------------
    @classmethod
    def from_sequence(cls, phases, states, p_phase, p_state, t, n_states: int, initial_state: int = 1,
                      s_goal: int | None = None, source: str = "") -> "LogicalGraph":
        """From per-step phases and states (B(.)'s, or any other) and the probabilities behind them."""
        phases, states = np.asarray(phases, dtype=int), np.asarray(states, dtype=int)
        p_phase, p_state, t = np.asarray(p_phase, dtype=float), np.asarray(p_state, dtype=float), np.asarray(t)
        if not len(phases):
            raise ValueError(f"{source or 'sequence'}: no steps to build a logical graph from")
        n = n_states

        def prob(i, c, s):  # the deciding model: F2 for the pouring states, F1 otherwise
            if 1 <= s <= n and c in (1, 2) and p_state.ndim == 2 and p_state.shape[1] == n + 2:
                return float(p_state[i, s])
            return float(p_phase[i, c]) if p_phase.ndim == 2 and p_phase.shape[1] == 4 else float("nan")

        desired = desired_states(n, initial_state, s_goal)
        nodes, edges = [], []
        start = 0
        for i in range(1, len(phases) + 1):
            if i < len(phases) and (phases[i], states[i]) == (phases[start], states[start]):
                continue
            ps = np.array([prob(j, phases[start], states[start]) for j in range(start, i)])
            nodes.append(Node(int(phases[start]), int(states[start]), start, i - 1, float(t[start]), float(t[i - 1]),
                              float(np.nanmean(ps)) if np.isfinite(ps).any() else float("nan"),
                              float(np.nanmin(ps)) if np.isfinite(ps).any() else float("nan")))
            if len(nodes) > 1:
                a, b = nodes[-2], nodes[-1]
                p_new = prob(start, b.phase, b.state)
                p_old = prob(start, a.phase, a.state)
                between = [s for s in desired if a.state < s < b.state]
                edges.append(Edge(len(nodes) - 2, len(nodes) - 1, start, float(t[start]), p_new, p_new - p_old, between))
            start = i
        return cls(n, nodes, edges, desired, source)

    @classmethod
    def from_trace(cls, trace: pd.DataFrame, n_states: int, initial_state: int = 1, s_goal: int | None = None,
                   source: str = "") -> "LogicalGraph":
        """From a closed-loop trial's trace (one row per step, as evaluate_online writes it)."""
        pp = trace[[f"p_phase_{i}" for i in range(4)]].to_numpy()
        ps = trace[[f"p_state_{i}" for i in range(n_states + 2)]].to_numpy()
        return cls.from_sequence(trace.phase.to_numpy(), trace.state.to_numpy(), pp, ps, trace.t.to_numpy(), n_states,
                                 initial_state, s_goal, source or str(trace.trial_id.iloc[0]))

    # --- reading it -------------------------------------------------------------------------------
    @property
    def visited(self) -> list:
        return list(dict.fromkeys(node.state for node in self.nodes))

    @property
    def skipped(self) -> list:
        """Desired states the pour never went through."""
        return [s for s in self.desired if s not in set(self.visited)]

    @property
    def unexpected(self) -> list:
        """States visited that the desired graph does not have (e.g. the ones a goal skips)."""
        return [s for s in self.visited if s not in set(self.desired)]

    def edit_goal(self, s_goal: int, initial_state: int | None = None) -> "LogicalGraph":
        """The same pour against an edited desired graph: skipping the last pouring states to a new
        goal (the controller's s_goal), or the first ones for a target not empty at the start."""
        first = initial_state if initial_state is not None else (self.desired[1] if len(self.desired) > 3 else 1)
        return LogicalGraph(self.n_states, self.nodes, self.edges, desired_states(self.n_states, first, s_goal),
                            self.source)

    def to_dict(self) -> dict:
        return {"source": self.source, "n_states": self.n_states, "desired": self.desired, "visited": self.visited,
                "skipped": self.skipped, "unexpected": self.unexpected,
                "nodes": [{**asdict(n), "phase_name": PHASE_NAMES[n.phase], "uncertain": n.uncertain}
                          for n in self.nodes],
                "edges": [{**asdict(e), "low_probability": e.low_probability} for e in self.edges]}

    # --- the picture --------------------------------------------------------------------------------
    def render(self, path, title: str | None = None) -> Path:
        """Desired graph (top row) and the pour's graph (bottom row): nodes coloured by phase with
        their entry time and mean probability; skipped desired states crossed out in red,
        uncertain nodes and low-probability transitions in orange, state-skipping arrows in red."""
        plt = pyplot()
        from matplotlib.patches import Circle, FancyArrowPatch  # after pyplot(): the Agg backend first

        n = self.n_states
        col = {s: i for i, s in enumerate(range(n + 2))}
        width = max(len(self.nodes), n + 2)
        fig, ax = plt.subplots(figsize=(1.0 * width + 1.5, 3.0))
        phase_of = lambda s: 0 if s == 0 else (1 if s < n else (2 if s == n else 3))  # noqa: E731
        skipped = set(self.skipped)
        for s in range(n + 2):  # the desired graph, in state order
            x = col[s]
            wanted = s in self.desired
            face = np.array(PHASE_COLORS[phase_of(s)]) / 255 if wanted else (0.95, 0.95, 0.95)
            ax.add_patch(Circle((x, 2.2), 0.3, facecolor=face, edgecolor="grey", lw=1, alpha=0.6 if wanted else 0.3))
            ax.text(x, 2.2, str(s), ha="center", va="center", fontsize=9)
            if s in skipped:
                ax.plot([x - 0.3, x + 0.3], [1.9, 2.5], color="red", lw=2)
                ax.plot([x - 0.3, x + 0.3], [2.5, 1.9], color="red", lw=2)
        ax.text(-0.9, 2.2, "desired", ha="right", va="center", fontsize=8)
        ax.text(-0.9, 0.8, "this pour", ha="right", va="center", fontsize=8)
        xs = [col[node.state] for node in self.nodes]
        # Several nodes on one state (a phase change at the same state) sit side by side.
        offsets = {}
        pos = []
        for node, x in zip(self.nodes, xs):
            k = offsets.get(x, 0)
            offsets[x] = k + 1
            pos.append((x + 0.35 * k, 0.8 - 0.25 * k))
        for node, (x, y) in zip(self.nodes, pos):
            edge = "orange" if node.uncertain else "black"
            ax.add_patch(Circle((x, y), 0.3, facecolor=np.array(PHASE_COLORS[node.phase]) / 255, edgecolor=edge,
                                lw=2.5 if node.uncertain else 1))
            ax.text(x, y, f"c{node.phase}\ns{node.state}", ha="center", va="center", fontsize=7)
            ax.text(x, y - 0.45, f"{node.t_enter:.1f}s\nP {node.mean_p:.2f}", ha="center", va="top", fontsize=6)
        for e in self.edges:
            (x0, y0), (x1, y1) = pos[e.src], pos[e.dst]
            color = "red" if e.skipped else ("orange" if e.low_probability else "black")
            ax.add_patch(FancyArrowPatch((x0 + 0.3, y0), (x1 - 0.3, y1), arrowstyle="-|>", mutation_scale=10,
                                         color=color, lw=1.5, connectionstyle="arc3,rad=-0.3" if x1 - x0 > 1.2 else None))
            if e.skipped or e.low_probability:
                ax.text((x0 + x1) / 2, max(y0, y1) + 0.42, f"P {e.p:.2f}", ha="center", fontsize=6, color=color)
        ax.set_xlim(-2.2, width + 0.5)
        ax.set_ylim(-0.6, 2.7)
        ax.set_aspect("equal")
        ax.axis("off")
        legend = (f"skipped: {self.skipped or 'none'}   unexpected: {self.unexpected or 'none'}   "
                  f"red arrow: skips desired states; orange: P < {LOW_PROBABILITY}")
        ax.set_title((title or self.source) + "\n" + legend, fontsize=8)
        return save_figure(fig, path, 100)
