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
from ehil.policy.rules import Pour, Rule, Step, build_rules
from ehil.policy.transition import desired_states, determine, goal_state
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


class ChunkController(BcController):
    """The ACT-style baseline's control: each frame gives the tilts of the next ``chunk`` steps.
    Temporal ensembling (Zhao et al. 2023) sets a step's tilt to the weighted mean of every chunk
    still predicting it, w_i = exp(-ensemble_m i) with i = 0 the oldest (ACT's m = 0.01 weighs the
    chunks nearly alike; m < 0 weighs the newer ones more; m = -5 is nearly the newest alone).
    The robot heads for the ensembled tilt ``lead`` steps ahead at the pace that reaches it then,
    omega = (tilt(t + lead) - theta) / (lead dt): lead 1 is ACT's step-by-step execution; a longer
    lead heads for a later tilt, as BC heads for its tilt ``horizon_s`` ahead. Held, as BC is,
    only to the robot's absolute limits (the demonstrations' omega range, theta in [0, theta_max])."""

    method = "act"

    def __init__(self, limits: SafetyLimits, fps: int = FPS, chunk: int = 1, ensemble_m: float = 0.01,
                 lead: int = 1):
        if int(chunk) < 1 or not math.isfinite(float(ensemble_m)) or not 1 <= int(lead) <= int(chunk):
            raise ValueError(f"ChunkController: chunk {chunk} must be >= 1, ensemble_m {ensemble_m} finite and "
                             f"lead {lead} within 1..chunk")
        self.chunk, self.ensemble_m, self.lead = int(chunk), float(ensemble_m), int(lead)
        super().__init__(limits, fps, horizon_s=0.0)

    def reset(self, theta0: float = 0.0, **_ignored) -> None:
        """As BC: no goal input, no lambda. The chunks of the task before are dropped."""
        super().reset(theta0)
        self.chunks: list[tuple[int, np.ndarray]] = []  # (the step it was made at, its tilts), oldest first

    def ensembled(self, step: int) -> float:
        """The tilt for ``step`` from every stored chunk that covers it (the newest always does)."""
        values = [c[step - made - 1] for made, c in self.chunks if 0 <= step - made - 1 < len(c)]
        w = np.exp(-self.ensemble_m * np.arange(len(values)))
        return float(np.dot(w, values) / w.sum())

    def decide(self, tilts) -> Decision:
        self.step_count += 1
        tilts = np.asarray(tilts, dtype=np.float64).ravel()
        if tilts.size != self.chunk or not np.isfinite(tilts).all():
            why = (f"ACT output has {tilts.size} tilts, not the chunk's {self.chunk}" if tilts.size != self.chunk
                   else "ACT output not finite")
            return Decision(self.step_count, self.step_count * self.dt, 0.0, self.theta, None, None, float("nan"),
                            rules=[f"{why}: hold"], held=True)
        now = self.step_count - 1  # the chunk predicts steps now + 1 .. now + chunk
        self.chunks = [(m, c) for m, c in self.chunks if now - m < self.chunk] + [(now, tilts)]
        target = self.ensembled(now + self.lead)
        rules = [f"theta = the ensemble of the last {len(self.chunks)} ACT chunks"
                 + (f", {self.lead} steps ahead" if self.lead > 1 else "")]
        want = clamp(target, 0.0, self.limits.theta_max)
        omega_model = (want - self.theta) / (self.lead * self.dt)
        omega = clamp(omega_model, *self.omega_range)
        if omega != omega_model:
            rules.append(f"omega clamped to the demonstrations' range [{self.omega_range[0]:.3f}, "
                         f"{self.omega_range[1]:.3f}]")
        self.theta = clamp(self.theta + omega * self.dt, 0.0, self.limits.theta_max)
        return Decision(self.step_count, self.step_count * self.dt, float(omega), float(self.theta), None, None,
                        float(omega_model), theta_model=float(tilts[0]), rules=rules)


def _as_list(p):
    if p is None:
        return None
    return [float(x) for x in np.asarray(p, dtype=np.float64).ravel()]


class FillPacedController(EhilController):
    """Algorithm 2 after an ordered list of rules (``ehil.policy.rules``) that read the fill
    network's reading V / V_all: stops that move pouring to slowing down, F1 held back, the state
    read from the fill, F3's omega' bounded. The rules run in their list's order, each on the same
    ``Step``; the first stop that fires moves the phase, and the later ones see slowing down. Not
    the paper's: issue 12's diagnosis found F1 and F2 see "slowing down" late in the closed loop
    (the demonstrations' slowing-down frames show the operator already slowing), and read a target
    that is not empty at the start as a finished pour. The fill is what the operator slowed down for.

    ``stop_fill`` for a full pour is ``retreat_fill``, the fill at which the demonstrators began to
    slow down; for a goal below full (a volume, or s_goal < N) it is the goal's fill less
    ``overshoot``, what arrived in the demonstrations after they began to slow down (both from the
    label stage's ``demonstrators.json``, carried by the bundle's manifest). A frame the fill
    network cannot read leaves F1 and F2 as the paper's EHIL has them."""

    method = "fill_paced_ehil"

    def __init__(self, limits: SafetyLimits, lam: float, fps: int = FPS, s_goal: int | None = None,
                 retreat_fill: float = 0.93, overshoot: float = 0.03, rules=()):
        if not 0.0 < retreat_fill <= 1.0 or not 0.0 <= overshoot < retreat_fill:
            raise ValueError(f"retreat_fill {retreat_fill} must lie in (0, 1] and overshoot {overshoot} in "
                             f"[0, retreat_fill)")
        self.retreat_fill, self.overshoot = float(retreat_fill), float(overshoot)
        self.rules = tuple(rules) if all(isinstance(r, Rule) for r in rules) else build_rules(rules)
        super().__init__(limits, lam, fps, s_goal)

    def reset(self, theta0: float = 0.0, s_goal: int | None = None, goal_ml: float | None = None,
              capacity_ml: float | None = None, lam: float | None = None) -> None:
        super().reset(theta0, s_goal=s_goal, goal_ml=goal_ml, capacity_ml=capacity_ml, lam=lam)
        goal = goal_ml / capacity_ml if goal_ml is not None else self.s_goal / self.n
        self.stop_fill = self.retreat_fill if goal >= 1.0 else max(goal - self.overshoot, 0.0)
        self.pour = Pour()
        self.free_tilt_back = False
        self.tilt_top = None

    def _move(self, omega: float, rules: list) -> float:
        """M(.)'s theta clamp, except that with rule tilt_back a cup tilting back (omega < 0) while
        slowing down or leaving is not held at the phase's lowest demonstrated tilt: it may go on
        down to upright; and with rule tilt_on an approaching or pouring cup may tilt on above the
        phase's highest demonstrated tilt, up to the tilt the rule allows."""
        lo, hi = self.limits.theta_range(self.phase, self.theta)
        if self.tilt_top is not None and self.phase in (0, 1) and hi < self.tilt_top:
            want = self.theta + omega * self.dt
            theta = clamp(want, lo, self.tilt_top)
            if theta != want:
                rules.append(f"theta clamped to [{lo:.3f}, {self.tilt_top:.3f}] rad (tilt_on)")
            self.theta = theta
            return theta
        if self.free_tilt_back and self.phase in (2, 3) and omega < 0.0 and self.theta + omega * self.dt < lo:
            theta = max(self.theta + omega * self.dt, 0.0)
            lowest = self.limits.theta_bounds[int(self.phase)][0]
            rules.append(f"tilting back below phase {self.phase}'s lowest tilt {lowest:.3f} rad: not held")
            self.theta = theta
            return theta
        return super()._move(omega, rules)

    def decide(self, phase_probs, state_probs, omega_model: float, fill: float | None = None) -> Decision:
        f = float("nan") if fill is None else float(fill)
        raw_omega = float("nan") if omega_model is None else float(omega_model)
        raw = _as_list(phase_probs), _as_list(state_probs)  # the trace keeps what F1 and F2 said
        if self.phase == 1 and math.isfinite(f):
            self.pour.readings.append(f)
        step = Step(self.step_count + 1, f, self.phase, phase_probs, state_probs, raw_omega, raw_omega, self.theta,
                    self.stop_fill, self.overshoot, self.n, self.limits, self.dt)
        for rule in self.rules:
            rule.apply(step, self.pour)
        self.phase, self.free_tilt_back, self.tilt_top = step.phase, step.free_tilt_back, step.tilt_top
        d = super().decide(step.phase_probs, step.state_probs, step.omega_model)
        self.pour.slowing_steps += int(d.phase == 2)
        d.fill = f
        d.phase_probs, d.state_probs = raw
        d.omega_model = raw_omega  # the trace keeps what F3 said
        d.rules[0:0] = step.rules
        return d
