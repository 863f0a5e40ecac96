"""One closed-loop pour (robomimic's rollout): the world renders a frame, a runtime decides,
the robot moves to the commanded tilt, until the world says the pour is over.

``Trial`` names a pour (suite, case, scene, seed, method and the scenario: lambda, drink
already in the target, drink added during the pour, a goal volume, disturbances);
``run_trial`` runs it with any runtime (a bundle's, whatever its method) and returns the
trial's record and every decision; ``write_trial_video`` draws it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from ehil.sim.world import Addition, Perturbations, PouringWorld, ResetOptions
from ehil.vocabulary import CAMERA_RESOLUTION, FPS, PHASE_COLORS, PHASE_NAMES
from ehil.vocabulary.video import VideoWriter


@dataclass(frozen=True)
class Trial:
    suite: str
    case: str
    scene: int
    seed: int
    method: str
    lam: float | None = None  # None: the bundle's lambda
    initial_fill_ml: float = 0.0
    additions: tuple = ()  # Addition
    goal_ml: float | None = None
    perturbations: tuple = ()  # names of Perturbations switched on
    video: bool = False

    @property
    def trial_id(self) -> str:
        lam = "" if self.lam is None else f"_lam{self.lam:g}"
        return f"{self.suite}_{self.case}_s{self.scene:02d}_{self.seed}_{self.method}{lam}"

    def options(self) -> ResetOptions:
        return ResetOptions(initial_fill_ml=self.initial_fill_ml, additions=tuple(self.additions), goal_ml=self.goal_ml,
                            perturbations=Perturbations.from_names(self.perturbations))


def mid_state_ml(state: int, k_ml: float) -> float:
    """The target's volume in the middle of state ``state`` (s = 1 + floor(V / k), k = V_all / N),
    where Table IV's situations start a target or add to it."""
    return (int(state) - 0.5) * float(k_ml)


def topped_up(kind: str, k1: int, k2: int, k_ml: float) -> Addition:
    """Table IV's Situation B: once the target is in the middle of state ``k1``, ``kind`` ("drink"
    or "ice") is added over 1 s, lifting it to state ``k2``."""
    return Addition(0.0, (int(k2) - int(k1)) * float(k_ml), str(kind), 1.0, mid_state_ml(k1, k_ml))


@dataclass
class TrialResult:
    record: dict
    trace: pd.DataFrame = field(repr=False)
    frames: list | None = field(default=None, repr=False)


def run_trial(runtime, trial: Trial, physics=None, resolution=CAMERA_RESOLUTION, keep_frames: bool = False,
              perception=None) -> TrialResult:
    """One closed-loop pour: the world renders a frame, the runtime decides, the robot moves to
    the commanded tilt, until the world says the pour is over (or its time limit).

    ``perception(world, outputs) -> outputs`` replaces the networks' outputs before the method
    decides. It is for diagnosis only (``ehil.evaluation.diagnose``'s oracle rungs read the
    world's ground truth); a real controller never gets one."""
    world = PouringWorld(physics, resolution)
    obs = world.reset(trial.scene, trial.seed, trial.options())
    cap_ml = world.target.capacity * 1e6
    runtime.reset(goal_ml=trial.goal_ml, capacity_ml=cap_ml, lam=trial.lam)
    rows, frames = [], []
    while not obs.done:
        if perception is None:
            d = runtime.step(obs.frame)
        else:
            d = runtime.method.decide(runtime.controller, perception(world, runtime.infer(obs.frame)))
        if keep_frames:
            frames.append(obs.frame)
        truth = obs.truth
        row = {"step": d.step, "t": d.t, "phase": d.phase, "state": d.state, "omega": d.omega, "theta": d.theta,
               "omega_model": d.omega_model, "theta_model": d.theta_model, "phase_candidate": d.phase_candidate,
               "state_candidate": d.state_candidate, "held": d.held, "rules": "; ".join(d.rules),
               "fill_reading": float("nan") if d.fill is None else d.fill,  # NaN: the method reads no fill
               "true_target_ml": truth.target_ml, "true_outflow_ml_s": truth.outflow_ml_s,
               "true_inflow_ml_s": truth.inflow_ml_s, "true_in_flight_ml": truth.in_flight_ml,
               "true_spilled_ml": truth.spilled_ml}
        for name, probs in (("p_phase", d.phase_probs), ("p_state", d.state_probs)):
            for i, p in enumerate(probs or ()):
                row[f"{name}_{i}"] = p
        rows.append(row)
        obs = world.step((d.theta - world.theta) / world.dt)  # the robot tracks the commanded tilt
    out = world.outcome()
    trace = pd.DataFrame(rows)
    trace.insert(0, "trial_id", trial.trial_id)
    fields = runtime.method.trial_fields(runtime.controller, trace)  # lambda, s_goal, states visited
    record = {
        "trial_id": trial.trial_id, "suite": trial.suite, "case": trial.case, "scene": trial.scene,
        "seed": trial.seed, "method": trial.method,
        "lambda": fields["lambda"],
        "goal_ml": trial.goal_ml, "initial_fill_ml": trial.initial_fill_ml,
        "added_ml": float(sum(a.volume_ml for a in trial.additions)),
        "perturbations": " ".join(trial.perturbations),
        "s_goal": fields["s_goal"],
        "success": bool(out["success"]), "final_ml": out["final_ml"], "capacity_ml": out["capacity_ml"],
        "fill_fraction": out["fill_fraction"], "spilled_ml": out["spilled_ml"],
        "failure_causes": ",".join(out["failure_causes"]), "duration_s": float(world.t), "steps": len(trace),
        "held_steps": int(trace.held.sum()) if len(trace) else 0,
        "states_visited": fields["states_visited"],
        **{f"spilled_{c}_ml": v for c, v in out["spilled_by_cause_ml"].items()},
    }
    return TrialResult(record, trace, frames if keep_frames else None)


def write_trial_video(frames, trace: pd.DataFrame, record: dict, path: Path, scale: int = 2) -> Path:
    """The trial as the camera saw it, with the decision of each step: phase, state, omega,
    theta, the true fill, and the rule that fired. H.264, so it plays in the MLflow UI and any browser."""
    cap = record["capacity_ml"]
    with VideoWriter(path, FPS) as writer:
        for frame, row in zip(frames, trace.itertuples()):
            writer.write(cv2.cvtColor(_decision_frame(frame, row, record, cap, scale), cv2.COLOR_BGR2RGB))
    return Path(path)


def _decision_frame(frame, row, record: dict, cap: float, scale: int) -> np.ndarray:
    """One frame of the trial video (BGR, as the world renders): the camera's frame, scaled,
    above a band with the decision."""
    h, w = frame.shape[:2]
    img = cv2.resize(frame, (w * scale, h * scale), interpolation=cv2.INTER_NEAREST)
    band = np.full((46, w * scale, 3), 255, np.uint8)
    if row.phase is not None and not (isinstance(row.phase, float) and math.isnan(row.phase)):
        c = int(row.phase)
        cv2.rectangle(band, (0, 0), (8, 45), PHASE_COLORS[c][::-1], -1)
        line1 = f"{record['method']} t={row.t:5.2f}s c={c} {PHASE_NAMES[c]} s={int(row.state)}"
    else:
        line1 = f"{record['method']} t={row.t:5.2f}s"
    read = getattr(row, "fill_reading", float("nan"))
    line2 = (f"w={math.degrees(row.omega):+.1f}deg/s th={math.degrees(row.theta):.1f}deg fill {100 * row.true_target_ml / cap:.0f}%"
             + ("" if math.isnan(read) else f" (read {100 * read:.0f}%)"))
    line3 = (row.rules or "")[: 8 * scale * w // 50]
    for i, text in enumerate((line1, line2, line3)):
        cv2.putText(band, text, (12, 13 + 14 * i), cv2.FONT_HERSHEY_SIMPLEX, 0.38, (0, 0, 0), 1, cv2.LINE_AA)
    return np.concatenate([img, band], axis=0)
