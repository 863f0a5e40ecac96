"""Safety constraints M(.) (paper Section II-D-2) and the limits they read.

omega(t) = M(omega'(t), s): omega' clamped to [omega_min_s, omega_max_s], the range the
demonstrations used in state s. theta(t) = M(theta(t-1) + omega(t) dt, c): clamped to
[theta_min_c, theta_max_c], the range of phase c.

One addition to the paper, for a robot that cannot teleport: right after a phase change
theta(t-1) may lie outside the new phase's range; the range is then widened to include
theta(t-1), so the clamp stops motion that leaves the range but never commands a jump.
Everything is also kept within the robot's absolute limits (theta in [0, theta_max]).

A second addition: an acceleration limit alpha_max (the demonstrations' 99th percentile of
|d omega / dt|) smooths omega' before M(.) clamps it: Algorithm 2 switches from omega_0 to
F3's output in one step, and a liquid sloshes out of a cup jerked like that. M(.)'s ranges
still win over the smoothing. alpha_max = None is the paper's controller exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


def clamp(value: float, low: float, high: float) -> float:
    """M(.): low if value <= low, value inside, high if value >= high; a NaN value gives low."""
    if not low <= high:
        raise ValueError(f"empty range [{low}, {high}]")
    if not math.isfinite(value):
        return high if value == math.inf else low
    return min(max(value, low), high)


def nearest_to_zero(low: float, high: float) -> float:
    """The slowest motion a range allows: what the controller does when F3 gives no usable output."""
    return clamp(0.0, low, high)


@dataclass(frozen=True)
class SafetyLimits:
    n_states: int
    omega_bounds: dict  # state -> (low, high), rad/s
    theta_bounds: dict  # phase -> (low, high), rad
    omega_approach: float  # omega_0
    omega_leave: float  # omega_{N+1}
    theta_max: float = math.radians(89.5)  # the wrist's absolute limit
    alpha_max: float | None = None  # rad/s^2; None: no smoothing (the paper's M(.) alone)
    notes: list = field(default_factory=list)

    @classmethod
    def from_stats(cls, stats: dict, theta_max: float = math.radians(89.5),
                   alpha_max: float | None = None) -> "SafetyLimits":
        """From the label stage's deploy_stats.json. A state or phase the demonstrations never
        visited gets the union of all ranges (and a note saying so)."""
        n = int(stats["n_states"])
        notes = []

        def table(key, keys):
            raw = stats[key]
            known = {int(k): tuple(float(x) for x in v) for k, v in raw.items() if v is not None}
            if not known:
                raise ValueError(f"deploy stats: {key} is empty")
            lo, hi = min(v[0] for v in known.values()), max(v[1] for v in known.values())
            for k in keys:
                if k not in known:
                    notes.append(f"{key}[{k}] unseen in the demonstrations: using [{lo:.4f}, {hi:.4f}]")
                    known[k] = (lo, hi)
            return known

        omega = table("omega_bounds_per_state", range(n + 2))
        theta = table("theta_bounds_per_phase", range(4))
        theta = {c: (max(0.0, lo), min(theta_max, hi)) for c, (lo, hi) in theta.items()}
        w0, we = stats.get("omega_approach"), stats.get("omega_leave")
        if w0 is None or we is None or not (math.isfinite(w0) and math.isfinite(we)):
            raise ValueError("deploy stats: omega_approach and omega_leave are required (finite)")
        # omega_0 and omega_{N+1} are commands like any other: they obey their states' ranges.
        w0 = clamp(float(w0), *omega[0])
        we = clamp(float(we), *omega[n + 1])
        if alpha_max is not None and not (math.isfinite(alpha_max) and alpha_max > 0):
            raise ValueError(f"alpha_max must be a positive number of rad/s^2, got {alpha_max}")
        return cls(n, omega, theta, w0, we, theta_max, alpha_max, notes)

    def omega_range(self, state: int) -> tuple[float, float]:
        return self.omega_bounds[int(state)]

    def smooth(self, omega_prev: float, omega: float, dt: float) -> float:
        if self.alpha_max is None:
            return omega
        step = self.alpha_max * dt
        return clamp(omega, omega_prev - step, omega_prev + step)

    def theta_range(self, phase: int, theta_prev: float) -> tuple[float, float]:
        lo, hi = self.theta_bounds[int(phase)]
        theta_prev = clamp(theta_prev, 0.0, self.theta_max)
        return min(lo, theta_prev), max(hi, theta_prev)

    def to_dict(self) -> dict:
        return {
            "n_states": self.n_states,
            "omega_bounds_per_state": {str(k): list(v) for k, v in sorted(self.omega_bounds.items())},
            "theta_bounds_per_phase": {str(k): list(v) for k, v in sorted(self.theta_bounds.items())},
            "omega_approach": self.omega_approach,
            "omega_leave": self.omega_leave,
            "theta_max": self.theta_max,
            "alpha_max": self.alpha_max,
            "units": {"omega": "rad/s", "theta": "rad"},
        }

    @classmethod
    def from_dict(cls, d: dict) -> "SafetyLimits":
        return cls(int(d["n_states"]),
                   {int(k): tuple(v) for k, v in d["omega_bounds_per_state"].items()},
                   {int(k): tuple(v) for k, v in d["theta_bounds_per_phase"].items()},
                   float(d["omega_approach"]), float(d["omega_leave"]), float(d["theta_max"]),
                   None if d.get("alpha_max") is None else float(d["alpha_max"]))


def acceleration_limit(labels, quantile: float = 0.99, fps: int = 25) -> float:
    """alpha_max: the given quantile of |d omega / dt| over the demonstrations' frames (rad/s^2)."""
    import numpy as np

    steps = [np.abs(np.diff(ep.sort_values("frame").omega.to_numpy())) * fps for _, ep in labels.groupby("episode_id")]
    steps = [s for s in steps if len(s)]
    if not steps:
        raise ValueError("no demonstration frames to take an acceleration limit from")
    return float(np.quantile(np.concatenate(steps), quantile))


def limits_from_labels(labels_dir, alpha_quantile: float | None = 0.99, theta_max: float = math.radians(89.5),
                       fps: int = 25) -> SafetyLimits:
    """The deployment's limits from the label stage: deploy_stats.json (ranges per state and
    phase, omega_0, omega_{N+1}) and, for alpha_max, the training episodes' omega."""
    import json
    from pathlib import Path

    import pandas as pd

    labels_dir = Path(labels_dir)
    stats_file = labels_dir / "deploy_stats.json"
    if not stats_file.is_file():
        raise FileNotFoundError(f"{stats_file}: missing (run the label stage)")
    stats = json.loads(stats_file.read_text())
    alpha = None
    if alpha_quantile is not None:
        labels = pd.read_parquet(labels_dir / "labels.parquet", columns=["episode_id", "frame", "omega", "split"])
        alpha = acceleration_limit(labels[labels.split == "train"], float(alpha_quantile), fps)
    try:
        return SafetyLimits.from_stats(stats, theta_max, alpha)
    except (KeyError, ValueError) as e:
        raise ValueError(f"{stats_file}: {e}") from None
