"""Failure traces (paper Section III-D-3): for a failed closed-loop trial, which states were
skipped or uncertain and when, what the robot was commanding then, and when the world saw
the failure happen (the spill starting, the target full, the pour ending short)."""

from __future__ import annotations

import math

import pandas as pd

from ehil.explain.graph import LogicalGraph


def initial_state(initial_fill_ml: float, capacity_ml: float, n_states: int) -> int:
    """The state a target not empty at the start begins in (Situation A): floor(V / k) + 1."""
    if not initial_fill_ml or initial_fill_ml <= 0:
        return 1
    return int(min(max(math.floor(initial_fill_ml / (capacity_ml / n_states)) + 1, 1), n_states - 1))


def _at(trace: pd.DataFrame, step_index: int, cap: float) -> dict:
    r = trace.iloc[step_index]
    return {"t": float(r.t), "phase": int(r.phase), "state": int(r.state), "omega": float(r.omega),
            "theta_deg": math.degrees(float(r.theta)), "fill": float(r.true_target_ml) / cap, "rule": str(r.rules)}


def failure_trace(record: dict, trace: pd.DataFrame, n_states: int,
                  spill_onset_ml: float = 0.25) -> tuple[dict, LogicalGraph]:
    """The trace (events and, in words, where it went wrong, with the graph as a dict) and the
    trial's logical graph."""
    cap = float(record["capacity_ml"])
    s_goal = record.get("s_goal")
    s_goal = int(s_goal) if s_goal is not None and not (isinstance(s_goal, float) and math.isnan(s_goal)) else None
    first = initial_state(float(record.get("initial_fill_ml") or 0.0), cap, n_states)
    graph = LogicalGraph.from_trace(trace.reset_index(drop=True), n_states, first, s_goal, str(record["trial_id"]))
    trace = trace.reset_index(drop=True)
    events, lines = [], []
    for e in graph.edges:
        a, b = graph.nodes[e.src], graph.nodes[e.dst]
        ev = {"kind": "transition", "from": [a.phase, a.state], "to": [b.phase, b.state], "p": e.p, "lead": e.lead,
              "skipped": e.skipped, **_at(trace, e.step, cap)}  # an edge's step is its row in the trace
        events.append(ev)
        if e.skipped or e.low_probability:
            why = (f"skipping states {e.skipped}" if e.skipped else "") + (
                (" and " if e.skipped else "") + f"with low probability {e.p:.2f}" if e.low_probability else "")
            lines.append((ev["t"], f"{ev['t']:.2f} s: c{a.phase}/s{a.state} -> c{b.phase}/s{b.state} {why} "
                                   f"(true fill {100 * ev['fill']:.0f} %)"))
    for node in graph.nodes:
        if node.uncertain:
            lines.append((node.t_enter, f"{node.t_enter:.2f}-{node.t_leave:.2f} s: state {node.state} "
                                        f"(phase {node.phase}) uncertain, mean P {node.mean_p:.2f}"))
    spill = trace.index[trace.true_spilled_ml > spill_onset_ml]
    if len(spill):
        ev = {"kind": "spill_onset", **_at(trace, int(spill[0]), cap)}
        events.append(ev)
        lines.append((ev["t"], f"{ev['t']:.2f} s: spilling began ({record.get('failure_causes') or 'spill'}) "
                               f"while in c{ev['phase']}/s{ev['state']}, commanding omega {ev['omega']:+.3f} rad/s at "
                               f"{ev['theta_deg']:.1f} deg: {ev['rule']}"))
    full = trace.index[trace.true_target_ml >= 0.995 * cap]
    if len(full):
        ev = {"kind": "target_full", **_at(trace, int(full[0]), cap)}
        events.append(ev)
        lines.append((ev["t"], f"{ev['t']:.2f} s: the target was full while in c{ev['phase']}/s{ev['state']} "
                               f"(omega {ev['omega']:+.3f} rad/s)"))
    retreat = trace.index[(trace.state >= n_states) & (trace.phase >= 1)]
    if len(retreat):
        ev = {"kind": "stop_pouring", **_at(trace, int(retreat[0]), cap)}
        events.append(ev)
        lines.append((ev["t"], f"{ev['t']:.2f} s: the controller stopped pouring (state N) at true fill "
                               f"{100 * ev['fill']:.0f} %; the pour ended at {100 * float(record['fill_fraction']):.0f} %"))
    lines = [text for _, text in sorted(lines, key=lambda x: x[0])]
    if not any(node.phase in (1, 2) for node in graph.nodes):
        lines.append(f"the controller never poured: F1 went from approaching to phase {graph.nodes[-1].phase}")
    if graph.skipped:
        lines.append(f"desired states never visited: {graph.skipped}")
    return {"trial_id": record["trial_id"], "success": bool(record["success"]),
            "failure_causes": record.get("failure_causes") or "", "final_fill": float(record["fill_fraction"]),
            "graph": graph.to_dict(), "events": sorted(events, key=lambda e: e["t"]), "explanation": lines}, graph
