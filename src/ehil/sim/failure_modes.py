"""Each way a pour can fail in the world, provoked by a scripted wrist and drawn frame by frame.

``failure_mode_sheet`` writes one contact sheet: a row per mode (a clean teleoperated pour first,
then miss, overflow, dribble, surge and contact), three frames each (before, while and after it
happens), with the world's booking of the spill beside it. It is how a person checks that a
failure is visible in the camera picture, and what `docs/world.md` shows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import cv2
import numpy as np

from ehil.sim.geometry import ML
from ehil.sim.record import plan_demonstrations
from ehil.sim.teleop import Operator, Teleoperator
from ehil.sim.world import Layout, PhysicsConfig, PouringWorld, ResetOptions

DEG = math.pi / 180.0


def _chase(omega: float, want: float, dt: float, accel: float = 5.5) -> float:
    """A wrist that follows ``want`` with bounded angular acceleration (rad/s^2)."""
    return omega + max(min(want - omega, accel * dt), -accel * dt)


@dataclass(frozen=True)
class FailureMode:
    name: str
    what: str  # what the script does, in words
    scene: int
    seconds: float
    shots: tuple[float, float, float]  # times of the three frames
    prepare: Callable[[PouringWorld], None] | None = None  # moves the cup before the script starts
    policy: Callable | None = None  # (world, omega, memory) -> omega; None: the simulated teleoperator


def _over_tilt(w, om, mem):
    tc = mem.setdefault("tc", w.cup.critical_angle(w.source))
    return _chase(om, 60 * DEG if (w.t < 3 and w.theta < tc + 30 * DEG) else -40 * DEG, w.dt)


def _never_stop(w, om, mem):
    return _chase(om, 4 * DEG if w.theta < 85 * DEG else 0.0, w.dt)


def _trickle(w, om, mem):
    if w.theta < w.cup.critical_angle(w.source) - 1 * DEG:
        return 10 * DEG
    return 0.15 * DEG if w.outflow / ML < 1.0 else 0.0


def _shake(w, om, mem):
    # Creep to 4 deg below the critical angle, wait, then shake by 3 deg at the slosh mode's frequency.
    hold = mem.setdefault("hold", w.cup.critical_angle(w.source) - 4 * DEG)
    if "t0" not in mem:
        if w.theta < hold - 1e-9:
            return min(8 * DEG, (hold - w.theta) / w.dt)
        mem["t0"] = w.t + 1.0
    if w.t < mem["t0"]:
        return 0.0
    if w.t > mem["t0"] + 3.0:
        return _chase(om, -30 * DEG, w.dt)
    w1, _ = w.slosh_mode()
    want = hold + 3 * DEG * math.sin(w1 * (w.t + w.dt - mem["t0"]))
    return (want - w.theta) / w.dt


def _over_the_table(w):
    w.layout = Layout(w.layout.base, (w.layout.pivot[0] - 0.075, w.layout.pivot[1]), w.layout.grip_height)


def _held_low(w):
    w.layout = Layout(w.layout.base, (w.layout.pivot[0], w.layout.pivot[1] - 0.04), w.layout.grip_height)


def _tilt_on(w, om, mem):
    return _chase(om, 40 * DEG if w.t < 4.0 else -40 * DEG, w.dt)


MODES = (
    FailureMode("success", "the simulated teleoperator's pour", 17, 14.0, (2.0, 5.0, 13.0)),
    FailureMode("miss", "a fast tip of a full cup over a narrow jug: the gush overshoots the far rim",
                28, 8.0, (1.2, 1.8, 7.5), policy=_over_tilt),
    FailureMode("overflow", "tilting on without stopping: the bowl overflows and drink runs down its side",
                1, 30.0, (14.0, 22.0, 29.5), policy=_never_stop),
    FailureMode("dribble", "a long low flow: the teapot effect runs drink down the cup, it drips off",
                3, 30.0, (12.0, 20.0, 29.5), policy=_trickle),
    FailureMode("surge", "the cup held over the table, shaken by 3 deg at the slosh mode's 3.6 Hz",
                3, 12.0, (3.0, 7.0, 11.5), prepare=_over_the_table, policy=_shake),
    FailureMode("contact", "the cup held 4 cm low: tilting brings it onto the rim and the wrist stops",
                5, 6.0, (1.0, 2.5, 3.5), prepare=_held_low, policy=_tilt_on),
)


def run_mode(mode: FailureMode, resolution=(320, 240), seed: int = 3,
             physics: PhysicsConfig | None = None) -> tuple[list[np.ndarray], dict]:
    """Run one mode; returns its three frames and the world's booking (spills by cause, contact steps)."""
    w = PouringWorld(physics, resolution=resolution)
    teleop = None
    if mode.policy is None:
        spec = plan_demonstrations(seed, [mode.scene], 1, [], 0, 3)[0]
        r = w.reset(spec.scene, spec.seed, spec.options)
        op = Operator.sample(spec.operator, np.random.default_rng(spec.operator_seed))
        teleop = Teleoperator(op, w, np.random.default_rng(spec.seed + 1))
    else:
        r = w.reset(mode.scene, seed=seed, options=ResetOptions())
    if mode.prepare is not None:
        mode.prepare(w)
        w._walls = None
        r = w._result()
    frames, om, mem, contact_steps = {}, 0.0, {}, 0
    while w.t < mode.seconds - 1e-9 and not (r.done and w.t > 1.0):
        om = teleop.act() if teleop is not None else mode.policy(w, om, mem)
        r = w.step(om)
        contact_steps += r.truth.contact
        for s in mode.shots:
            if s not in frames and w.t >= s - 1e-9:
                frames[s] = r.frame.copy()
    last = r.frame.copy()
    shots = [frames.get(s, last) for s in mode.shots]
    booking = {"spilled_by_cause_ml": {c: round(v / ML, 3) for c, v in w.spilled.items()},
               "contact_steps": contact_steps, "final_ml": round(w.target_vol / ML, 1),
               "success": w.outcome()["success"]}
    return shots, booking


def failure_mode_sheet(out_png, resolution=(320, 240), seed: int = 3, physics: PhysicsConfig | None = None,
                       progress: bool = True) -> dict:
    """Draw every mode's three frames as one PNG; returns each mode's booking."""
    from tqdm import tqdm

    rows, bookings = [], {}
    for mode in tqdm(MODES, desc="failure modes", unit="mode", disable=not progress):
        frames, booking = run_mode(mode, resolution, seed, physics)
        bookings[mode.name] = {"scene": mode.scene, "what": mode.what, **booking}
        tiles = []
        for t, f in zip(mode.shots, frames):
            f = f.copy()
            cv2.rectangle(f, (0, 0), (150, 22), (245, 245, 245), -1)
            cv2.putText(f, f"{mode.name}  t = {t:.1f} s", (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (20, 20, 20), 1)
            tiles.append(f)
        spilled = booking["spilled_by_cause_ml"].items()
        spill = ", ".join(f"{c} {v:.1f} ml" for c, v in spilled if v >= 0.05) or "no spill"
        caption = np.full((22, resolution[0] * 3, 3), 245, np.uint8)
        text = f"scene {mode.scene}: {spill}" + (f", wrist stopped at contact in {booking['contact_steps']} steps"
                                                 if booking["contact_steps"] else "")
        cv2.putText(caption, text, (6, 15), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (30, 30, 30), 1)
        rows.append(np.vstack([np.hstack(tiles), caption]))
    sheet = np.vstack(rows)
    if not cv2.imwrite(str(out_png), sheet):
        raise RuntimeError(f"OpenCV could not write {out_png}")
    return bookings
