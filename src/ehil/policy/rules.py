"""The rules of the fill-paced EHIL (``ehil.policy.controller.FillPacedController``): what it does
before Algorithm 2 at each 25 Hz step, one small object each, run in the order its method's config
lists them (``conf/method/<name>.yaml``, ``rules:``).

None of them is the paper's. Issue 12's diagnosis found that F1 and F2 see "slowing down" late in
the closed loop (they learned it from frames of an operator already slowing down, which the robot
shows only after they fire) and read a target that is not empty at the start as a finished pour.
A fill network reads the target's fill V / V_all from its view; these rules pour by that reading.

Each rule's settings are typed fields, checked when it is built (a bad one raises ``ValueError``
naming the rule and the field). A rule reads and changes one ``Step`` (the decision in the making)
and reads what the controller remembers of the pour (``Pour``); it never reads the world.

    rules = build_rules({"fill_stop": {"frames": 2}, "slowing_onset": {"frames": 12, "omega": -0.0515}})
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from typing import ClassVar

import numpy as np

from ehil.policy.constraints import SafetyLimits, clamp
from ehil.policy.transition import sanitize_probabilities
from ehil.vocabulary import N_PHASES


@dataclass
class Pour:
    """What the controller remembers of one task (reset with it)."""

    readings: list = field(default_factory=list)  # the usable fill readings while pouring
    band: list = field(default_factory=list)  # (step, reading) of the readings within the reckoned stop's band
    fill_run: int = 0  # consecutive frames read at or above the stop (the fill stop's count)
    slowing_steps: int = 0  # steps decided in slowing down (the onset's count)
    top_phase: int = -1  # the phase whose highest demonstrated tilt the cup is held at (tilt_on)
    top_steps: int = 0  # steps held there (tilt_on's count)


@dataclass
class Step:
    """One decision in the making: what the rules may read and change before Algorithm 2."""

    step: int  # this decision's step number
    fill: float  # the fill network's reading V / V_all (NaN: none usable)
    phase: int  # c(t-1); a stop moves it to slowing down (2), and B(.) starts from there
    phase_probs: object  # F1's output as B(.) will see it
    state_probs: object  # F2's output as B(.) will see it
    omega_model: float  # F3's omega' as M(.) will see it
    raw_omega: float  # F3's omega', as F3 said it
    theta: float  # the tilt now
    stop_fill: float  # the fill to stop at for this task's goal
    overshoot: float  # what arrived after the demonstrators began to slow down
    n: int  # N
    limits: SafetyLimits
    dt: float
    rules: list = field(default_factory=list)  # why, in words
    rate: float | None = None  # the fill's rate per step along the band's line (reckoned_stop)
    fill_now: float | None = None  # the fill: reckoned above the band, read below (reckoned_stop)
    free_tilt_back: bool = False  # slowing down and leaving may tilt back below the phase's range (tilt_back)
    tilt_top: float | None = None  # approaching or pouring may tilt up to this, above the phase's range (tilt_on)

    @property
    def pouring_read(self) -> bool:
        """Pouring, with a usable reading."""
        return self.phase == 1 and math.isfinite(self.fill)

    @property
    def before_stop_read(self) -> bool:
        """Approaching or pouring, with a usable reading."""
        return self.phase in (0, 1) and math.isfinite(self.fill)


def fill_state(fill: float, n: int) -> int:
    """The pouring state of a fill reading: s = 1 + floor(fill N), below N (the stop decides N)."""
    return int(min(1 + math.floor(clamp(fill, 0.0, 1.0) * n), n - 1))


def _fraction(rule: str, name: str, v, low: float = 0.0, high: float = 1.0, open_low: bool = False,
              open_high: bool = True) -> float:
    v = float(v)
    ok = (low < v if open_low else low <= v) and (v < high if open_high else v <= high)
    if not ok:
        raise ValueError(f"rule {rule}: {name} = {v} must lie in {'(' if open_low else '['}{low}, {high}"
                         f"{')' if open_high else ']'}")
    return v


def _frames(rule: str, name: str, v, least: int = 1) -> int:
    if isinstance(v, bool) or int(v) != v or int(v) < least:
        raise ValueError(f"rule {rule}: {name} = {v!r} must be a whole number of frames >= {least}")
    return int(v)


def _band(rule: str, band) -> tuple[float, float]:
    lo, hi = (float(x) for x in band)
    if not 0.0 <= lo < hi <= 1.0:
        raise ValueError(f"rule {rule}: band = {list(band)} must be fractions 0 <= low < high <= 1")
    return lo, hi


class Rule:
    """A rule: typed settings (a dataclass's fields) and what it does to a step."""

    name: ClassVar[str]

    def apply(self, step: Step, pour: Pour) -> None:
        raise NotImplementedError

    def settings(self) -> dict:
        """Its settings, as its config writes them."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}


@dataclass(frozen=True)
class ReckonedStop(Rule):
    """Above the band, stop once the fill reckoned along the band's readings reaches the stop: the
    fill network compresses the level near the brim (the round-1 network's rollouts of the training
    scenes: bias +0.010 to +0.016 up to 0.9 full, -0.009 at 0.9-0.95, -0.086 above), and the last
    second of a pour keeps its rate. ``frames``: the readings a line goes through (25: 1 s at 25 Hz);
    ``band``: where the reading is trusted (from 0.3 the stream has arrived)."""

    name: ClassVar[str] = "reckoned_stop"
    frames: int = 25
    band: tuple = (0.3, 0.9)

    def __post_init__(self):
        object.__setattr__(self, "frames", _frames(self.name, "frames", self.frames, least=2))
        object.__setattr__(self, "band", _band(self.name, self.band))

    def apply(self, step, pour):
        if not step.pouring_read:
            return
        f, (lo, hi), k = step.fill, self.band, self.frames
        if lo <= f <= hi:
            pour.band.append((step.step, f))
        reckoned = None
        if f >= lo and len(pour.band) >= k:
            x, y = np.asarray(pour.band[-k:], dtype=np.float64).T
            rate, at = np.polyfit(x - x[-1], y, 1)
            if rate > 0.0:
                step.rate = float(rate)
                reckoned = float(at + rate * (step.step - x[-1])) if f > hi else None
        step.fill_now = f if reckoned is None else reckoned
        if reckoned is not None and reckoned >= step.stop_fill:
            step.phase = 2  # B(.) starts from slowing down, as the fill stop's
            step.rules.append(f"reckoned: the fill at the band's rate {reckoned:.3f} >= {step.stop_fill:.3f} (read "
                              f"{f:.3f}): pouring -> slowing down")


@dataclass(frozen=True)
class LeadStop(Rule):
    """Stop once the fill and what the band's rate brings in ``lead_s`` more reach the
    demonstrators' final fill (the stop plus their overshoot): a faster stream than theirs stops
    earlier by what it brings more (Table IV's C7 filled at twice their rate). ``lead_s``: what
    arrived after the demonstrators began to slow down over their rate then (the 249 training
    episodes' labels: median 0.28 s). Needs reckoned_stop before it (the band's rate)."""

    name: ClassVar[str] = "lead_stop"
    lead_s: float = 0.28

    def __post_init__(self):
        v = float(self.lead_s)
        if not 0.0 < v <= 5.0:
            raise ValueError(f"rule {self.name}: lead_s = {v} must lie in (0, 5] seconds")
        object.__setattr__(self, "lead_s", v)

    def apply(self, step, pour):
        if not step.pouring_read or step.rate is None:
            return
        to_come = step.rate * self.lead_s / step.dt  # what arrives in lead_s at the band's rate
        final = step.stop_fill + step.overshoot
        if step.fill_now + to_come >= final:
            step.phase = 2  # as the fill stop's
            step.rules.append(f"lead: the fill {step.fill_now:.3f} and {to_come:.3f} to come in {self.lead_s:g} s at "
                              f"the band's rate >= {final:.3f}: pouring -> slowing down")


@dataclass(frozen=True)
class StallStop(Rule):
    """Stop once the fill read stops rising: the target overflows (or the stream misses it)
    whatever the reading's bias. ``frames``: two means of this many readings (12: 0.48 s);
    ``rise``: less than this between them is a stall (a quarter of the slowest rise over 12 frames
    of any training demonstration above half full, 0.042); ``above``: only at a reading this full
    (both rounds' rollouts read a target at least 95 % full no lower than 0.84); ``after``: once the
    reading has risen this much in the pour (the stream has arrived; Table IV's C1)."""

    name: ClassVar[str] = "stall_stop"
    frames: int = 12
    rise: float = 0.01
    above: float = 0.5
    after: float = 0.05

    def __post_init__(self):
        object.__setattr__(self, "frames", _frames(self.name, "frames", self.frames))
        object.__setattr__(self, "rise", _fraction(self.name, "rise", self.rise, open_low=True))
        object.__setattr__(self, "above", _fraction(self.name, "above", self.above))
        object.__setattr__(self, "after", _fraction(self.name, "after", self.after))

    def apply(self, step, pour):
        if not step.pouring_read:
            return
        k, r = self.frames, pour.readings
        if len(r) <= 2 * k or r[-1] < self.above:
            return
        last, before, first = np.mean(r[-k:]), np.mean(r[-2 * k:-k]), np.mean(r[:k])
        if last - first >= self.after and last - before < self.rise:
            step.phase = 2  # B(.) starts from slowing down, as the fill stop's
            step.rules.append(f"stall: the fill read rose {last - before:+.3f} < {self.rise} over {k} frames: "
                              f"pouring -> slowing down")


@dataclass(frozen=True)
class HoldBackF1(Rule):
    """Before the stop, F1 may not move on to slowing down or leaving while the fill is read below
    the stop less ``margin``: its probabilities of those are set to 0 before B(.). F1 slowed down
    early on seen scenes (underfills) and read a target not empty at the start as a finished pour.
    ``margin``: a fraction of the capacity (0: only the fill ends pouring)."""

    name: ClassVar[str] = "hold_back_f1"
    margin: float = 0.05

    def __post_init__(self):
        object.__setattr__(self, "margin", _fraction(self.name, "margin", self.margin))

    def apply(self, step, pour):
        if not step.before_stop_read:
            return
        p = sanitize_probabilities(step.phase_probs)
        if p is not None and len(p) == N_PHASES and step.fill < step.stop_fill - self.margin:
            p[2:] = 0.0
            step.phase_probs = p
            step.rules.append(f"fill {step.fill:.3f} < {step.stop_fill - self.margin:.3f}: "
                              f"F1's slowing down and leaving held back")


@dataclass(frozen=True)
class StateFromFill(Rule):
    """Before the stop, the state B(.) sees is the fill's, s = 1 + floor(fill N) below N, one-hot
    (F2 read a target not empty at the start as full: Table IV's C1, C3). B(.) still never goes
    back, and a goal below full is reached as the paper's EHIL reaches it."""

    name: ClassVar[str] = "state_from_fill"

    def apply(self, step, pour):
        if not step.before_stop_read:
            return
        s = fill_state(step.fill, step.n)
        step.state_probs = np.eye(step.n + 2)[s]
        step.rules.append(f"state read from the fill: s = {s}")


@dataclass(frozen=True)
class ThinStream(Rule):
    """While pouring with the reading within ``band`` and the cup tilted below ``below``, a reading
    that rose less than ``rise`` over ``frames`` readings (a thinner stream than any
    demonstration's there) sets F3's omega' to M(.)'s upper bound for the fill's state: the cup
    tilts on. The 249 training demonstrations pouring 30-90 % full rose at least 0.040 in 12 frames
    with the cup tilted at least 0.787 rad (into a half-full target F3 asked to tilt back: C1)."""

    name: ClassVar[str] = "thin_stream"
    frames: int = 12
    rise: float = 0.040
    below: float = 0.787
    band: tuple = (0.3, 0.9)

    def __post_init__(self):
        object.__setattr__(self, "frames", _frames(self.name, "frames", self.frames))
        object.__setattr__(self, "rise", _fraction(self.name, "rise", self.rise, open_low=True))
        if not 0.0 < float(self.below) <= math.pi / 2:
            raise ValueError(f"rule {self.name}: below = {self.below} must be a tilt in (0, pi/2] rad")
        object.__setattr__(self, "below", float(self.below))
        object.__setattr__(self, "band", _band(self.name, self.band))

    def apply(self, step, pour):
        if not step.pouring_read:
            return
        k, r, (lo, hi) = self.frames, pour.readings, self.band
        if len(r) <= k or not lo <= r[-1] <= hi or step.theta >= self.below or not r[-1] - r[-1 - k] < self.rise:
            return
        s = fill_state(step.fill, step.n)
        step.omega_model = step.limits.omega_range(s)[1]
        step.rules.append(f"thin stream: the fill read rose {r[-1] - r[-1 - k]:+.3f} < {self.rise} over {k} "
                          f"frames at tilt {step.theta:.3f} < {self.below} rad: omega' = M(.)'s upper bound "
                          f"{step.omega_model:.4f} of s = {s}")


@dataclass(frozen=True)
class FastStream(Rule):
    """While pouring with the reading at least ``above``, a fill rising faster than ``rate`` (a
    fraction of the capacity a second, at the band's rate: reckoned_stop's) sets F3's omega' to
    M(.)'s lower bound for the fill's state: the cup tilts on as slowly as any demonstrator poured,
    and the stream thins as the source drains. What still arrives after the stop grows faster than
    the stream (rule_ablation's design trials: as rate^1.2 to 1.4), and the target's window does
    not; on those trials the pours that reached the stop filling at most 0.11 of the capacity a
    second overflowed 1 time in 64, the faster ones 22 times in 96. ``rate``: 0.08 and 0.10 were
    tried there, 0.08 poured most (docs/fill_controller.md); ``above``: from where the band has its
    25 readings. The mirror of thin_stream."""

    name: ClassVar[str] = "fast_stream"
    rate: float = 0.08
    above: float = 0.6

    def __post_init__(self):
        if not 0.0 < float(self.rate) <= 5.0:
            raise ValueError(f"rule {self.name}: rate = {self.rate} must be a fill rate in (0, 5] of the capacity a second")
        object.__setattr__(self, "rate", float(self.rate))
        object.__setattr__(self, "above", _fraction(self.name, "above", self.above))

    def apply(self, step, pour):
        if not step.pouring_read or step.rate is None or step.fill < self.above:
            return
        per_s = step.rate / step.dt
        if per_s <= self.rate:
            return
        s = fill_state(step.fill, step.n)
        step.omega_model = step.limits.omega_range(s)[0]
        step.rules.append(f"fast stream: the fill rises {per_s:.3f} > {self.rate:g} of the capacity a second at "
                          f"{step.fill:.3f} read: omega' = M(.)'s lower bound {step.omega_model:.4f} of s = {s}")


@dataclass(frozen=True)
class FillStop(Rule):
    """While pouring, the target read at least as full as the stop on ``frames`` consecutive frames
    moves the phase to slowing down (s = N, omega = M(F3, N), as when F1 says so). The stop is the
    fill at which the demonstrators began to slow down (``demonstrators.retreat_fill``), or a goal
    below full less their overshoot."""

    name: ClassVar[str] = "fill_stop"
    frames: int = 2

    def __post_init__(self):
        object.__setattr__(self, "frames", _frames(self.name, "frames", self.frames))

    def apply(self, step, pour):
        f = step.fill
        pour.fill_run = pour.fill_run + 1 if math.isfinite(f) and f >= step.stop_fill else 0
        if step.phase == 1 and pour.fill_run >= self.frames:
            step.phase = 2  # B(.) starts from slowing down; F1 may still move on to leaving
            step.rules.append(f"fill {f:.3f} >= {step.stop_fill:.3f} on {pour.fill_run} frames: "
                              f"pouring -> slowing down")


@dataclass(frozen=True)
class SlowingOnset(Rule):
    """For ``frames`` steps after slowing down began, the cup tilts back at least at ``omega``
    (F3's omega' is capped there): when a fill rule stops the pour, F3 still sees a pouring frame
    and asks to tilt on, and M(.) made that state N's slowest tilt back while the stream ran on
    (C3). ``omega``: the slowest of the 249 training demonstrators' mean omega over their first 12
    frames of slowing down (-0.0515 rad/s)."""

    name: ClassVar[str] = "slowing_onset"
    frames: int = 12
    omega: float = -0.0515

    def __post_init__(self):
        object.__setattr__(self, "frames", _frames(self.name, "frames", self.frames))
        if not -5.0 <= float(self.omega) < 0.0:
            raise ValueError(f"rule {self.name}: omega = {self.omega} must be a tilt back in [-5, 0) rad/s")
        object.__setattr__(self, "omega", float(self.omega))

    def apply(self, step, pour):
        if step.phase == 2 and 1 <= pour.slowing_steps <= self.frames and step.omega_model > self.omega:
            step.omega_model = self.omega  # (a NaN F3 is left to Algorithm 2's slowest omega)
            step.rules.append(f"slowing down's onset (step {pour.slowing_steps} of {self.frames}): F3's "
                              f"{step.raw_omega:+.4f} -> {self.omega:+.4f} rad/s")


@dataclass(frozen=True)
class TiltBack(Rule):
    """Slowing down and leaving may tilt the cup back below the phase's demonstrated tilts, down to
    upright: every demonstration slowed down with its cup tilted at least 1.089 rad, and a fuller
    source than theirs still pours below that (Table IV's C4: 2.6 to 19.4 ml over)."""

    name: ClassVar[str] = "tilt_back"

    def apply(self, step, pour):
        step.free_tilt_back = True


@dataclass(frozen=True)
class TiltOn(Rule):
    """Approaching or pouring, once the cup has been held at the phase's highest demonstrated tilt
    for ``frames`` steps, it may tilt on: approaching up to the pouring phase's highest demonstrated
    tilt, pouring up to the wrist's limit. M(.) bounds each phase by the tilts the demonstrators
    reached in it (approaching 1.205 rad, pouring 1.440), but a source holding less drink than
    theirs pours only further over, and gives less at each tilt: on drawn scenes whose source's
    critical angle lies above approaching's bound the cup is held there, no drink leaves it, and the
    pour never starts; where too little is left above pouring's bound the stream dies out before
    the target is full. ``frames``: how long the cup stays at a bound first (a stream arriving there
    is seen by F1 before the cup tilts on). The mirror of tilt_back."""

    name: ClassVar[str] = "tilt_on"
    frames: int = 12

    def __post_init__(self):
        object.__setattr__(self, "frames", _frames(self.name, "frames", self.frames))

    def apply(self, step, pour):
        if step.phase not in (0, 1):
            return
        top = step.limits.theta_bounds[int(step.phase)][1]
        if step.theta < top - 1e-9 or pour.top_phase != step.phase:
            pour.top_phase, pour.top_steps = step.phase, 0
        if step.theta < top - 1e-9:
            return
        pour.top_steps += 1
        if pour.top_steps >= self.frames:
            above = step.limits.theta_bounds[1][1] if step.phase == 0 else step.limits.theta_max
            step.tilt_top = max(top, above)
            step.rules.append(f"{pour.top_steps} steps at phase {step.phase}'s highest tilt {top:.3f} rad: it may "
                              f"tilt on up to {step.tilt_top:.3f} rad")


RULES: dict[str, type[Rule]] = {r.name: r for r in (ReckonedStop, LeadStop, StallStop, HoldBackF1, StateFromFill,
                                                    ThinStream, FastStream, FillStop, SlowingOnset, TiltBack,
                                                    TiltOn)}


# A rule -> the rule that must run before it, and why: build_rules refuses a list without it, and a
# rule left out takes those that need it along (ehil.evaluation.rule_ablation).
NEEDS: dict[str, tuple[str, str]] = {"lead_stop": ("reckoned_stop", "the band's rate"),
                                     "fast_stream": ("reckoned_stop", "the band's rate")}


def build_rules(config) -> tuple[Rule, ...]:
    """The rules of a method's config (``rules:``, name -> settings, in the order they run). An
    unknown rule or setting, or a rule that needs another before it, raises ``ValueError`` naming it."""
    if config is None or not hasattr(config, "items"):
        raise ValueError(f"rules: expected a mapping of rule name -> settings, got {config!r}")
    rules = []
    for name, settings in config.items():
        if name not in RULES:
            raise ValueError(f"rules.{name}: no such rule; known: {sorted(RULES)}")
        cls = RULES[name]
        settings = dict(settings or {})
        unknown = sorted(set(settings) - {f.name for f in fields(cls)})
        if unknown:
            raise ValueError(f"rules.{name}: unknown settings {unknown}; it has {[f.name for f in fields(cls)]}")
        rules.append(cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in settings.items()}))
    names = [r.name for r in rules]
    for rule, (needed, why) in NEEDS.items():
        if rule in names and (needed not in names or names.index(needed) > names.index(rule)):
            raise ValueError(f"rules.{rule} needs rules.{needed} before it ({why})")
    return tuple(rules)


def rules_config(rules) -> dict:
    """The config of rules (``build_rules``'s inverse): name -> settings, in order."""
    return {r.name: r.settings() for r in rules}
