"""The pouring world: lumped pouring physics, stepped at 25 Hz with a commanded
angular velocity, returning the camera frame, the kinematics and the ground truth.

The physics follows ``shared/design/world.md``: flow over the lip by the weir law
from the head above the critical angle, a ballistic stream that lands inside the
target's rim or misses, a drain lag that makes stopping late overshoot, the teapot
effect at low flow, a slosh surge on jerky tilts, and overflow. Mass is
conserved: initial source + initial target + additions = source + in flight +
target + spilled, at every step.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from ehil.sim.geometry import ML, Container, SourceCup
from ehil.sim.scenes import Scene, get_scene
from ehil.vocabulary import CAMERA_RESOLUTION

G = 9.81
SPILL_CAUSES = ("miss", "overflow", "dribble", "surge")


@dataclass(frozen=True)
class PhysicsConfig:
    fps: int = 25
    substeps: int = 4
    discharge_coefficient: float = 0.6
    dribble_flow_ml_s: float = 2.0  # below this flow part of the liquid runs down the outside
    dribble_max_fraction: float = 0.6
    slosh_accel_threshold: float = 6.0  # rad/s^2; a teleoperator's smooth tilts stay below it
    slosh_gain: float = 0.008  # m of head per rad/s of excess velocity change
    slosh_decay_s: float = 0.5
    surge_splash_fraction: float = 0.6  # part of the surge outflow thrown clear of the target
    theta_max_deg: float = 89.5
    time_limit_s: float = 40.0
    spill_tolerance_ml: float = 1.0
    success_fill: float = 0.9
    goal_tolerance_fraction: float = 0.125  # k = V_all / N for the default N = 8


@dataclass(frozen=True)
class Addition:
    """Drink or ice added to the target during the pour (the paper's Situation B): at ``time_s``,
    or, with ``at_target_ml``, as soon as the target first holds that much (a person topping up
    when they see the glass at some level)."""

    time_s: float
    volume_ml: float
    kind: str = "drink"  # "drink" (poured from another cup) or "ice" (cubes dropped in)
    duration_s: float = 1.0
    at_target_ml: float | None = None


@dataclass(frozen=True)
class Perturbations:
    """Switchable disturbances of the paper's robustness experiments (all off by default)."""

    hand: bool = False  # a hand entering the view
    stirring_stick: bool = False
    plate: bool = False  # a plate under the target
    occluder: bool = False  # a large container occluding the view
    camera_shift: bool = False  # a changed camera pose
    lighting: bool = False  # changed lighting

    @classmethod
    def from_names(cls, names) -> "Perturbations":
        names = list(names or [])
        unknown = set(names) - set(cls.__dataclass_fields__)
        if unknown:
            raise ValueError(f"unknown perturbations {sorted(unknown)}; known: {sorted(cls.__dataclass_fields__)}")
        return cls(**{n: True for n in names})

    def names(self) -> list[str]:
        return [n for n in self.__dataclass_fields__ if getattr(self, n)]


@dataclass(frozen=True)
class ResetOptions:
    initial_fill_ml: float = 0.0  # drink already in the target (Situation A)
    additions: tuple[Addition, ...] = ()
    goal_ml: float | None = None  # pour this much instead of filling up (manipulability)
    source_ml: float | None = None  # drink in the source cup; default 1.5-1.8x capacity
    perturbations: Perturbations = field(default_factory=Perturbations)


@dataclass
class Layout:
    """Where things stand in the camera plane (metres; table top at y = 0, target at x = 0)."""

    base: float  # target's bottom thickness: inner bottom height
    pivot: tuple[float, float]  # wrist roll axis
    grip_height: float  # grip point above the cup's bottom, along the cup axis


@dataclass
class GroundTruth:
    """What only the world knows; a real rig has none of it."""

    t: float
    theta: float
    omega: float
    source_ml: float
    target_ml: float
    in_flight_ml: float
    spilled_ml: float
    added_ml: float
    outflow_ml_s: float  # leaving the lip
    inflow_ml_s: float  # arriving in the target (stream and additions)
    head_mm: float
    slosh_mm: float
    spilled_by_cause: dict

    def as_row(self) -> dict:
        row = {k: v for k, v in self.__dict__.items() if k != "spilled_by_cause"}
        row.update({f"spilled_{c}_ml": self.spilled_by_cause[c] for c in SPILL_CAUSES})
        return row


@dataclass
class StepResult:
    frame: np.ndarray  # HxWx3 uint8, BGR as OpenCV gives it
    kinematics: np.ndarray  # 6-D gripper velocity (vx, vy, vz, wx, wy, wz) and tilt
    truth: GroundTruth
    done: bool


def rotate(theta: float, u: float, v: float) -> tuple[float, float]:
    """Cup frame (u across, towards the pouring lip; v along the axis) to world, tilted by theta towards +x."""
    c, s = math.cos(theta), math.sin(theta)
    return u * c + v * s, -u * s + v * c


class PouringWorld:
    """Closed-loop pouring bench. ``reset`` to a scene, then ``step(omega)`` at 25 Hz."""

    def __init__(self, physics: PhysicsConfig | None = None, resolution=CAMERA_RESOLUTION, render: bool = True):
        self.physics = physics or PhysicsConfig()
        self.render = render  # False: physics only (frames are None), for fast physics tests
        self.resolution = tuple(int(x) for x in resolution)
        self.dt = 1.0 / self.physics.fps
        self.cup = SourceCup()
        self._renderer = None

    # --- set-up --------------------------------------------------------------------
    def reset(self, scene: int | Scene, seed: int, options: ResetOptions | None = None) -> StepResult:
        from ehil.sim.render import Renderer  # local: the physics alone needs no OpenCV

        self.scene = scene if isinstance(scene, Scene) else get_scene(scene)
        self.options = options or ResetOptions()
        self.rng = np.random.default_rng(seed)
        self.target: Container = self.scene.container
        cap = self.target.capacity
        if self.options.source_ml is not None:
            source = self.options.source_ml * ML
        else:
            source = cap * self.rng.uniform(1.5, 1.8)
        self.source = min(source, 0.92 * self.cup.capacity)
        self.target_vol = min(self.options.initial_fill_ml * ML, cap)
        self.initial_total = self.source + self.target_vol
        self.added = 0.0
        # When each addition starts: fixed times now, fill-triggered ones once the level is reached.
        self.addition_start = [a.time_s if a.at_target_ml is None else None for a in self.options.additions]
        self.spilled = {c: 0.0 for c in SPILL_CAUSES}
        self.parcels: deque = deque()  # (arrival time, volume into target, volume missing it)
        self.theta = 0.0
        self.omega = 0.0
        self.slosh = 0.0
        self.t = 0.0
        self.has_poured = False
        self.outflow = 0.0
        self.inflow = 0.0
        self.head = 0.0
        self.stream = None  # (lip xy, exit velocity xy, flow m^3/s, end height) for the renderer
        self.layout = self._place_cup()
        self._renderer = Renderer(self, self.resolution, self.rng) if self.render else None
        return self._result()

    def _place_cup(self) -> Layout:
        """Hold the cup as an operator would: lip just inside the near rim, a few cm above it."""
        base = 0.004
        grip = 0.45 * self.cup.height
        theta_typ = min(self.cup.critical_angle(self.source) + math.radians(12.0), math.radians(80.0))
        lx, ly = rotate(theta_typ, self.cup.radius, self.cup.height - grip)
        rim_r = self.target.rim_radius
        lip_x = -rim_r * self.rng.uniform(0.45, 0.75)
        lip_y = base + self.target.height + self.rng.uniform(0.045, 0.06)
        return Layout(base=base, pivot=(lip_x - lx, lip_y - ly), grip_height=grip)

    # --- geometry in the world ---------------------------------------------------------
    def lip_position(self, theta: float | None = None) -> tuple[float, float]:
        theta = self.theta if theta is None else theta
        dx, dy = rotate(theta, self.cup.radius, self.cup.height - self.layout.grip_height)
        return self.layout.pivot[0] + dx, self.layout.pivot[1] + dy

    def cup_to_world(self, u: float, v: float, theta: float | None = None) -> tuple[float, float]:
        """Cup-frame point (v from the cup's bottom) to world."""
        theta = self.theta if theta is None else theta
        dx, dy = rotate(theta, u, v - self.layout.grip_height)
        return self.layout.pivot[0] + dx, self.layout.pivot[1] + dy

    @property
    def rim_height(self) -> float:
        return self.layout.base + self.target.height

    @property
    def surface_height(self) -> float:
        return self.layout.base + self.target.fill_height(self.target_vol)

    # --- physics -----------------------------------------------------------------------
    def _flow(self, head: float) -> float:
        return 2.0 * self.physics.discharge_coefficient * math.sqrt(G * self.cup.radius) * head * head

    def _trajectory(self, vx: float, vy: float, x0: float, y0: float, y_end: float) -> tuple[float, float]:
        """Time and x where a ballistic path from (x0, y0) reaches height y_end (y_end <= y0)."""
        drop = max(y0 - y_end, 0.0)
        # y0 + vy t - g t^2 / 2 = y_end  ->  t = (vy + sqrt(vy^2 + 2 g drop)) / g
        t = (vy + math.sqrt(vy * vy + 2 * G * drop)) / G
        return t, x0 + vx * t

    def _release(self, volume: float, flow: float, surge_part: float) -> None:
        """Send ``volume`` over the lip: dribble and splash spill at once, the rest flies."""
        ph = self.physics
        q_ml = flow / ML
        dribble = 0.0
        if q_ml < ph.dribble_flow_ml_s:
            dribble = volume * ph.dribble_max_fraction * (1.0 - q_ml / ph.dribble_flow_ml_s) ** 2
        splash = min(volume - dribble, surge_part * ph.surge_splash_fraction)
        self.spilled["dribble"] += dribble
        self.spilled["surge"] += splash
        flying = volume - dribble - splash
        if flying <= 0.0:
            return
        # The free surface is level, so the drink leaves the lip horizontally at v0, plus the lip's own motion.
        v0 = (2.0 / 3.0) * math.sqrt(2.0 * G * max(self.head, 0.0))
        lx, ly = self.lip_position()
        c, s = math.cos(self.theta), math.sin(self.theta)
        r = self.cup.height - self.layout.grip_height
        vlx = self.omega * (-self.cup.radius * s + r * c)
        vly = self.omega * (-self.cup.radius * c - r * s)
        vx, vy = v0 + vlx, vly
        rim_y = self.rim_height
        rim_r = self.target.rim_radius
        if ly > rim_y:
            t_rim, x_rim = self._trajectory(vx, vy, lx, ly, rim_y)
        else:
            t_rim, x_rim = 0.0, lx
        # Jet diameter at the rim from continuity, q = v * pi d^2 / 4.
        v_rim = math.hypot(vx, vy - G * t_rim)
        d = 2.0 * math.sqrt(max(flow, 1e-12) / (math.pi * max(v_rim, 0.05)))
        overlap = max(0.0, min(x_rim + d / 2, rim_r) - max(x_rim - d / 2, -rim_r))
        inside = min(overlap / d, 1.0) if d > 0 else float(abs(x_rim) < rim_r)
        t_in, _ = self._trajectory(vx, vy, lx, ly, min(self.surface_height, ly))
        t_out, _ = self._trajectory(vx, vy, lx, ly, 0.0)
        if inside > 0.0:
            self.parcels.append((self.t + t_in, flying * inside, 0.0))
        if inside < 1.0:
            self.parcels.append((self.t + t_out, 0.0, flying * (1.0 - inside)))
        self.stream = (lx, ly, vx, vy, flow, inside)

    def _add_to_target(self, volume: float) -> None:
        self.target_vol += volume
        over = self.target_vol - self.target.capacity
        if over > 0.0:
            self.target_vol -= over
            self.spilled["overflow"] += over

    def step(self, omega: float) -> StepResult:
        ph = self.physics
        if not math.isfinite(omega):
            raise ValueError(f"omega must be finite, got {omega!r}")
        dt = self.dt
        alpha = (omega - self.omega) / dt
        self.omega = float(omega)
        excess_dv = max(0.0, abs(alpha) - ph.slosh_accel_threshold) * dt
        self.slosh = self.slosh * math.exp(-dt / ph.slosh_decay_s) + ph.slosh_gain * excess_dv
        sub = dt / ph.substeps
        theta_max = math.radians(ph.theta_max_deg)
        out_total = 0.0
        in_total = 0.0
        self.stream = None
        for _ in range(ph.substeps):
            self.theta = min(max(self.theta + self.omega * sub, 0.0), theta_max)
            self.t += sub
            cap_s = self.cup.holdable_volume(self.theta)
            area = self.cup.surface_area(self.theta)
            nominal_head = max(0.0, (self.source - cap_s) / area)
            self.head = nominal_head + (self.slosh if self.source > cap_s - self.slosh * area else 0.0)
            flow = self._flow(self.head)
            if flow > 0.0:
                # Never release more than lies above the lip (plus the slosh crest).
                volume = min(flow * sub, max(self.source - cap_s + self.slosh * area, 0.0), self.source)
                surge_part = volume * (1.0 - (self._flow(nominal_head) / flow)) if flow > 0 else 0.0
                if volume > 0.0:
                    self.source -= volume
                    self.has_poured = True
                    out_total += volume
                    self._release(volume, volume / sub, surge_part)
            # Deliver what has landed.
            while self.parcels and self.parcels[0][0] <= self.t:
                _, v_in, v_miss = self.parcels.popleft()
                self.spilled["miss"] += v_miss
                if v_in > 0.0:
                    in_total += v_in
                    self._add_to_target(v_in)
            for i, add in enumerate(self.options.additions):
                start = self.addition_start[i]
                if start is None:
                    if self.target_vol < add.at_target_ml * ML:
                        continue
                    start = self.addition_start[i] = self.t - sub
                if start <= self.t - sub / 2 < start + add.duration_s:
                    v = add.volume_ml * ML * sub / add.duration_s
                    self.added += v
                    in_total += v
                    self._add_to_target(v)
        self.outflow = out_total / dt
        self.inflow = in_total / dt
        return self._result()

    # --- bookkeeping ---------------------------------------------------------------------
    @property
    def in_flight(self) -> float:
        return sum(p[1] + p[2] for p in self.parcels)

    def mass_balance_error_ml(self) -> float:
        total = self.source + self.in_flight + self.target_vol + sum(self.spilled.values())
        return (total - self.initial_total - self.added) / ML

    @property
    def done(self) -> bool:
        if self.t >= self.physics.time_limit_s - 1e-9:
            return True
        settled = not self.parcels and self.outflow == 0.0
        if self.has_poured and self.theta <= math.radians(1.0) and settled:
            return True
        return self.source < 0.5 * ML and settled

    def truth(self) -> GroundTruth:
        return GroundTruth(
            t=self.t,
            theta=self.theta,
            omega=self.omega,
            source_ml=self.source / ML,
            target_ml=self.target_vol / ML,
            in_flight_ml=self.in_flight / ML,
            spilled_ml=sum(self.spilled.values()) / ML,
            added_ml=self.added / ML,
            outflow_ml_s=self.outflow / ML,
            inflow_ml_s=self.inflow / ML,
            head_mm=self.head * 1e3,
            slosh_mm=self.slosh * 1e3,
            spilled_by_cause={c: v / ML for c, v in self.spilled.items()},
        )

    def kinematics(self) -> np.ndarray:
        """6-D gripper velocity in the base frame and the tilt. The roll axis is the camera's
        optical axis (z, towards the camera); tilting towards the target is a negative wz."""
        v = np.zeros(7)
        v[5] = -self.omega
        v[6] = self.theta
        return v

    def _result(self) -> StepResult:
        frame = self._renderer.render() if self._renderer is not None else None
        return StepResult(frame, self.kinematics(), self.truth(), self.done)

    def outcome(self) -> dict:
        """Success and failure causes of the episode so far (call when done)."""
        ph = self.physics
        cap_ml = self.target.capacity / ML
        final = self.target_vol / ML
        spilled = {c: v / ML for c, v in self.spilled.items()}
        causes = [c for c in SPILL_CAUSES if spilled[c] > 0.25 * ph.spill_tolerance_ml]
        spill_ok = sum(spilled.values()) < ph.spill_tolerance_ml
        if self.options.goal_ml is None:
            fill_ok = final >= ph.success_fill * cap_ml
            goal = ph.success_fill * cap_ml
        else:
            goal = self.options.goal_ml
            fill_ok = abs(final - goal) <= ph.goal_tolerance_fraction * cap_ml
        if not fill_ok and final < goal:
            causes.append("underfill")
        if not spill_ok and not causes:
            causes.append(max(spilled, key=spilled.get))
        return {
            "success": bool(spill_ok and fill_ok),
            "final_ml": final,
            "capacity_ml": cap_ml,
            "fill_fraction": final / cap_ml,
            "spilled_ml": sum(spilled.values()),
            "spilled_by_cause_ml": spilled,
            "failure_causes": [] if (spill_ok and fill_ok) else causes,
        }
