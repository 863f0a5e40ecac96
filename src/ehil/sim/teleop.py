"""A simulated human teleoperator: the demonstrator whose pours the ingest expects.

It imitates a person rather than an optimal controller: it sees the stream and
the fill level late (reaction delay plus teleoperation latency) and noisily,
moves smoothly with speed-proportional motor noise, and stops by anticipation,
so it sometimes stops too late (overflow) or too early (underfill).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from ehil.sim.geometry import ML
from ehil.sim.world import PouringWorld

DEG = math.pi / 180.0
LAG_ALLOWANCE_S = 0.4  # drain and fall time a practised operator allows for, beyond their own delay


@dataclass(frozen=True)
class Operator:
    """Per-operator traits; ``sample`` draws one person from the population."""

    name: str
    delay_s: float  # reaction delay + teleoperation latency
    perception_noise: float  # fill-level noise, fraction of capacity
    perception_bias: float
    motor_noise: float  # fraction of speed
    max_accel: float  # rad/s^2, how sharply the hand changes speed
    pour_time_s: float  # how long this person likes a pour to take
    anticipation: float  # scales the drain lag this person allows for
    goal_fill: float  # the fill this person aims at

    @classmethod
    def sample(cls, name: str, rng: np.random.Generator) -> "Operator":
        return cls(
            name=name,
            delay_s=rng.uniform(0.2, 0.3) + rng.uniform(0.05, 0.15),
            perception_noise=rng.uniform(0.02, 0.05),
            perception_bias=rng.normal(0.0, 0.01),
            motor_noise=rng.uniform(0.05, 0.1),
            max_accel=rng.uniform(2.0, 3.5),
            pour_time_s=rng.uniform(6.5, 10.0),
            anticipation=rng.uniform(0.85, 1.15),
            goal_fill=rng.uniform(0.94, 0.97),
        )


class Teleoperator:
    """Closed-loop demonstrator: ``act(world)`` returns the angular velocity for the next step."""

    def __init__(self, operator: Operator, world: PouringWorld, rng: np.random.Generator, goal_ml: float | None = None):
        self.op = operator
        self.rng = rng
        self.world = world
        cap = world.target.capacity
        self.capacity = cap
        self.goal = goal_ml * ML if goal_ml is not None else operator.goal_fill * cap
        # A person pours a small bowl slower than a big jug: flow chosen from what they see.
        self.q_target = 0.9 * cap / operator.pour_time_s * rng.uniform(0.9, 1.1)
        self.delay_steps = max(1, int(round(operator.delay_s * world.physics.fps)))
        self.seen = deque(maxlen=self.delay_steps + 1)
        self.mode = "approach"
        self.mode_t = 0.0
        self.omega_cmd = 0.0
        self.motor = 0.0
        self.fill_estimate = None
        theta_c = world.cup.critical_angle(world.source)
        self.approach_to = max(theta_c - rng.uniform(0.5, 2.0) * DEG, 2.0 * DEG)
        # A minimum-jerk move peaks at 5.77 theta / T^2 of acceleration: take long enough for the hand.
        self.approach_time = max(rng.uniform(0.8, 1.4), 1.1 * math.sqrt(5.77 * self.approach_to / operator.max_accel))
        # Creep towards the first drop slowly enough that the stream starts gently.
        self.creep = rng.uniform(1.5, 2.5) * self.q_target / max(world.cup.dvol_dtheta(theta_c), 1e-7)
        self.retreat = rng.uniform(8.0, 14.0) * DEG
        self.retreat_time = rng.uniform(0.15, 0.3)
        self.ease = rng.uniform(1.5, 3.0) * DEG
        self.leave = rng.uniform(30.0, 50.0) * DEG
        self.rest_time = rng.uniform(0.5, 1.0)
        self.anticipation = operator.anticipation * rng.uniform(0.65, 1.35)  # attention varies trial to trial

    def _perceive(self):
        """What the person sees now: the scene as it was ``delay`` ago, with noisy fill."""
        w = self.world
        # Each glance is off by 2-5 % of capacity; the person's estimate averages glances (~0.15 s).
        glance = w.target_vol + (self.op.perception_bias + self.op.perception_noise * self.rng.normal()) * self.capacity
        self.fill_estimate = glance if self.fill_estimate is None else 0.75 * self.fill_estimate + 0.25 * glance
        fill = self.fill_estimate
        stream = w.outflow if w.stream is not None else 0.0
        self.seen.append((fill, stream, w.theta))
        return self.seen[0]

    def act(self) -> float:
        w = self.world
        dt = w.dt
        fill, stream, _ = self._perceive()
        self.mode_t += dt
        q_seen = stream / ML
        if self.mode == "approach":
            if self.mode_t < self.approach_time:
                # Minimum-jerk profile from upright to just below the critical angle.
                s = self.mode_t / self.approach_time
                want = self.approach_to * (30 * s**2 - 60 * s**3 + 30 * s**4) / self.approach_time
            else:
                want = max(self.creep, 2.0 * (self.approach_to - w.theta))  # close any gap, then creep
            if q_seen > 0.5 and self.mode_t > 0.3:
                self._switch("pour")
        elif self.mode == "pour":
            release = w.cup.dvol_dtheta(w.theta)
            feedforward = self.q_target / max(release, 1e-7)
            want = feedforward + 0.6 * (self.q_target - stream) / max(release, 1e-7)
            want = min(max(want, 0.5 * DEG), 15.0 * DEG)
            # Anticipate the drain lag: what is still above the lip and in the air.
            lag = self.anticipation * (self.op.delay_s + LAG_ALLOWANCE_S)
            if fill + stream * lag >= self.goal:
                self._switch("slow")
        elif self.mode == "slow":
            # Back off sharply, then let the stream taper while easing back (the paper's 'slowing down').
            want = -self.retreat if self.mode_t < self.retreat_time else -self.ease
            if q_seen < 0.3 and self.mode_t > self.retreat_time:
                self._switch("leave")
        elif self.mode == "leave":
            want = -self.leave if w.theta > 2.0 * DEG else -max(w.theta / dt, 0.0)
            if w.theta <= 1e-4:
                self._switch("rest")
        else:  # rest
            want = 0.0
        # Smooth hand: bounded acceleration, then speed-proportional low-passed motor noise.
        step = self.op.max_accel * dt
        self.omega_cmd += min(max(want - self.omega_cmd, -step), step)
        if self.mode == "leave" and w.theta <= 2.0 * DEG:
            self.omega_cmd = max(want, -self.leave)
        self.motor = 0.8 * self.motor + 0.6 * self.rng.normal()
        return self.omega_cmd * (1.0 + self.op.motor_noise * self.motor)

    def _switch(self, mode: str) -> None:
        self.mode = mode
        self.mode_t = 0.0

    @property
    def finished(self) -> bool:
        return self.mode == "rest" and self.mode_t >= self.rest_time
