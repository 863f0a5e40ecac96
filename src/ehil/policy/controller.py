"""Algorithm 2 of the paper: the EHIL controller's decision at each 25 Hz step, from the
outputs of F1, F2 and F3 (the runtime computes them from camera frames), and the BC
baseline behind the same interface.

Every decision records why: which rule of Algorithm 2 set omega, whether B(.) accepted
a transition, and which constraint M(.) clamped what.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ehil.policy.constraints import SafetyLimits, clamp, nearest_to_zero
from ehil.policy.transition import desired_states, determine, goal_state, sanitize_probabilities
from ehil.vocabulary import FPS, N_PHASES


@dataclass
class Decision:
    step: int
    t: float
    omega: float  # commanded angular velocity (rad/s), within its state's range
    theta: float  # commanded tilt (rad), within its phase's range
    phase: int | None  # c(t) (None for BC, which has no phases)
    state: int | None  # s(t)
    omega_model: float  # F3's (or BC's implied) output before M(.)
    phase_probs: list | None = None
    state_probs: list | None = None
    phase_candidate: int | None = None  # c'(t)
    state_candidate: int | None = None  # s'(t)
    theta_model: float | None = None  # BC's output before M(.)
    rules: list = field(default_factory=list)  # why, in words
    held: bool = False  # a bad frame or model output: the robot held still
    fill: float | None = None  # the fill network's reading V / V_all (methods with one, e.g. ehil_fill_stop)


class EhilController:
    """Algorithm 2. ``decide(P_phase, P_state, omega')`` -> Decision; ``reset`` before each task."""

    method = "ehil"

    def __init__(self, limits: SafetyLimits, lam: float, fps: int = FPS, s_goal: int | None = None):
        self.limits = limits
        self.n = limits.n_states
        self.default_lam = float(lam)
        self.dt = 1.0 / fps
        self.default_goal = self.n if s_goal is None else int(s_goal)
        self.reset()

    def reset(self, theta0: float = 0.0, s_goal: int | None = None, goal_ml: float | None = None,
              capacity_ml: float | None = None, lam: float | None = None) -> None:
        """A new task from tilt ``theta0``; the goal as s_goal, or as a volume of a container;
        neither: the controller's default goal (N, fill up, unless the constructor said otherwise).
        ``lam``: B(.)'s lambda for this task; None: the constructor's (a task never inherits the last one's)."""
        self.lam = self.default_lam if lam is None else float(lam)
        if goal_ml is not None:
            if capacity_ml is None:
                raise ValueError("a goal volume needs the container's capacity")
            s_goal = goal_state(goal_ml, capacity_ml, self.n)
        s_goal = self.default_goal if s_goal is None else int(s_goal)
        if not 1 <= s_goal <= self.n:
            raise ValueError(f"s_goal = {s_goal} must lie in [1, N] = [1, {self.n}]")
        self.s_goal = s_goal
        # The task's desired logical graph; a goal below N edits out the last pouring states
        # (ehil.explain's graph editing is this same call).
        self.desired = desired_states(self.n, 1, self.s_goal)
        self.phase, self.state = 0, 0
        self.theta = clamp(float(theta0), 0.0, self.limits.theta_max)
        self.omega = 0.0
        self.step_count = 0

    def _advance(self) -> tuple[int, float]:
        self.step_count += 1
        return self.step_count, self.step_count * self.dt

    def hold(self, reason: str) -> Decision:
        """A safe hold (a bad frame): phase and state kept, the robot stands still (omega = 0,
        theta unchanged). Standing still is the one command exempt from the state's omega range."""
        step, t = self._advance()
        self.omega = 0.0
        return Decision(step, t, 0.0, self.theta, self.phase, self.state, float("nan"), rules=[f"hold: {reason}"],
                        held=True)

    def _move(self, omega: float, rules: list) -> float:
        lo, hi = self.limits.theta_range(self.phase, self.theta)
        want = self.theta + omega * self.dt
        theta = clamp(want, lo, hi)
        if theta != want:
            rules.append(f"theta clamped to [{lo:.3f}, {hi:.3f}] rad of phase {self.phase}")
        self.theta = theta
        return theta

    def decide(self, phase_probs, state_probs, omega_model: float) -> Decision:
        rules: list[str] = []
        step, t = self._advance()
        n = self.n
        # Phase: c = B(F1(o_t)).
        pt = determine(phase_probs, self.phase, self.lam, n_classes=N_PHASES)
        if not pt.valid:
            rules.append("F1 output unusable: phase kept")
        elif pt.accepted:
            rules.append(f"phase {self.phase}->{pt.value}: P lead {pt.lead:.2f} >= lambda {self.lam}")
        elif pt.candidate != self.phase:
            rules.append(f"phase {pt.candidate} not accepted: P lead {pt.lead:.2f} < lambda {self.lam}")
        self.phase = pt.value
        st = None
        omega_model = float(omega_model) if omega_model is not None else float("nan")
        lim = self.limits
        if self.phase == 0:
            self.state = 0
            target, clamp_state = lim.omega_approach, 0
            rules.append("approaching: omega = omega_0")
        elif self.phase == 3:
            self.state = n + 1
            target, clamp_state = lim.omega_leave, n + 1
            rules.append("leaving: omega = omega_{N+1}")
        else:
            # State: s = B(F2(o_t)) over s(t-1)..N.
            start = max(self.state, 1)
            st = determine(state_probs, start, self.lam, last=n, n_classes=n + 2)
            if not st.valid:
                rules.append("F2 output unusable: state kept")
            elif st.accepted:
                rules.append(f"state {start}->{st.value}: P lead {st.lead:.2f} >= lambda {self.lam}")
            s = st.value
            if self.phase == 2 and s < n:
                rules.append(f"slowing down is state N = {n}: state {s}->{n}")
                s = n
            if s < n and s in self.desired:  # s < s_goal
                clamp_state = s
                rules.append(f"pouring: omega = M(F3, s={s})")
            else:
                if s < n:
                    rules.append(f"s={s} >= s_goal={self.s_goal}: states {s}..{n - 1} skipped, s -> N")
                s = clamp_state = n
                rules.append(f"omega = M(F3, N={n})")
            self.state = s
            target = omega_model
            if not math.isfinite(omega_model):
                lo, hi = lim.omega_range(clamp_state)
                target = nearest_to_zero(lo, hi)
                rules.append("F3 output not finite: slowest omega the state allows")
        lo, hi = lim.omega_range(clamp_state)
        smooth = lim.smooth(self.omega, target, self.dt)
        if smooth != target:
            rules.append(f"omega' smoothed to {smooth:+.4f} (alpha_max {lim.alpha_max:.2f} rad/s^2)")
        omega = clamp(smooth, lo, hi)
        if omega != smooth:
            rules.append(f"omega clamped to [{lo:.4f}, {hi:.4f}] of state {clamp_state}")
        theta = self._move(omega, rules)
        self.omega = omega
        return Decision(step, t, float(omega), float(theta), self.phase, self.state, omega_model,
                        phase_probs=_as_list(phase_probs), state_probs=_as_list(state_probs),
                        phase_candidate=pt.candidate, state_candidate=None if st is None else st.candidate,
                        rules=rules)


class BcController:
    """The behaviour-cloning baseline, end to end: BC(o_t) is the tilt the operator would have
    ``horizon_s`` from now; the robot heads there, omega = (BC(o_t) - theta) / horizon_s
    (horizon 0: straight there in one step). Held only to the robot's absolute limits (the
    demonstrations' overall omega range, theta in [0, theta_max]), not to EHIL's per-state or
    per-phase constraints, which BC has no notion of."""

    method = "bc"

    def __init__(self, limits: SafetyLimits, fps: int = FPS, horizon_s: float = 0.0):
        self.limits = limits
        self.dt = 1.0 / fps
        self.horizon_s = max(float(horizon_s), self.dt)
        lows, highs = zip(*limits.omega_bounds.values())
        self.omega_range = (min(lows), max(highs))
        self.reset()

    def reset(self, theta0: float = 0.0, **_ignored) -> None:
        """BC has no goal input and no lambda: a goal volume, s_goal or lambda is ignored (its pours always fill up)."""
        self.theta = clamp(float(theta0), 0.0, self.limits.theta_max)
        self.step_count = 0
        self.phase = self.state = None

    def hold(self, reason: str) -> Decision:
        self.step_count += 1
        return Decision(self.step_count, self.step_count * self.dt, 0.0, self.theta, None, None, float("nan"),
                        rules=[f"hold: {reason}"], held=True)

    def decide(self, theta_model: float) -> Decision:
        self.step_count += 1
        rules = []
        theta_model = float(theta_model)
        if not math.isfinite(theta_model):
            return self._held_after(rules, theta_model)
        want = clamp(theta_model, 0.0, self.limits.theta_max)
        omega_model = (want - self.theta) / self.horizon_s
        omega = clamp(omega_model, *self.omega_range)
        if omega != omega_model:
            rules.append(f"omega clamped to the demonstrations' range [{self.omega_range[0]:.3f}, "
                         f"{self.omega_range[1]:.3f}]")
        self.theta = clamp(self.theta + omega * self.dt, 0.0, self.limits.theta_max)
        rules.insert(0, "theta = BC(o_t)")
        return Decision(self.step_count, self.step_count * self.dt, float(omega), float(self.theta), None, None,
                        float(omega_model), theta_model=theta_model, rules=rules)

    def _held_after(self, rules, theta_model) -> Decision:
        return Decision(self.step_count, self.step_count * self.dt, 0.0, self.theta, None, None, float("nan"),
                        theta_model=theta_model, rules=["BC output not finite: hold"], held=True)


def _as_list(p):
    if p is None:
        return None
    return [float(x) for x in np.asarray(p, dtype=np.float64).ravel()]


class FillStopController(EhilController):
    """Algorithm 2 with one more way into "slowing down": while pouring, when the fill network reads
    the target at least ``stop_fill`` full on ``frames`` consecutive frames, the phase becomes
    slowing down (so s = N and omega = M(F3, N), as Algorithm 2 does when F1 says so). Not the
    paper's: issue 12's diagnosis found F1 and F2 see "slowing down" 0.7 s late in the closed loop,
    because the demonstrations' slowing-down frames show the operator already slowing, which the
    robot only shows after they fire. The fill is what the operator slowed down for.

    ``stop_fill`` for a full pour is ``retreat_fill``, the fill at which the demonstrators began to
    slow down; for a goal below full (a volume, or s_goal < N) it is the goal's fill less
    ``overshoot``, what arrived in the demonstrations after they began to slow down."""

    method = "ehil_fill_stop"

    def __init__(self, limits: SafetyLimits, lam: float, fps: int = FPS, s_goal: int | None = None,
                 retreat_fill: float = 0.93, overshoot: float = 0.03, frames: int = 2):
        if not 0.0 < retreat_fill <= 1.0 or not 0.0 <= overshoot < retreat_fill:
            raise ValueError(f"retreat_fill {retreat_fill} must lie in (0, 1] and overshoot {overshoot} in "
                             f"[0, retreat_fill)")
        if int(frames) < 1:
            raise ValueError(f"frames = {frames}: the fill must be read on at least one frame")
        self.retreat_fill, self.overshoot, self.frames = float(retreat_fill), float(overshoot), int(frames)
        super().__init__(limits, lam, fps, s_goal)

    def reset(self, theta0: float = 0.0, s_goal: int | None = None, goal_ml: float | None = None,
              capacity_ml: float | None = None, lam: float | None = None) -> None:
        super().reset(theta0, s_goal=s_goal, goal_ml=goal_ml, capacity_ml=capacity_ml, lam=lam)
        goal = goal_ml / capacity_ml if goal_ml is not None else self.s_goal / self.n
        self.stop_fill = self.retreat_fill if goal >= 1.0 else max(goal - self.overshoot, 0.0)
        self.fill_run = 0

    def decide(self, phase_probs, state_probs, omega_model: float, fill: float | None = None) -> Decision:
        fill = float("nan") if fill is None else float(fill)
        self.fill_run = self.fill_run + 1 if math.isfinite(fill) and fill >= self.stop_fill else 0
        why = None
        if self.phase == 1 and self.fill_run >= self.frames:
            self.phase = 2  # B(.) below starts from slowing down; F1 may still move on to leaving
            why = (f"fill {fill:.3f} >= {self.stop_fill:.3f} on {self.fill_run} frames: pouring -> slowing down")
        d = super().decide(phase_probs, state_probs, omega_model)
        d.fill = fill
        if why:
            d.rules.insert(0, why)
        return d


class FillPacedController(FillStopController):
    """``FillStopController`` whose pouring is paced by the fill reading, not by F2's state or
    F1's early "slowing down". Before the stop (phase approaching or pouring, the reading usable):
    - the state B(.) sees is the fill's, s = 1 + floor(fill N), below N (the stop decides N), one-hot,
      so B(.) still never goes backwards and a goal below full is reached as the paper's EHIL reaches
      it (s >= s_goal: omega = M(F3, N));
    - F1 cannot move on to slowing down or leaving while the reading is below
      ``stop_fill - margin``: its probabilities of those are set to 0 before B(.).
    With ``stall_frames`` > 0, one more way into slowing down (the stall stop): while pouring, once
    the reading has risen by ``stall_after`` in this pour and is at least ``stall_above``, a mean of
    the last ``stall_frames`` readings less than ``stall_rise`` above the mean of the
    ``stall_frames`` before says the level stopped rising: the target is overflowing (or the
    stream misses it), and the phase becomes slowing down.
    With ``reckon_frames`` > 0, one more (the reckoned stop): while pouring, the readings within
    ``reckon_band`` (where the fill network reads the level without compressing it) give the fill's
    rate, a straight line through the last ``reckon_frames`` of them; once the reading is above the
    band, the fill reckoned along that line from the band's readings, not the reading itself,
    is what reaches ``stop_fill``. A constant-rate (dead-reckoning) estimate of what the reading no
    longer shows: the robot's stream changes little over the last second of a pour.
    With ``free_tilt_back``, slowing down and leaving may tilt the cup back below the phase's
    demonstrated range (``_move``).
    With ``onset_frames`` > 0, the ``onset_frames`` steps after the one slowing down began on tilt
    back at least at ``onset_omega`` (F3's omega is capped there before M(.)): a stop the fill decided comes while F3
    still sees a pouring frame and asks to tilt on, which M(.) turned into state N's slowest tilt
    back, while the stream ran on; ``onset_omega`` is the slowest of the demonstrators' mean tilt
    back over their first ``onset_frames`` frames of slowing down.
    With ``thin_frames`` > 0, while pouring with the reading within ``reckon_band`` and the cup
    tilted less than ``thin_below``, a reading that rose less than ``thin_rise`` over the last
    ``thin_frames`` readings (a thinner stream than any demonstration's there) sets F3's omega to
    the upper bound of M(.) for the fill's state: the cup tilts on, at a demonstrated speed, until
    the stream is one the demonstrations poured.
    With ``lead_s`` > 0 and ``reckon_frames`` > 0, one more (the lead stop): while pouring, the fill
    (reckoned above the band, read within it) plus what the band's rate brings in ``lead_s`` more,
    the drink still to arrive after the stop, is what reaches the demonstrators' final fill,
    ``stop_fill + overshoot``. At the demonstrators' own rate it stops where the fill stop does
    (``lead_s`` is what arrived after they began to slow down over their rate then); a faster
    stream stops earlier by what it brings more.
    Not the paper's: issue 12's diagnosis found F1 and F2 read a target that is not empty at the
    start as full (the demonstrations show drink in the target only at their end), so the robot
    never poured (Table IV, C1), and F1 slowed down early on seen scenes (underfills); and that
    the fill network reads a brim-full small bowl a few points low, so the fill stop can come after
    the brim. A frame the fill network cannot read leaves F1 and F2 as the paper's EHIL has them."""

    method = "ehil_fill_paced"

    def __init__(self, limits: SafetyLimits, lam: float, fps: int = FPS, s_goal: int | None = None,
                 retreat_fill: float = 0.93, overshoot: float = 0.03, frames: int = 2, margin: float = 0.05,
                 stall_frames: int = 0, stall_rise: float = 0.01, stall_after: float = 0.05,
                 stall_above: float = 0.5, reckon_frames: int = 0, reckon_band: tuple = (0.3, 0.9),
                 lead_s: float = 0.0, free_tilt_back: bool = False, onset_frames: int = 0,
                 onset_omega: float = -0.05, thin_frames: int = 0, thin_rise: float = 0.04,
                 thin_below: float = 0.8):
        if not 0.0 <= margin < 1.0:
            raise ValueError(f"margin {margin} must lie in [0, 1): a fraction of the capacity below the stop")
        fractions = 0.0 < stall_rise < 1.0 and 0.0 <= stall_after < 1.0 and 0.0 <= stall_above < 1.0
        if int(stall_frames) < 0 or not fractions:
            raise ValueError(f"stall_frames {stall_frames} must be >= 0 (0: no stall stop), and stall_rise "
                             f"{stall_rise}, stall_after {stall_after}, stall_above {stall_above} fractions of the "
                             f"capacity in [0, 1)")
        lo, hi = (float(x) for x in reckon_band)
        if int(reckon_frames) < 0 or (int(reckon_frames) and int(reckon_frames) < 2) or not 0.0 <= lo < hi <= 1.0:
            raise ValueError(f"reckon_frames {reckon_frames} must be 0 (no reckoned stop) or >= 2 (a line's "
                             f"readings), and reckon_band {tuple(reckon_band)} fractions 0 <= low < high <= 1")
        if not 0.0 <= float(lead_s) <= 5.0 or (float(lead_s) > 0.0 and not int(reckon_frames)):
            raise ValueError(f"lead_s {lead_s} must lie in [0, 5] seconds (0: no lead stop), and a lead stop needs "
                             f"reckon_frames (the band's rate)")
        if int(onset_frames) < 0 or not -5.0 <= float(onset_omega) < 0.0:
            raise ValueError(f"onset_frames {onset_frames} must be >= 0 (0: slowing down as M(.) has it) and "
                             f"onset_omega {onset_omega} a tilt back in [-5, 0) rad/s")
        if int(thin_frames) < 0 or not 0.0 < float(thin_rise) < 1.0 or not 0.0 < float(thin_below) <= math.pi / 2:
            raise ValueError(f"thin_frames {thin_frames} must be >= 0 (0: no thin-stream rule), thin_rise {thin_rise} "
                             f"a fraction of the capacity in (0, 1) and thin_below {thin_below} a tilt in (0, pi/2] rad")
        self.onset_frames, self.onset_omega = int(onset_frames), float(onset_omega)
        self.thin_frames, self.thin_rise, self.thin_below = int(thin_frames), float(thin_rise), float(thin_below)
        self.reckon_frames, self.reckon_band, self.lead_s = int(reckon_frames), (lo, hi), float(lead_s)
        self.free_tilt_back = bool(free_tilt_back)
        self.margin = float(margin)
        self.stall_frames, self.stall_rise = int(stall_frames), float(stall_rise)
        self.stall_after, self.stall_above = float(stall_after), float(stall_above)
        super().__init__(limits, lam, fps, s_goal, retreat_fill, overshoot, frames)

    def reset(self, theta0: float = 0.0, s_goal: int | None = None, goal_ml: float | None = None,
              capacity_ml: float | None = None, lam: float | None = None) -> None:
        super().reset(theta0, s_goal=s_goal, goal_ml=goal_ml, capacity_ml=capacity_ml, lam=lam)
        self.pour_readings: list[float] = []  # the usable readings while pouring, for the stall stop
        self.band_readings: list[tuple[int, float]] = []  # (step, reading) within reckon_band while pouring
        self.slowing_steps = 0  # steps decided in slowing down, for the onset

    def _move(self, omega: float, rules: list) -> float:
        """M(.)'s theta clamp, except that with ``free_tilt_back`` a cup tilting back (omega < 0)
        while slowing down or leaving is not held at the phase's lowest demonstrated tilt: it may
        go on down to upright. Below that tilt the demonstrators' cups had long stopped pouring;
        a fuller source than theirs (a target not empty at the start, a small target) still pours
        there, and M(.) kept it pouring until F1 said leaving (Table IV's C4: 2.6 to 19.4 ml over)."""
        lo, hi = self.limits.theta_range(self.phase, self.theta)
        if self.free_tilt_back and self.phase in (2, 3) and omega < 0.0 and self.theta + omega * self.dt < lo:
            theta = max(self.theta + omega * self.dt, 0.0)
            lowest = self.limits.theta_bounds[int(self.phase)][0]
            rules.append(f"tilting back below phase {self.phase}'s lowest tilt {lowest:.3f} rad: not held")
            self.theta = theta
            return theta
        return super()._move(omega, rules)

    def _stalled(self) -> bool:
        k, r = self.stall_frames, self.pour_readings
        if not k or len(r) <= 2 * k or r[-1] < self.stall_above:
            return False
        last, before, first = np.mean(r[-k:]), np.mean(r[-2 * k:-k]), np.mean(r[:k])
        return bool(last - first >= self.stall_after and last - before < self.stall_rise)

    def _thin(self) -> bool:
        k, r, (lo, hi) = self.thin_frames, self.pour_readings, self.reckon_band
        if not k or len(r) <= k or not lo <= r[-1] <= hi or self.theta >= self.thin_below:
            return False
        return bool(r[-1] - r[-1 - k] < self.thin_rise)

    def _reckoned(self, step: int, f: float) -> tuple[float | None, float | None]:
        """(the fill reckoned at ``step`` along the line through the last ``reckon_frames`` band
        readings once the reading ``f`` is above the band, else None; that line's rate per step,
        None with too few band readings or no rise)."""
        k, (lo, hi) = self.reckon_frames, self.reckon_band
        if not k:
            return None, None
        if lo <= f <= hi:
            self.band_readings.append((step, f))
        if f < lo or len(self.band_readings) < k or (f <= hi and not self.lead_s):  # no line needed in the band
            return None, None
        x, y = np.asarray(self.band_readings[-k:], dtype=np.float64).T
        rate, at = np.polyfit(x - x[-1], y, 1)
        if not rate > 0.0:
            return None, None
        return (float(at + rate * (step - x[-1])) if f > hi else None), float(rate)

    def decide(self, phase_probs, state_probs, omega_model: float, fill: float | None = None) -> Decision:
        f = float("nan") if fill is None else float(fill)
        omega_model = raw_omega = float("nan") if omega_model is None else float(omega_model)
        raw = _as_list(phase_probs), _as_list(state_probs)  # the trace keeps what F1 and F2 said
        rules = []
        if self.phase == 1 and math.isfinite(f):
            self.pour_readings.append(f)
            reckoned, rate = self._reckoned(self.step_count + 1, f)
            fill_now = f if reckoned is None else reckoned
            to_come = None if rate is None else rate * self.lead_s / self.dt  # what arrives in lead_s at that rate
            final = self.stop_fill + self.overshoot
            if reckoned is not None and reckoned >= self.stop_fill:
                self.phase = 2  # as the fill stop's
                rules.append(f"reckoned: the fill at the band's rate {reckoned:.3f} >= {self.stop_fill:.3f} (read "
                             f"{f:.3f}): pouring -> slowing down")
            elif self.lead_s and to_come is not None and fill_now + to_come >= final:
                self.phase = 2  # as the fill stop's
                rules.append(f"lead: the fill {fill_now:.3f} and {to_come:.3f} to come in {self.lead_s:g} s at the "
                             f"band's rate >= {final:.3f}: pouring -> slowing down")
            elif self._stalled():
                self.phase = 2  # B(.) below starts from slowing down, as the fill stop's
                k, r = self.stall_frames, self.pour_readings
                rules.append(f"stall: the fill read rose {np.mean(r[-k:]) - np.mean(r[-2 * k:-k]):+.3f} < "
                             f"{self.stall_rise} over {k} frames: pouring -> slowing down")
        if self.phase in (0, 1) and math.isfinite(f):
            p = sanitize_probabilities(phase_probs)
            if p is not None and len(p) == N_PHASES and f < self.stop_fill - self.margin:
                p[2:] = 0.0
                phase_probs = p
                rules.append(f"fill {f:.3f} < {self.stop_fill - self.margin:.3f}: "
                             f"F1's slowing down and leaving held back")
            s = int(min(1 + math.floor(clamp(f, 0.0, 1.0) * self.n), self.n - 1))
            state_probs = np.eye(self.n + 2)[s]
            rules.append(f"state read from the fill: s = {s}")
            if self.phase == 1 and self._thin():
                omega_model = self.limits.omega_range(s)[1]
                k, r = self.thin_frames, self.pour_readings
                rules.append(f"thin stream: the fill read rose {r[-1] - r[-1 - k]:+.3f} < {self.thin_rise} over {k} "
                             f"frames at tilt {self.theta:.3f} < {self.thin_below} rad: omega' = M(.)'s upper bound "
                             f"{omega_model:.4f} of s = {s}")
        # The onset's steps follow the one slowing down began on (whichever rule or F1 began it).
        if self.phase == 2 and 1 <= self.slowing_steps <= self.onset_frames and omega_model > self.onset_omega:
            omega_model = self.onset_omega  # (a NaN F3 is left to the base's slowest omega)
            rules.append(f"slowing down's onset (step {self.slowing_steps} of {self.onset_frames}): F3's "
                         f"{raw_omega:+.4f} -> {self.onset_omega:+.4f} rad/s")
        d = super().decide(phase_probs, state_probs, omega_model, f)
        self.slowing_steps += int(d.phase == 2)
        d.phase_probs, d.state_probs = raw
        d.omega_model = raw_omega  # the trace keeps what F3 said
        d.rules[0:0] = rules
        return d
