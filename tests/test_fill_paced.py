"""The fill-paced EHIL's rules (ehil.policy.rules, issue 12), each in the controller beside the preset
ehil_fill_paced's (F1 held back, the state read from the fill, the fill stop): what each does, its
settings refused when impossible, and each preset of conf/method composing to the rules it says."""

import math

import numpy as np
import pytest
from conftest import stats_limits as limits
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import ROOT

from ehil.policy.controller import FillPacedController
from ehil.policy.rules import NEEDS, RULES, build_rules

N = 8
LEAVING_FULL = ([0.05, 0.0, 0.05, 0.9], [0.0] * (N + 1) + [1.0])  # what F1 and F2 say of a target not empty at the start
POURING = ([0.0, 1.0, 0.0, 0.0], [0.0, 1.0] + [0.0] * N)
APPROACHING = ([1.0, 0.0, 0.0, 0.0], [1.0] + [0.0] * (N + 1))



ORDER = tuple(RULES)  # every rule, in the order a preset runs them
BEFORE_TILT_ON = tuple(r for r in ORDER if r != "tilt_on")  # every rule there was before tilt_on
BEFORE_FAST = tuple(r for r in BEFORE_TILT_ON if r != "fast_stream")  # every rule there was before fast_stream
ENDS_POUR = tuple(r for r in BEFORE_FAST if r != "stall_stop")  # ehil_fill_ends_pour's, shipped until issue 38
SEVEN = tuple(r for r in ENDS_POUR if r != "thin_stream")  # ehil_fill_seven_rules', shipped until tilt_on
SHIPPED = (*SEVEN, "tilt_on")  # the shipped method's (conf/method/ehil_fill_tilt_on.yaml)


def controller(rules: dict, lim=None, lam: float = 0.2) -> FillPacedController:
    return FillPacedController(lim or limits(), lam, retreat_fill=0.93, overshoot=0.03, rules=rules)


def paced(margin: float = 0.05, **more) -> FillPacedController:
    """Preset ehil_fill_paced's rules (F1 held back within ``margin``, the state from the fill, the
    fill stop on 2 frames) and ``more`` (rule name -> settings), in the shipped order."""
    chosen = {"hold_back_f1": {"margin": margin}, "state_from_fill": {}, "fill_stop": {"frames": 2}, **more}
    return controller({k: chosen[k] for k in ORDER if k in chosen})


def fill_stop_alone() -> FillPacedController:
    return controller({"fill_stop": {"frames": 2}})


def test_a_target_not_empty_at_the_start_is_poured_from_its_fill_state():
    """Table IV's C1: F1 and F2 read drink in the target as the end of a pour; the stop variant
    slows down at once, the paced one pours from the state its fill reading says."""
    stop = fill_stop_alone()
    ctl = paced()
    for c in (stop, ctl):
        c.reset()
    slowing_then = [[0.0, 0.3, 0.65, 0.05], LEAVING_FULL[1]]  # F1 past approaching: slowing down (C1's traces)
    for _ in range(3):
        a, b = stop.decide(*slowing_then, 0.3, 0.56), ctl.decide(*slowing_then, 0.3, 0.56)
    assert (a.phase, a.state) == (2, N)  # the stop variant slows down before it poured
    assert (b.phase, b.state) == (1, 5)  # 1 + floor(0.56 * 8)
    assert "state read from the fill: s = 5" in b.rules
    b = ctl.decide(*LEAVING_FULL, 0.3, 0.6)
    assert b.phase == 1 and any("held back" in r for r in b.rules)  # F1's leaving: not below the stop
    assert b.phase_probs == LEAVING_FULL[0] and b.state_probs == LEAVING_FULL[1]  # the trace keeps what F1 and F2 said
    lo, hi = limits().omega_range(5)
    assert lo <= b.omega <= hi  # the fill state's omega range


def test_near_the_stop_f1_may_slow_down_and_at_the_stop_the_fill_decides():
    ctl = paced()
    ctl.reset()
    ctl.decide(*POURING, 0.3, 0.3)
    d = ctl.decide([0.0, 0.2, 0.8, 0.0], POURING[1], 0.3, 0.80)
    assert (d.phase, d.state) == (1, 7)  # 0.80 < 0.93 - 0.05: held back; the state follows the fill
    d = ctl.decide([0.0, 0.2, 0.8, 0.0], POURING[1], 0.3, 0.89)
    assert (d.phase, d.state) == (2, N)  # within the margin: F1's slowing down is accepted
    ctl.reset()
    ctl.decide(*POURING, 0.3, 0.3)
    ctl.decide(*POURING, 0.3, 0.94)
    d = ctl.decide(*POURING, 0.3, 0.95)
    assert (d.phase, d.state) == (2, N)  # the fill stop, as ehil_fill_stop's


def test_with_no_margin_only_the_fill_ends_pouring():
    """ehil_fill_ends_pour: F1's slowing down a point below the stop is held back, as far below
    as its early closed-loop slowing down came (0.83-0.88 true full); the fill stop still ends it."""
    ctl = paced(margin=0.0)
    ctl.reset()
    ctl.decide(*POURING, 0.3, 0.3)
    for fill in (0.84, 0.89, 0.92):
        d = ctl.decide([0.0, 0.05, 0.9, 0.05], POURING[1], 0.3, fill)
        assert d.phase == 1 and any("held back" in r for r in d.rules)
    assert ctl.decide(*POURING, 0.3, 0.935).phase == 1
    d = ctl.decide(*POURING, 0.3, 0.936)
    assert (d.phase, d.state) == (2, N) and any(r.startswith("fill 0.936 >= 0.930 on 2 frames") for r in d.rules)
    ctl.reset()
    ctl.decide(*POURING, 0.3, 0.3)
    assert ctl.decide([0.0, 0.05, 0.9, 0.05], POURING[1], 0.3, 0.931).phase == 2  # at the stop F1 is not held back
    ctl.reset()
    ctl.decide(*POURING, 0.3, 0.3)
    d = ctl.decide([0.0, 0.05, 0.9, 0.05], POURING[1], 0.3, float("nan"))
    assert d.phase == 2  # a frame the fill network cannot read leaves F1 as the paper's EHIL has it


def test_the_fill_state_never_goes_back_and_reaches_a_goal_as_the_papers_ehil():
    ctl = paced()
    ctl.reset()
    ctl.decide(*POURING, 0.3, 0.2)
    states = [ctl.decide(*POURING, 0.3, f).state for f in (0.45, 0.30, 0.40, 0.91)]
    assert states == [4, 4, 4, N - 1]  # a lower reading does not take it back; N is the stop's
    ctl.reset(s_goal=4)
    ctl.decide(*POURING, 0.3, 0.2)
    d = ctl.decide(*POURING, 0.3, 0.40)
    assert (d.phase, d.state) == (1, N)  # s = 4 >= s_goal: omega = M(F3, N), as Algorithm 2 does
    assert any("s=4 >= s_goal=4" in r for r in d.rules) and ctl.stop_fill == pytest.approx(0.5 - 0.03)


def test_without_a_usable_reading_it_decides_as_the_stop_variant():
    a, b = fill_stop_alone(), paced()
    a.reset(), b.reset()
    rng = np.random.default_rng(1)
    for _ in range(60):
        pp, ps, w = rng.dirichlet(np.ones(4)), rng.dirichlet(np.ones(N + 2)), float(rng.normal(0, 0.3))
        da, db = a.decide(pp, ps, w, float("nan")), b.decide(pp, ps, w, float("nan"))
        assert (da.phase, da.state, da.omega, da.theta, da.rules) == (db.phase, db.state, db.omega, db.theta, db.rules)


def test_a_reading_that_stops_rising_starts_slowing_down_once_the_pour_has_risen():
    stall, plain = paced(stall_stop={"frames": 12}), paced()
    for c in (stall, plain):
        c.reset()
    # a target half full at the start: the reading does not rise while the stream is on its way
    for _ in range(30):
        d = stall.decide(*POURING, 0.3, 0.56)
    assert d.phase == 1  # it has not risen 0.05 in this pour: no stall
    readings = [0.56 + 0.01 * i for i in range(25)] + [0.81 + 0.002 * (i % 3) for i in range(30)]  # then a brim-full read low
    for f in readings:
        a, b = stall.decide(*POURING, 0.3, f), plain.decide(*POURING, 0.3, f)
        if a.phase == 2:
            break
    assert a.phase == 2 and a.state == N and a.rules[0].startswith("stall: the fill read rose")
    assert b.phase == 1  # without the stall stop: still pouring, below the fill stop's 0.93
    lo, hi = limits().omega_range(N)
    assert lo <= a.omega <= hi


def test_above_the_band_the_stop_goes_by_the_fill_reckoned_at_the_bands_rate():
    """Near the brim the fill network compresses the level: the reading crawls while the bowl fills
    at the rate it had. The reckoned stop slows down when the line through the band's readings
    reaches the stop; the reading alone would reach it after the brim."""
    reckon, plain = paced(reckoned_stop={"frames": 25}), paced()
    for c in (reckon, plain):
        c.reset()
    true = [0.30 + 0.005 * i for i in range(200)]  # 0.005 a frame (0.125 a second), steadily
    read = [t if t <= 0.9 else 0.9 + 0.25 * (t - 0.9) for t in true]  # compressed 4x above 0.9
    stopped = {}
    for i, f in enumerate(read):
        for name, c in (("reckon", reckon), ("plain", plain)):
            if name not in stopped and c.decide(*POURING, 0.3, f).phase == 2:
                stopped[name] = (i, c)
        if len(stopped) == 2:
            break
    i, _ = stopped["reckon"]
    assert true[i] == pytest.approx(0.93, abs=0.006)  # the line reaches 0.93 when the bowl does
    assert "plain" not in stopped or true[stopped["plain"][0]] > 1.0  # the reading reaches 0.93 only past the brim
    ctl = paced(reckoned_stop={"frames": 25})  # the same readings again: the step that stopped says why
    ctl.reset()
    for f in read[:i + 1]:
        d = ctl.decide(*POURING, 0.3, f)
    assert d.phase == 2 and d.state == N and d.rules[0].startswith("reckoned: the fill at the band's rate")


def test_the_reckoned_stop_needs_a_rising_line_of_band_readings():
    ctl = paced(reckoned_stop={"frames": 25})
    ctl.reset()
    for f in [0.5] * 10 + [0.91] * 30:  # too few band readings, and none rising
        d = ctl.decide(*POURING, 0.3, f)
    assert d.phase == 1
    ctl.reset()
    for f in [0.6] * 40 + [0.91] * 30:  # enough, but flat: no rate to reckon with
        d = ctl.decide(*POURING, 0.3, f)
    assert d.phase == 1
    ctl.reset(s_goal=4)  # a goal below the band's top: the reading's own stop (0.47), as before
    for f in [0.3 + 0.005 * i for i in range(40)]:
        d = ctl.decide(*POURING, 0.3, f)
        if d.phase == 2:
            break
    assert d.phase == 2 and f >= 0.47 and any("pouring -> slowing down" in r and r.startswith("fill ") for r in d.rules)
    assert not any(r.startswith("reckoned") for r in d.rules)


def _stop_fill(ctl, per_frame: float, start: float = 0.3) -> float:
    """The reading at which ``ctl`` slows down when the reading rises ``per_frame`` a frame from ``start``."""
    ctl.reset()
    for i in range(400):
        f = start + per_frame * i
        d = ctl.decide(*POURING, 0.3, f)
        if d.phase == 2:
            return f, d
    raise AssertionError("never slowed down")


def test_the_lead_stop_counts_what_a_faster_stream_brings_after_the_stop():
    """Table IV's C7: a small target under a large source fills twice as fast as the demonstrations
    did, and the drink still to come after a stop at the demonstrators' fill runs over the brim.
    The lead stop slows down where the fill and what the band's rate brings in lead_s reach the
    demonstrators' final fill (0.93 + 0.03); at their own rate it stops where the fill stop does."""
    lead, reckon = paced(reckoned_stop={"frames": 25}, lead_stop={"lead_s": 0.28}), paced(reckoned_stop={"frames": 25})
    fast = 0.22 / 25  # 0.22 of the capacity a second
    f_lead, d = _stop_fill(lead, fast)
    f_reckon, _ = _stop_fill(reckon, fast)
    assert f_lead == pytest.approx(0.96 - 0.22 * 0.28, abs=fast) and f_reckon >= 0.93
    assert d.state == N and d.rules[0].startswith("lead: the fill") and "to come in 0.28 s" in d.rules[0]
    demos = 0.115 / 25  # the demonstrators' rate when they began to slow down
    f_lead, _ = _stop_fill(lead, demos)
    f_reckon, _ = _stop_fill(reckon, demos)
    assert abs(f_lead - f_reckon) <= 2 * demos  # at their rate, the fill stop's place
    lead.reset(s_goal=6)  # a goal below full: the final fill is the goal, 0.75
    for i in range(200):
        f = 0.3 + fast * i
        if lead.decide(*POURING, 0.3, f).phase == 2:
            break
    assert f == pytest.approx(0.75 - 0.22 * 0.28, abs=fast)


def test_the_lead_stop_needs_the_bands_line():
    lead = paced(reckoned_stop={"frames": 25}, lead_stop={"lead_s": 0.28})
    lead.reset()
    for f in [0.2] * 30 + [0.5] * 10:  # below the band, then too few band readings: no rate to lead by
        d = lead.decide(*POURING, 0.3, f)
    assert d.phase == 1 and not any(r.startswith("lead") for r in d.rules)


def test_a_faster_stream_than_the_cap_near_the_brim_tilts_on_as_slowly_as_any_demonstrator():
    """Where the reading is at least ``above`` and rises faster than ``rate`` of the capacity a
    second (the band's rate), F3's omega' is M(.)'s lower bound for the fill's state: what still
    arrives after the stop grows with the stream, and the target's window does not."""
    def run(readings, fast=True):
        rules = {"reckoned_stop": {"frames": 4, "band": [0.3, 0.9]}, "state_from_fill": {},
                 **({"fast_stream": {"rate": 0.08, "above": 0.6}} if fast else {})}
        c = controller(rules)
        c.reset(theta0=0.6)
        return [c.decide(*POURING, 0.05, f) for f in readings]
    rising = [0.5 + 0.01 * i for i in range(16)]  # 0.25 of the capacity a second at 25 Hz
    capped, free = run(rising), run(rising, fast=False)
    lim = limits()
    for d, f in zip(capped, rising):
        fired = [r for r in d.rules if r.startswith("fast stream")]
        assert bool(fired) == (f >= 0.6 - 1e-9)  # from `above` on (the band's 4 readings are there by then)
        assert d.omega_model == pytest.approx(0.05)  # the trace keeps what F3 said
        if fired:
            s = 1 + math.floor(f * N)
            assert d.omega == pytest.approx(lim.omega_range(s)[0])  # the fill state's slowest pouring tilt
            assert fired[0] == (f"fast stream: the fill rises 0.250 > 0.08 of the capacity a second at {f:.3f} read: "
                                f"omega' = M(.)'s lower bound {lim.omega_range(s)[0]:.4f} of s = {s}")
    assert all(a.omega == pytest.approx(b.omega) for a, b, f in zip(capped, free, rising) if f < 0.6 - 1e-9)
    assert sum(d.omega for d in capped) < sum(d.omega for d in free)  # it tilts on more slowly
    slow = run([0.6 + 0.001 * i for i in range(16)])  # 0.025 of the capacity a second: a demonstrated stream
    assert not any(r.startswith("fast stream") for d in slow for r in d.rules)


@pytest.mark.parametrize("rules, match", [
    ({"hold_back_f1": {"margin": -0.1}}, "rule hold_back_f1: margin = -0.1"), ({"hold_back_f1": {"margin": 1.0}}, "margin"),
    ({"stall_stop": {"frames": -1}}, "rule stall_stop: frames = -1"), ({"stall_stop": {"rise": 0.0}}, "rise"),
    ({"stall_stop": {"after": 1.5}}, "after"), ({"stall_stop": {"frames": 2.5}}, "whole number"),
    ({"reckoned_stop": {"frames": 1}}, "rule reckoned_stop: frames = 1"),
    ({"reckoned_stop": {"band": [0.9, 0.3]}}, "band"), ({"lead_stop": {"lead_s": -0.1}}, "lead_s"),
    ({"lead_stop": {"lead_s": 0.28}}, "lead_stop needs rules.reckoned_stop before it"),
    ({"lead_stop": {}, "reckoned_stop": {}}, "lead_stop needs rules.reckoned_stop before it"),
    ({"slowing_onset": {"frames": 0}}, "frames"), ({"slowing_onset": {"omega": 0.05}}, "omega"),
    ({"thin_stream": {"frames": -2}}, "frames"), ({"thin_stream": {"rise": 0.0}}, "rise"),
    ({"thin_stream": {"below": 0.0}}, "below"), ({"fill_stop": {"frames": 0}}, "fill_stop: frames = 0"),
    ({"reckoned_stop": {}, "fast_stream": {"rate": 0.0}}, "rule fast_stream: rate = 0.0"),
    ({"reckoned_stop": {}, "fast_stream": {"above": 1.0}}, "rule fast_stream: above = 1.0"),
    ({"fast_stream": {}}, "fast_stream needs rules.reckoned_stop before it"),
    ({"tilt_on": {"frames": 0}}, "rule tilt_on: frames = 0"),
    ({"fill_stop": {"frame": 2}}, r"rules.fill_stop: unknown settings \['frame'\]"),
    ({"glare_stop": {}}, "rules.glare_stop: no such rule")])
def test_impossible_settings_are_refused_naming_the_rule_and_field(rules, match):
    with pytest.raises(ValueError, match=match):
        build_rules(rules)


@pytest.mark.parametrize("name", list(RULES))
def test_each_rule_has_a_docstring_and_its_settings_round_trip(name):
    rule = RULES[name]()  # its defaults are valid
    assert rule.__doc__ and len(rule.__doc__.split(".")[0]) > 20  # says what it does, first
    needs = {NEEDS[name][0]: {}} if name in NEEDS else {}  # a rule that needs another before it
    assert build_rules({**needs, name: rule.settings()})[-1] == rule


def test_slowing_down_may_tilt_a_fuller_source_back_below_the_demonstrated_tilts():
    """Table IV's C4: the stop came with the source cup at 0.8 rad, below every demonstration's
    slowing-down tilt (phase 2's range from 1.0 here); M(.) widens the range to the tilt it starts
    from and then holds the cup there, pouring. With free_tilt_back slowing down tilts it back."""
    held, free = paced(), paced(tilt_back={})
    thetas = {}
    for name, c in (("held", held), ("free", free)):
        c.reset(theta0=0.8)
        c.decide(*POURING, 0.02, 0.5)
        for _ in range(2):
            d = c.decide(*POURING, -0.2, 0.95)  # the fill stop: slowing down, F3 tilting back
        assert d.phase == 2
        for _ in range(10):
            d = c.decide([0.0, 0.0, 1.0, 0.0], POURING[1], -0.2, 0.96)
        thetas[name] = d.theta
        if name == "free":
            assert d.rules[-1].startswith("tilting back below phase 2's lowest tilt 1.000 rad: not held")
    assert thetas["held"] == pytest.approx(0.8, abs=0.01) and thetas["free"] < 0.8 - 0.02
    c = paced(tilt_back={})  # pouring: its range holds as before
    c.reset(theta0=0.31)
    for _ in range(5):
        d = c.decide(*POURING, -0.2, 0.5)
    assert d.phase == 1 and d.theta >= 0.3 - 1e-9


def test_a_cup_held_at_a_phases_highest_tilt_waits_there_then_tilts_on():
    """A source holding less drink than the demonstrators' pours only beyond approaching's highest
    demonstrated tilt (1.2 rad here), and gives out above pouring's (1.4): M(.) holds the cup at each,
    and the pour never starts or stops short. With tilt_on the cup stays at a bound ``frames`` steps,
    then tilts on: approaching no further than pouring's highest tilt, pouring up to the wrist's limit."""
    held, on = paced(), paced(tilt_on={"frames": 5})
    for c in (held, on):
        c.reset()
    dh, do = ([c.decide(*APPROACHING, 0.0, 0.0) for _ in range(100)] for c in (held, on))
    th, to = [d.theta for d in dh], [d.theta for d in do]
    assert max(th) == pytest.approx(1.2) and th[-1] == pytest.approx(1.2)  # the paper's M(.): held for good
    reached = next(i for i, t in enumerate(th) if t == pytest.approx(1.2))
    assert to[:reached + 1] == th[:reached + 1]  # alike up to the bound
    assert sum(t == pytest.approx(1.2) for t in to) == 5  # the wait there
    assert to[reached + 5] > 1.2 and to[-1] == pytest.approx(1.4) and max(to) <= 1.4 + 1e-12
    assert all(d.phase == 0 for d in do)
    assert "5 steps at phase 0's highest tilt 1.200 rad: it may tilt on up to 1.400 rad" in do[reached + 5].rules
    # F1 sees the stream at 1.4: pouring, held at its highest tilt 5 steps, then on to the wrist's limit
    dp = [on.decide(*POURING, 0.1, 0.05) for _ in range(200)]
    tp = [d.theta for d in dp]
    assert all(d.phase == 1 for d in dp) and sum(t == pytest.approx(1.4) for t in tp) == 5
    assert tp[-1] == pytest.approx(on.limits.theta_max) and max(tp) <= on.limits.theta_max
    for c in (held, on):  # without the rule pouring is held at 1.4
        c.reset(theta0=1.4)
    assert max(held.decide(*POURING, 0.1, 0.05).theta for _ in range(50)) == pytest.approx(1.4)
    # A cup that reaches the bound while F1 sees the stream within the wait is never tilted on by the rule:
    # pouring goes on within its own range, as without it.
    c = paced(tilt_on={"frames": 5})
    c.reset()
    ds = [c.decide(*APPROACHING, 0.0, 0.0) for _ in range(reached + 3)] + [c.decide(*POURING, 0.1, 0.05)]
    assert ds[-1].phase == 1 and ds[-1].theta == pytest.approx(1.2 + 0.1 / 25)
    assert not any("may tilt on" in r for d in ds for r in d.rules)


def test_slowing_down_begins_tilting_back_at_least_at_the_onsets_omega():
    """Table IV's C3: the fill stop comes while F3 still asks to tilt on; M(.) made that state N's
    slowest tilt back (-0.02 here). With the onset, its first steps tilt back at onset_omega."""
    omegas = {}
    for frames in (0, 3):
        c = paced(**({"slowing_onset": {"frames": frames, "omega": -0.05}} if frames else {}))
        c.reset(theta0=1.2)
        c.decide(*POURING, 0.03, 0.5)
        out = [c.decide(*POURING, 0.03, 0.95) for _ in range(2)]  # the fill stop on the second frame
        out += [c.decide([0.0, 0.0, 1.0, 0.0], POURING[1], 0.03, 0.96) for _ in range(4)]
        assert out[1].phase == 2 and all(d.omega_model == pytest.approx(0.03) for d in out)  # the trace keeps F3's
        omegas[frames] = [d.omega for d in out[1:]]
        if frames:  # the steps after the one the fill stop began slowing down on
            assert any(r.startswith("fill 0.950 >= 0.930 on 2 frames") for r in out[1].rules)
            assert out[2].rules[0] == "slowing down's onset (step 1 of 3): F3's +0.0300 -> -0.0500 rad/s"
    lo, hi = limits().omega_range(N)
    assert omegas[0] == pytest.approx([hi] * 5)  # F3's tilt on, clamped to state N's slowest tilt back
    assert omegas[3] == pytest.approx([hi, -0.05, -0.05, -0.05, hi])


def test_a_thinner_stream_than_any_demonstrations_at_a_low_tilt_tilts_the_cup_on():
    """Table IV's C1: into a target half full at the start F3 asks to tilt back, and M(.) held
    the cup at its state's slowest omega while the reading barely rose."""
    def run(readings, theta0=0.3, thin=True):
        c = paced(**({"thin_stream": {"frames": 4, "rise": 0.04, "below": 0.8}} if thin else {}))
        c.reset(theta0=theta0)
        return [c.decide(*POURING, -0.02, f) for f in readings]
    lo, hi = limits().omega_range(5)
    still = run([0.56] * 8)
    # The first decision begins pouring (its reading is not yet a pouring one); then 4 are too few: M(F3, s).
    assert [d.omega for d in still[:5]] == pytest.approx([lo] * 5)
    assert [d.omega for d in still[5:]] == pytest.approx([hi] * 3)  # the state's upper bound of M(.)
    # (tilt 0.3 + 5 steps at 0.015 rad/s)
    assert still[5].rules[1:3] == ["state read from the fill: s = 5", "thin stream: the fill read rose +0.000 < 0.04 "
                                   "over 4 frames at tilt 0.303 < 0.8 rad: omega' = M(.)'s upper bound 0.1500 of s = 5"]
    assert all(d.omega_model == pytest.approx(-0.02) for d in still)
    for readings, theta0 in (([0.56 + 0.011 * i for i in range(8)], 0.3), ([0.56] * 8, 0.85), ([0.2] * 8, 0.3)):
        other = run(readings, theta0)  # a demonstrated stream, a demonstrated tilt, below the band: F3's, clamped
        assert not any(r.startswith("thin stream") for d in other for r in d.rules)
    assert not any(r.startswith("thin stream") for d in run([0.56] * 8, thin=False) for r in d.rules)


# Each preset of conf/method: its fill network and the rules it says, in order (docs/fill_controller.md's table).
PAPERS = ("hold_back_f1", "state_from_fill", "fill_stop")
PRESETS = {
    "ehil_fill_stop": ("fill", ("fill_stop",)),
    "ehil_fill_dagger": ("fill_dagger", ("fill_stop",)),
    "ehil_fill_paced": ("fill_dagger", PAPERS),
    "ehil_fill_stall": ("fill_dagger", ("stall_stop", *PAPERS)),
    "ehil_fill_reckon": ("fill_dagger", ("reckoned_stop", "stall_stop", *PAPERS)),
    "ehil_fill_reckon_dagger2": ("fill_dagger2", ("reckoned_stop", "stall_stop", *PAPERS)),
    "ehil_fill_lead": ("fill_dagger2", ("reckoned_stop", "lead_stop", "stall_stop", *PAPERS)),
    "ehil_fill_lead_dagger3": ("fill_dagger3", ("reckoned_stop", "lead_stop", "stall_stop", *PAPERS)),
    "ehil_fill_tilt_back": ("fill_dagger3", ("reckoned_stop", "lead_stop", "stall_stop", *PAPERS, "tilt_back")),
    "ehil_fill_stream_tilt": ("fill_dagger3", BEFORE_FAST),
    "ehil_fill_ends_pour_dagger3": ("fill_dagger3", BEFORE_FAST),
    "ehil_fill_ends_pour": ("fill_dagger4", ENDS_POUR),
    "ehil_fill_fast_stream": ("fill_dagger4", tuple(r for r in BEFORE_TILT_ON if r != "stall_stop")),
    "ehil_fill_kept_rules": ("fill_dagger4", ("reckoned_stop", "lead_stop", "hold_back_f1", "state_from_fill",
                                              "slowing_onset")),
    "ehil_fill_seven_rules": ("fill_dagger4", SEVEN),
    "ehil_fill_tilt_on_dagger4": ("fill_dagger4", SHIPPED),
    "ehil_fill_tilt_on": ("fill_dagger5", SHIPPED),
}


@pytest.mark.parametrize("name", list(PRESETS))
def test_each_preset_composes_to_the_rules_it_says(name):
    from ehil.config import compose, to_dict
    from ehil.policy.methods import FillPacedEhil, get_method, method_from_config

    network, rules = PRESETS[name]
    method = method_from_config(to_dict(compose([f"method={name}"], config_dir=ROOT / "conf").method))
    assert isinstance(method, FillPacedEhil) and method.fill_network == network
    assert tuple(r.name for r in method.rules) == rules
    assert method.config() == get_method(name).config()  # Hydra's composition and the file read alone agree
    assert method.networks == ("phase", "state", "action", network) and method.views == {network: "target"}
    assert method.training_stages[-1] == f"train_{network}"


def test_the_shipped_preset_differs_from_the_ones_before_by_the_settings_chosen_since():
    from ehil.policy.methods import get_method

    # The shipped rules on round 3's network (what round 4 pours with) against the preset before them.
    ends, stream = get_method("ehil_fill_ends_pour_dagger3").config(), get_method("ehil_fill_stream_tilt").config()
    assert ends["rules"]["hold_back_f1"] == {"margin": 0.0} and stream["rules"]["hold_back_f1"] == {"margin": 0.05}
    ends["rules"]["hold_back_f1"] = stream["rules"]["hold_back_f1"]
    assert {**ends, "name": stream["name"]} == stream
    # The same rules on round 4's network, but the lead stop's lead_s and no stall stop (both chosen on the
    # design trials after round 4), shipped until issue 38; the fast stream's candidate is it and that rule
    eight, poured = get_method("ehil_fill_ends_pour").config(), get_method("ehil_fill_ends_pour_dagger3").config()["rules"]
    assert eight["fill_network"] == "fill_dagger4" and eight["rules"]["lead_stop"] == {"lead_s": 0.4}
    assert poured["lead_stop"] == {"lead_s": 0.28} and "stall_stop" not in eight["rules"]
    assert {**eight["rules"], "lead_stop": poured["lead_stop"], "stall_stop": poured["stall_stop"]} == poured
    fast = get_method("ehil_fill_fast_stream").config()
    assert fast["rules"]["fast_stream"] == {"rate": 0.08, "above": 0.6} and fast["fill_network"] == eight["fill_network"]
    assert {k: v for k, v in fast["rules"].items() if k != "fast_stream"} == eight["rules"]
    # The shipped seven rules are the eight before them without the one that earns its place on no design trial
    seven = get_method("ehil_fill_seven_rules").config()
    assert seven["fill_network"] == eight["fill_network"]
    assert seven["rules"] == {k: v for k, v in eight["rules"].items() if k != "thin_stream"}
    # The shipped rules are those seven and tilt_on, last
    tilt_on = get_method("ehil_fill_tilt_on_dagger4").config()
    assert tilt_on["fill_network"] == seven["fill_network"] and list(tilt_on["rules"])[-1] == "tilt_on"
    assert tilt_on["rules"] == {**seven["rules"], "tilt_on": {"frames": 12}}
    # The shipped method is those rules on round 5's network (drawn bowls)
    shipped = get_method("ehil_fill_tilt_on").config()
    assert shipped == {**tilt_on, "name": "ehil_fill_tilt_on", "fill_network": "fill_dagger5"}
    lead = get_method("ehil_fill_lead").config()["rules"]
    assert lead["lead_stop"] == {"lead_s": 0.28} and lead["stall_stop"]["above"] == 0.75


def test_a_hydra_override_changes_one_setting_and_the_order_stays():
    from ehil.config import compose
    from ehil.policy.methods import configure, get_method

    cfg = compose(["method.rules.lead_stop.lead_s=0.3", "~method.rules.tilt_back"], config_dir=ROOT / "conf")
    method = configure(cfg)  # as a stage configures it from params.yaml
    try:
        assert cfg.method.name == "ehil_fill_tilt_on"  # the default method is the shipped one
        assert [r.name for r in method.rules] == [r for r in SHIPPED if r != "tilt_back"] and method.rules[1].lead_s == 0.3
        assert get_method("ehil_fill_tilt_on") is method  # the name means the configured one in this process
        assert method.params()["method.rules.lead_stop.lead_s"] == 0.3
    finally:
        from ehil.policy import methods

        methods._CONFIGURED.clear()


weird = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-2, 2))
probs = lambda n: st.one_of(st.lists(st.floats(0, 1), min_size=n, max_size=n), st.lists(weird, min_size=0, max_size=n + 2))  # noqa: E731


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(probs(4), probs(N + 2), weird, weird), min_size=1, max_size=40), st.floats(0.0, 0.49),
       st.floats(0.0, 0.5), st.integers(1, N), st.sampled_from([0, 2, 12]), st.sampled_from([0, 2, 25]),
       st.sampled_from([0, 3]), st.sampled_from([0, 4]), st.booleans())
def test_invariants_hold_for_any_model_output_and_any_fill(steps, lam, margin, s_goal, stall_frames, reckon_frames,
                                                           onset_frames, thin_frames, lead_and_tilt):
    lim = limits()
    more = {**({"stall_stop": {"frames": stall_frames}} if stall_frames else {}),
            **({"reckoned_stop": {"frames": reckon_frames}} if reckon_frames else {}),
            **({"lead_stop": {}} if reckon_frames and lead_and_tilt else {}), **({"tilt_back": {}, "tilt_on": {"frames": 3}} if lead_and_tilt else {}),
            **({"slowing_onset": {"frames": onset_frames}} if onset_frames else {}),
            **({"thin_stream": {"frames": thin_frames}} if thin_frames else {})}
    chosen = {"hold_back_f1": {"margin": margin}, "state_from_fill": {}, "fill_stop": {"frames": 2}, **more}
    ctl = controller({k: chosen[k] for k in ORDER if k in chosen}, lim, lam)
    ctl.reset(s_goal=s_goal)
    prev_phase, prev_state, all_read = 0, 0, True
    for pp, ps, w, fill in steps:
        d = ctl.decide(pp, ps, w, fill)
        all_read = all_read and math.isfinite(fill)
        assert d.phase >= prev_phase and d.state >= prev_state  # never backwards
        assert math.isfinite(d.omega) and math.isfinite(d.theta) and 0.0 <= d.theta <= lim.theta_max
        lo, hi = lim.omega_range(d.state)
        assert lo <= d.omega <= hi
        if d.phase == 1 and all_read and s_goal == N:
            assert d.state < N  # a full pour's N is the stop's to reach, while the fill is read
        prev_phase, prev_state = d.phase, d.state


# --- the method -------------------------------------------------------------------------------------
def test_the_method_runs_the_dagger_networks_with_the_paced_controller(smoke_cfg, tmp_path):
    from conftest import write_view_bundle

    from ehil.config import to_dict
    from ehil.deploy.bundle import load_bundle
    from ehil.deploy.runtime import Runtime
    from ehil.evaluation.online import plan_trials
    from ehil.policy.methods import get_method
    from ehil.rollout.trial import Trial, run_trial

    box = [0.365, 0.513, 0.865, 0.974]
    root = write_view_bundle(tmp_path, to_dict(smoke_cfg.model), N, box, ("ehil", "ehil_fill_dagger", "ehil_fill_paced",
                                                                            "ehil_fill_stall", "ehil_fill_reckon"), seed=3)
    bundle = load_bundle(root / "bundle")
    assert "ehil_fill_paced" in bundle.manifest["methods"]
    paced_rt, dagger_rt = Runtime(bundle, "ehil_fill_paced"), Runtime(bundle, "ehil_fill_dagger")
    names = lambda rt: [r.name for r in rt.controller.rules]  # noqa: E731 - built from the manifest alone
    assert isinstance(paced_rt.controller, FillPacedController) and names(paced_rt) == list(PAPERS)
    assert paced_rt.controller.rules[0].margin == 0.05
    assert names(Runtime(bundle, "ehil_fill_stall")) == ["stall_stop", *PAPERS]
    reckon = Runtime(bundle, "ehil_fill_reckon").controller.rules[0]
    assert (reckon.name, reckon.frames, reckon.band) == ("reckoned_stop", 25, (0.3, 0.9))
    assert get_method("ehil_fill_reckon").networks == get_method("ehil_fill_dagger").networks
    params = get_method("ehil_fill_reckon").params()  # what its MLflow runs log: how it differs from the others
    assert params["method.controller"] == "FillPacedController" and params["method.rules.reckoned_stop.frames"] == 25
    assert params["method.class"] == "FillPacedEhil" and params["method.networks"] == "phase,state,action,fill_dagger"
    assert get_method("ehil").params() == {"method.class": "Ehil", "method.networks": "phase,state,action",
                                           "method.controller": "EhilController"}
    assert get_method("ehil_fill_stall").networks == get_method("ehil_fill_paced").networks
    assert names(dagger_rt) == ["fill_stop"]
    assert get_method("ehil_fill_paced").networks == get_method("ehil_fill_dagger").networks  # no network of its own
    trace = run_trial(paced_rt, Trial("success", "seen", 18, 3, "ehil_fill_paced"), resolution=(160, 120)).trace
    pouring = trace[trace.phase == 1]
    assert pouring.rules.str.contains("state read from the fill").all()
    trials = plan_trials(smoke_cfg.evaluate, N, methods=("ehil", "ehil_fill_paced"))
    same = lambda m: sorted((t.suite, t.case, t.scene, t.seed) for t in trials if t.method == m and t.suite != "lambda")  # noqa: E731
    assert same("ehil_fill_paced") == same("ehil")  # beside the paper's EHIL, on its trials
