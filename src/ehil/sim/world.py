"""The pouring world: lumped pouring physics, stepped at 25 Hz with a commanded
angular velocity, returning the camera frame, the kinematics and the ground truth.

The physics, its references and every parameter's source are in ``docs/world.md``:
flow over the lip by the weir law from the head above the critical angle, a
ballistic stream whose landing point decides inflow or miss, a drain lag that
makes stopping late overshoot, the teapot effect at low flow, sloshing as the
first antisymmetric mode of the liquid in the cup (a damped oscillator driven by
the cup's motion, its crest bounded by breaking), contact between the cup and the
target's walls (the wrist stops), and overflow. Mass is conserved: initial source
+ initial target + additions = source + in flight + target + spilled, at every
step. Spilled drink lands on the table where it falls (``puddles``), so the camera
can see it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ehil.sim.geometry import ML, Container, SourceCup
from ehil.sim.scenes import Scene, get_scene
from ehil.vocabulary import CAMERA_RESOLUTION

G = 9.81  # m/s^2
SPILL_CAUSES = ("miss", "overflow", "dribble", "surge")
XI_1 = 1.8411837813  # first root of J1': the first antisymmetric sloshing mode of a circular cylinder
# Mode 1's share of a tilted plane at the wall, 2 / (xi^2 - 1) (Bessel expansion of r cos(phi); Ibrahim 2005, ch. 2).
MODE1_WALL_SHARE = 2.0 / (XI_1**2 - 1.0)
# Volume of mode 1's crest half (above the mean surface) per unit wall elevation and free-surface area:
# 2 / (pi J1(xi)) * int_0^1 J1(xi r) r dr = 0.2585 (computed by quadrature, see docs/world.md).
MODE1_CREST_VOLUME = 0.2585


@dataclass(frozen=True)
class PhysicsConfig:
    """The world's physical parameters; each one's source is in docs/world.md (section Parameters)."""

    fps: int = 25  # the paper's control rate (Algorithm 2)
    substeps: int = 4
    discharge_coefficient: float = 0.6  # sharp-crested weir, 0.58-0.62 (Bos 1989)
    dribble_flow_ml_s: float = 2.0  # teapot effect below about 1-3 ml/s (Duez et al. 2010)
    dribble_max_fraction: float = 0.6
    kinematic_viscosity_m2_s: float = 1.0e-6  # water at 20 C; coffee, tea, juice within 1-2x
    slosh_breaking_steepness: float = 0.218  # standing-wave height / wavelength at breaking (Penney & Price 1952)
    theta_max_deg: float = 90.0  # the wrist's roll range in the world; at 90 deg the cup holds nothing
    trickle_ml_s: float = 0.5  # below this a lip drips rather than pours (Clanet & Lasheras 1999): the stream has ended
    hold_end_s: float = 2.0  # a wrist held still this long after the stream ended has ended the pour
    puddle_depth_mm: float = 3.0  # a drink puddle's depth on a table, 2 l_c sin(theta_c / 2) (de Gennes et al. 2004)
    time_limit_s: float = 40.0
    spill_tolerance_ml: float = 1.0  # the paper's success rule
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
    """Switchable disturbances of the paper's robustness experiments and of a real camera's pipeline
    (all off by default)."""

    hand: bool = False  # a hand entering the view
    stirring_stick: bool = False
    plate: bool = False  # a plate under the target
    occluder: bool = False  # a large container occluding the view
    camera_shift: bool = False  # a changed camera pose
    lighting: bool = False  # changed lighting
    # The camera pipeline a real rig's frames come through (issue 38; ehil.sim.render, docs/world.md):
    mjpeg: bool = False  # each frame JPEG-compressed, as a USB camera's MJPEG stream
    auto_exposure: bool = False  # the exposure hunting: brightness swinging slowly
    sensor_noise: bool = False  # a small sensor in dim light: noise 2-3 times the usual
    frame_delay: bool = False  # the frame arrives one or two steps late

    @classmethod
    def from_names(cls, names) -> "Perturbations":
        names = list(names or [])
        unknown = set(names) - set(cls.__dataclass_fields__)
        if unknown:
            raise ValueError(f"unknown perturbations {sorted(unknown)}; known: {sorted(cls.__dataclass_fields__)}")
        return cls(**{n: True for n in names})

    def names(self) -> list[str]:
        return [n for n in self.__dataclass_fields__ if getattr(self, n)]


CAMERA_PIPELINE = ("mjpeg", "auto_exposure", "sensor_noise", "frame_delay")  # Perturbations of a real camera's pipeline
UNDISTURBED = "none"  # a robustness case with no perturbation: the same seeds, what each case is read against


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
    omega: float  # the tilt rate that happened over the last step (0 when saturated or stopped by contact)
    omega_cmd: float  # the tilt rate commanded for it
    source_ml: float
    target_ml: float
    in_flight_ml: float
    spilled_ml: float
    added_ml: float
    outflow_ml_s: float  # leaving the lip
    inflow_ml_s: float  # arriving in the target (stream and additions)
    head_mm: float  # the liquid's height over the lip there, crest included
    slosh_mm: float  # mode 1's wall elevation on the lip side (signed)
    contact: int  # 1 when the cup touched the target's wall during the step (the wrist stopped there)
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


@dataclass
class Parcel:
    """Drink in the air: at time ``t`` it enters the target, or lands on the table at ``x_table``."""

    t: float
    volume: float
    into_target: bool
    cause: str | None = None  # the spill cause, when it misses
    x_table: float = 0.0


@dataclass
class Puddle:
    """Spilled drink on the table, centred at ``x``; a puddle around the target's foot is a ring."""

    x: float
    inner_radius: float
    volume: float

    def radius(self, depth: float) -> float:
        return math.sqrt(self.inner_radius**2 + self.volume / (math.pi * depth))


TARGET_WALL = 0.002  # the target's wall thickness (m), as drawn
LATERAL_AZIMUTHS = np.linspace(0.0, math.pi, 33)  # quadrature of the cup's rim from the lip round one side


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
        elif self.scene.source_ratio is not None:  # a drawn scene fixes its source's fill
            source = cap * self.scene.source_ratio
        else:
            source = cap * self.rng.uniform(1.5, 1.8)
        self.source = min(source, 0.92 * self.cup.capacity)
        self.target_vol = min(self.options.initial_fill_ml * ML, cap)
        self.initial_total = self.source + self.target_vol
        self.added = 0.0
        # When each addition starts: fixed times now, fill-triggered ones once the level is reached.
        self.addition_start = [a.time_s if a.at_target_ml is None else None for a in self.options.additions]
        self.spilled = {c: 0.0 for c in SPILL_CAUSES}
        self.parcels: list[Parcel] = []
        self.puddles: list[Puddle] = []
        self.theta = 0.0
        self.omega = 0.0  # the rate that happened over the last step
        self.omega_cmd = 0.0
        self.slosh = 0.0  # mode 1's wall elevation on the lip side (m)
        self.slosh_rate = 0.0
        self._drive_velocity = 0.0
        self.contact = False
        self.still_s = 0.0
        self.t = 0.0
        self.has_poured = False
        self.outflow = 0.0
        self.inflow = 0.0
        self.head = 0.0
        self._level = 0.0
        self.stream = None  # (lip xy, exit velocity xy, flow m^3/s, share inside) for the renderer
        self.last_overflow_t = -math.inf
        self.last_dribble_t = -math.inf
        self.dribble_from = None  # where dribble leaves the cup (the cup's lowest point), for the renderer
        self._walls = None
        self.layout = self._place_cup()
        self._renderer = Renderer(self, self.resolution, self.rng) if self.render else None
        return self._result()

    def _place_cup(self) -> Layout:
        """Hold the cup as an operator would: lip just inside the near rim, a few cm above it, and
        high enough that the cup clears the target's rim at every tilt the wrist can reach."""
        base = 0.004
        grip = 0.45 * self.cup.height
        theta_typ = min(self.cup.critical_angle(self.source) + math.radians(12.0), math.radians(80.0))
        lx, ly = rotate(theta_typ, self.cup.radius, self.cup.height - grip)
        rim_r = self.target.rim_radius
        lip_x = -rim_r * self.rng.uniform(0.45, 0.75)
        lip_y = base + self.target.height + self.rng.uniform(0.045, 0.06)
        pivot = (lip_x - lx, lip_y - ly)
        self.layout = Layout(base=base, pivot=pivot, grip_height=grip)
        tilts = np.radians(np.arange(0.0, self.physics.theta_max_deg + 1e-9, 1.0))
        lift = 0.0
        while any(self.touches_target(float(th)) for th in tilts) and lift < 0.1:
            lift += 0.002
            self.layout = Layout(base=base, pivot=(pivot[0], pivot[1] + lift), grip_height=grip)
        if lift > 0.0:  # the rim was in the way: a person keeps a few millimetres of margin
            self.layout = Layout(base=base, pivot=(pivot[0], pivot[1] + lift + 0.003), grip_height=grip)
        return self.layout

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

    def cup_corners(self, theta: float | None = None) -> list[tuple[float, float]]:
        r, h = self.cup.radius, self.cup.height
        return [self.cup_to_world(u, v, theta) for u, v in ((-r, 0.0), (r, 0.0), (r, h), (-r, h))]

    @property
    def rim_height(self) -> float:
        return self.layout.base + self.target.height

    @property
    def surface_height(self) -> float:
        return self.layout.base + self.target.fill_height(self.target_vol)

    def wall_segments(self) -> np.ndarray:
        """The target's walls and inner bottom in the camera plane, as (n, 2, 2) segments (metres)."""
        if self._walls is None:
            prof = self.target.profile(16)
            hs, rs = prof[:, 0] + self.layout.base, prof[:, 1]
            segs = []
            for side in (-1.0, 1.0):
                inner = np.stack([side * rs, hs], 1)
                outer = np.stack([side * (rs + TARGET_WALL), hs], 1)
                outline = np.concatenate([inner, outer[::-1], [[side * (rs[0] + TARGET_WALL), 0.0]]])
                segs.append(np.stack([outline[:-1], outline[1:]], 1))
            segs.append(np.array([[[-rs[0], hs[0]], [rs[0], hs[0]]]]))
            self._walls = np.concatenate(segs)
        return self._walls

    def touches_target(self, theta: float) -> bool:
        """Whether the cup's body (a rectangle in the camera plane) meets the target's walls at ``theta``."""
        corners = self.cup_corners(theta)
        if min(y for _, y in corners) > self.rim_height + 1e-4:
            return False  # wholly above the rim: nothing of the target is that high
        seg = self.wall_segments()
        c, s = math.cos(theta), math.sin(theta)
        d = seg - np.asarray(self.layout.pivot)
        u = d[..., 0] * c - d[..., 1] * s
        v = d[..., 0] * s + d[..., 1] * c + self.layout.grip_height
        return bool(segments_meet_box(u, v, self.cup.radius, self.cup.height).any())

    # --- physics -----------------------------------------------------------------------
    def _flow(self, head: float) -> float:
        return 2.0 * self.physics.discharge_coefficient * math.sqrt(G * self.cup.radius) * head * head

    def _trajectory(self, vx: float, vy: float, x0: float, y0: float, y_end: float) -> tuple[float, float]:
        """Time and x where a ballistic path from (x0, y0) reaches height y_end (y_end <= y0)."""
        drop = max(y0 - y_end, 0.0)
        # y0 + vy t - g t^2 / 2 = y_end  ->  t = (vy + sqrt(vy^2 + 2 g drop)) / g
        t = (vy + math.sqrt(vy * vy + 2 * G * drop)) / G
        return t, x0 + vx * t

    def slosh_mode(self) -> tuple[float, float]:
        """Natural frequency (rad/s) and damping ratio of the liquid's first antisymmetric mode in the cup.

        omega_1^2 = (g xi / R) tanh(xi h / R), xi = 1.841, h the liquid's depth were the cup upright
        (Abramson 1966, NASA SP-106, ch. 2); zeta from the viscous boundary layer at the wall,
        log decrement 4.98 nu^1/2 R^-3/4 g^-1/4 (Stephens et al. 1962, in SP-106 ch. 4).
        """
        r = self.cup.radius
        depth = max(self.source / (math.pi * r * r), 1e-4)
        w1 = math.sqrt(G * XI_1 / r * math.tanh(XI_1 * depth / r))
        zeta = 4.98 * math.sqrt(self.physics.kinematic_viscosity_m2_s) * r**-0.75 * G**-0.25 / (2.0 * math.pi)
        return w1, zeta

    def _slosh_step(self, omega: float, dt: float) -> None:
        """Advance mode 1 over ``dt`` with the cup turning at ``omega``.

        The mode is driven by the horizontal acceleration of the liquid it moves: the point on the cup's
        axis one decay depth R / xi below the free surface (the mode's motion decays as cosh(xi z / R)).
        A step change of that point's velocity is an impulse on the mode; between steps the mode rings
        freely (exact solution of the damped oscillator), and a crest beyond the breaking height breaks.
        """
        w1, zeta = self.slosh_mode()
        r = self.cup.radius
        depth = self.source / (math.pi * r * r)
        lever = max(depth - r / XI_1, 0.0) - self.layout.grip_height
        velocity = lever * math.cos(self.theta) * omega  # horizontal velocity of the driving point
        # Static limit: a lateral acceleration a tilts the surface by a/g; mode 1 carries 2/(xi^2-1) of that
        # tilt's wall elevation R a / g. Forcing -kappa a with kappa / w1^2 = 2 R / ((xi^2 - 1) g).
        kappa = MODE1_WALL_SHARE * r * w1 * w1 / G
        self.slosh_rate -= kappa * (velocity - self._drive_velocity)
        self._drive_velocity = velocity
        wd = w1 * math.sqrt(1.0 - zeta * zeta)
        decay = math.exp(-zeta * w1 * dt)
        cw, sw = math.cos(wd * dt), math.sin(wd * dt)
        eta, rate = self.slosh, self.slosh_rate
        self.slosh = decay * (eta * cw + (rate + zeta * w1 * eta) / wd * sw)
        self.slosh_rate = decay * (rate * cw - (w1 * w1 * eta + zeta * w1 * rate) / wd * sw)
        crest = self.physics.slosh_breaking_steepness * math.pi * r / XI_1  # half the breaking wave height
        if abs(self.slosh) > crest:
            self.slosh = math.copysign(crest, self.slosh)
            self.slosh_rate = 0.0  # the breaking crest loses its energy

    def _landing(self, x0: float, y0: float, vx: float, vy: float, flow: float) -> tuple[float, float, float, float]:
        """Where drink leaving (x0, y0) at (vx, vy) goes: (share into the target, time to the drink's
        surface, time to the table, x on the table). A jet crossing the rim's plane is in where it
        crosses inside the rim (by its width); one that starts below the rim plane is in when it starts
        inside the opening."""
        base = self.layout.base
        rim_y = self.rim_height
        rim_r = self.target.rim_radius
        if y0 > rim_y:
            t_rim, x_rim = self._trajectory(vx, vy, x0, y0, rim_y)
            # Jet diameter at the rim from continuity, q = v * pi d^2 / 4.
            v_rim = math.hypot(vx, vy - G * t_rim)
            d = 2.0 * math.sqrt(flow / (math.pi * max(v_rim, 0.05))) if flow > 0.0 else 0.0
            if d > 0.0:
                overlap = max(0.0, min(x_rim + d / 2, rim_r) - max(x_rim - d / 2, -rim_r))
                inside = min(overlap / d, 1.0)
            else:
                inside = float(abs(x_rim) < rim_r)
            if inside > 0.0 and flow > 0.0:
                inside *= self._lateral_share(x_rim, rim_r)
        else:  # the lip is in the rim's plane or below it: inside the opening, all of it is in
            inside = float(abs(x0) < self.target.radius(y0 - base))
        t_in, _ = self._trajectory(vx, vy, x0, y0, min(self.surface_height, y0))
        t_out, x_table = self._trajectory(vx, vy, x0, y0, 0.0)
        return inside, t_in, t_out, x_table

    def _lateral_share(self, x: float, opening_radius: float) -> float:
        """Share of the sheet over the cup's rim that falls within the target's opening across the
        camera's line of sight, where the jet crosses the rim plane at ``x``.

        The liquid overtops the rim where its local height, level + eta cos(phi) on the sloshing
        surface, exceeds the rim's, R sin(theta) (1 - cos(phi)) above the lip at azimuth phi; the local
        weir flow goes as that head^(3/2), and each part falls from R sin(phi) off the camera plane
        (surface tension gathers the sheet; it is not flung sideways). A level pour leaves over a short
        arc and lands whole; a sloshing crest overtops a long arc and some of it falls beside the target.
        """
        r = self.cup.radius
        phis = LATERAL_AZIMUTHS
        h = self._level + self.slosh * np.cos(phis) - r * math.sin(self.theta) * (1.0 - np.cos(phis))
        weight = np.maximum(h, 0.0) ** 1.5
        total = weight.sum()
        if total <= 0.0:
            return 1.0
        chord = math.sqrt(max(opening_radius**2 - x * x, 0.0))
        return float(weight[r * np.sin(phis) <= chord].sum() / total)

    def _launch(self, volume: float, x0: float, y0: float, vx: float, vy: float, flow: float,
                miss_causes: dict) -> float:
        """Send ``volume`` from (x0, y0); what misses is booked by ``miss_causes`` (cause: share)."""
        inside, t_in, t_out, x_table = self._landing(x0, y0, vx, vy, flow)
        if inside > 0.0:
            self.parcels.append(Parcel(self.t + t_in, volume * inside, True))
        if inside < 1.0:
            for cause, share in miss_causes.items():
                if share > 1e-9:
                    self.parcels.append(Parcel(self.t + t_out, volume * (1.0 - inside) * share, False, cause, x_table))
        return inside

    def _release(self, volume: float, flow: float, surge_share: float, omega: float) -> None:
        """Send ``volume`` over the lip: at low flow part runs down the cup's outside (dribble) and drips
        from its lowest point; the rest flies as a jet. The part of the jet that sloshing added
        (``surge_share``) is booked as surge where it misses."""
        ph = self.physics
        q_ml = flow / ML
        dribble = 0.0
        if q_ml < ph.dribble_flow_ml_s:
            dribble = volume * ph.dribble_max_fraction * (1.0 - q_ml / ph.dribble_flow_ml_s) ** 2
        if dribble > 0.0:
            x0, y0 = min(self.cup_corners(), key=lambda p: p[1])
            self._launch(dribble, x0, y0, 0.0, 0.0, 0.0, {"dribble": 1.0})
            self.last_dribble_t = self.t
            self.dribble_from = (x0, y0)
        flying = volume - dribble
        if flying <= 0.0:
            return
        # The free surface is level, so the drink leaves the lip horizontally at v0, plus the lip's own motion.
        v0 = (2.0 / 3.0) * math.sqrt(2.0 * G * max(self.head, 0.0))
        lx, ly = self.lip_position()
        c, s = math.cos(self.theta), math.sin(self.theta)
        r = self.cup.height - self.layout.grip_height
        vlx = omega * (-self.cup.radius * s + r * c)
        vly = omega * (-self.cup.radius * c - r * s)
        # The liquid at the lip also rises with a growing crest (a standing wave moves vertically at the wall).
        vx, vy = v0 + vlx, vly + max(self.slosh_rate, 0.0)
        inside = self._launch(flying, lx, ly, vx, vy, flow, {"miss": 1.0 - surge_share, "surge": surge_share})
        self.stream = (lx, ly, vx, vy, flow, inside)

    def _add_to_target(self, volume: float) -> None:
        self.target_vol += volume
        over = self.target_vol - self.target.capacity
        if over > 0.0:
            self.target_vol -= over
            self.spilled["overflow"] += over
            self.last_overflow_t = self.t
            self._pour_on_table(0.0, over)  # runs down the outside all round: a ring at the foot

    def _pour_on_table(self, x: float, volume: float) -> None:
        """Spilled drink reaching the table at ``x``; at the target's foot it spreads round it."""
        foot = self.target.radius(0.0) + TARGET_WALL
        if abs(x) < foot + 0.004:  # fell against the target's outside and ran down it
            ring = next((p for p in self.puddles if p.inner_radius > 0.0), None)
            if ring is None:
                self.puddles.append(Puddle(0.0, foot, volume))
            else:
                ring.volume += volume
            return
        for p in self.puddles:
            if p.inner_radius == 0.0 and abs(p.x - x) < 0.015:
                p.x = (p.x * p.volume + x * volume) / (p.volume + volume)
                p.volume += volume
                return
        self.puddles.append(Puddle(x, 0.0, volume))

    def step(self, omega: float) -> StepResult:
        ph = self.physics
        if not math.isfinite(omega):
            raise ValueError(f"omega must be finite, got {omega!r}")
        dt = self.dt
        self.omega_cmd = float(omega)
        sub = dt / ph.substeps
        theta_max = math.radians(ph.theta_max_deg)
        theta_start = self.theta
        out_total = 0.0
        in_total = 0.0
        self.stream = None
        self.contact = False
        for _ in range(ph.substeps):
            theta_old = self.theta
            theta_new = min(max(theta_old + self.omega_cmd * sub, 0.0), theta_max)
            if theta_new != theta_old and self.touches_target(theta_new):
                # The wrist stops where the cup meets the wall (bisection for the last free angle).
                free, hit = theta_old, theta_new
                for _ in range(12):
                    mid = 0.5 * (free + hit)
                    free, hit = (free, mid) if self.touches_target(mid) else (mid, hit)
                theta_new = free
                self.contact = True
            self.theta = theta_new
            omega_sub = (theta_new - theta_old) / sub  # what happened, not what was asked
            self.t += sub
            self._slosh_step(omega_sub, sub)
            cap_s = self.cup.holdable_volume(self.theta)
            area = self.cup.surface_area(self.theta)
            if self.source >= cap_s:
                # The level surface's height over the lip: the excess over the lip plane's area for a small
                # head (the lumped law), bounded by where that volume really stands in the cup's mouth.
                level = min((self.source - cap_s) / area, -self.cup.level_below_lip(self.theta, self.source))
            elif self.source > 0.0:
                level = -self.cup.level_below_lip(self.theta, self.source)
            else:
                level = -math.inf
            self._level = level
            head = level + self.slosh  # the crest on the lip side rises and falls with the mode
            self.head = max(head, 0.0)
            flow = self._flow(self.head)
            if flow > 0.0:
                # Only what lies over the lip can leave: the excess of the level surface plus the crest's part.
                crest = MODE1_CREST_VOLUME * area * max(min(self.slosh, head), 0.0)
                volume = min(flow * sub, max(self.source - cap_s, 0.0) + crest, self.source)
                if volume > 0.0:
                    surge_share = min(max(1.0 - self._flow(max(level, 0.0)) / flow, 0.0), 1.0)
                    self.source -= volume
                    self.has_poured = True
                    out_total += volume
                    self._release(volume, volume / sub, surge_share, omega_sub)
            # Deliver what has landed.
            landed = [p for p in self.parcels if p.t <= self.t]
            if landed:
                self.parcels = [p for p in self.parcels if p.t > self.t]
            for p in landed:
                if p.into_target:
                    in_total += p.volume
                    self._add_to_target(p.volume)
                else:
                    self.spilled[p.cause] += p.volume
                    self._pour_on_table(p.x_table, p.volume)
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
        self.omega = (self.theta - theta_start) / dt
        self.still_s = self.still_s + dt if self.theta == theta_start else 0.0
        self.outflow = out_total / dt
        self.inflow = in_total / dt
        return self._result()

    # --- bookkeeping ---------------------------------------------------------------------
    @property
    def in_flight(self) -> float:
        return sum(p.volume for p in self.parcels)

    def mass_balance_error_ml(self) -> float:
        total = self.source + self.in_flight + self.target_vol + sum(self.spilled.values())
        return (total - self.initial_total - self.added) / ML

    @property
    def done(self) -> bool:
        """The time limit; or, once the stream has ended (dripping, next to nothing in the air):
        the cup back upright after a pour, the source empty, or the wrist held still after a pour."""
        ph = self.physics
        if self.t >= ph.time_limit_s - 1e-9:
            return True
        # A trickle has about 0.2 s of drink in the air (the fall from the lip).
        if self.outflow >= ph.trickle_ml_s * ML or self.in_flight >= 0.2 * ph.trickle_ml_s * ML:
            return False
        if self.has_poured and self.theta <= math.radians(1.0):
            return True
        if self.source < 0.5 * ML:
            return True
        return self.has_poured and self.still_s >= ph.hold_end_s - 1e-9

    def truth(self) -> GroundTruth:
        return GroundTruth(
            t=self.t,
            theta=self.theta,
            omega=self.omega,
            omega_cmd=self.omega_cmd,
            source_ml=self.source / ML,
            target_ml=self.target_vol / ML,
            in_flight_ml=self.in_flight / ML,
            spilled_ml=sum(self.spilled.values()) / ML,
            added_ml=self.added / ML,
            outflow_ml_s=self.outflow / ML,
            inflow_ml_s=self.inflow / ML,
            head_mm=self.head * 1e3,
            slosh_mm=self.slosh * 1e3,
            contact=int(self.contact),
            spilled_by_cause={c: v / ML for c, v in self.spilled.items()},
        )

    def kinematics(self) -> np.ndarray:
        """6-D gripper velocity in the base frame and the tilt: the motion that happened over the last
        step. The roll axis is the camera's optical axis (z, towards the camera); tilting towards the
        target is a negative wz."""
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


def segments_meet_box(u: np.ndarray, v: np.ndarray, half_width: float, height: float) -> np.ndarray:
    """Liang-Barsky: which segments (endpoints u[:, 0..1], v[:, 0..1]) meet the box |u| <= half_width,
    0 <= v <= height."""
    u0, v0 = u[:, 0], v[:, 0]
    du, dv = u[:, 1] - u0, v[:, 1] - v0
    p = np.stack([-du, du, -dv, dv], 1)
    q = np.stack([u0 + half_width, half_width - u0, v0, height - v0], 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = q / p
    t_in = np.max(np.where(p < 0, ratio, 0.0), axis=1)
    t_out = np.min(np.where(p > 0, ratio, 1.0), axis=1)
    parallel_outside = ((p == 0) & (q < 0)).any(axis=1)
    return (t_in <= t_out) & ~parallel_outside
