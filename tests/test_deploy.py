"""The online controller: B(.) and M(.) against hand-worked cases from the paper's definitions,
the invariants of Algorithm 2 under any model output (hypothesis), the bundle round trip, a
tampered bundle refused, and a closed-loop pour with a tiny bundle."""

import json
import math

import numpy as np
import pytest
import torch
from conftest import STATS
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ehil.deploy.bundle import BundleError, load_bundle, manifest_digest
from ehil.deploy.export import write_bundle
from ehil.deploy.runtime import FrameError, Runtime, preprocess
from ehil.policy.constraints import SafetyLimits, acceleration_limit, clamp
from ehil.policy.controller import BcController, EhilController
from ehil.policy.transition import desired_states, determine, goal_state, sanitize_probabilities

N = 8


def limits(alpha=None):
    return SafetyLimits.from_stats(STATS, alpha_max=alpha)


# --- B(.) -------------------------------------------------------------------------------------
def test_transition_accepts_a_clear_lead_and_keeps_a_slight_one():
    # c(t-1) = 0, P = (0.1, 0.5, 0.3, 0.1): c' = 1 leads by 0.4.
    assert determine([0.1, 0.5, 0.3, 0.1], 0, 0.2).value == 1
    assert determine([0.1, 0.5, 0.3, 0.1], 0, 0.45).value == 0
    # c(t-1) = 1, P = (0, 0.35, 0.5, 0.15): c' = 2 leads by 0.15 < lambda 0.2: stays 1.
    t = determine([0.0, 0.35, 0.5, 0.15], 1, 0.2)
    assert (t.value, t.candidate, round(t.lead, 6), t.accepted) == (1, 2, 0.15, False)
    # The lead is P(c') - P(c(t-1)); at exactly lambda it is accepted (>=).
    assert determine([0.0, 0.3, 0.5, 0.2], 1, 0.2).value == 2


def test_transition_never_goes_back_and_may_skip_ahead():
    assert determine([0.9, 0.05, 0.03, 0.02], 2, 0.0).value == 2  # only c(t-1)..3 compete
    assert determine([0.0, 0.1, 0.1, 0.8], 0, 0.2).value == 3  # a skip, which the logical graph flags


def test_state_transition_looks_at_previous_to_n_only():
    p = np.zeros(N + 2)
    p[3], p[N + 1] = 0.2, 0.8  # P(N+1) is not a candidate in the pouring phases
    assert determine(p, 3, 0.2, last=N).value == 3


def test_unusable_probabilities_keep_the_class():
    for bad in ([math.nan] * 4, [0.0] * 4, [-1.0, -2.0, 0.0, 0.0], [math.inf, math.nan, -math.inf, 0.0], [0.5]):
        t = determine(bad, 1, 0.2)
        assert t.value == 1 and not t.valid
    # Unnormalised scores are scaled: (1, 3) -> (0.25, 0.75), lead 0.5.
    assert sanitize_probabilities([1.0, 3.0]).tolist() == [0.25, 0.75]
    assert determine([1.0, 3.0, 0.0, 0.0], 0, 0.45).value == 1


def test_goal_state_reproduces_the_papers_scene_28_example():
    # 90 of 150 ml, N = 8: "skip s = 5, 6, 7 ... after s = 4 the next state is s = 8".
    assert goal_state(90, 150, N) == 5
    assert desired_states(N, 1, goal_state(90, 150, N)) == [0, 1, 2, 3, 4, 8, 9]
    assert goal_state(None, 150, N) == N
    assert desired_states(N, 3) == [0, 3, 4, 5, 6, 7, 8, 9]  # Situation A: the first states skipped
    with pytest.raises(ValueError, match="capacity"):
        goal_state(200, 150, N)


# --- M(.) -------------------------------------------------------------------------------------
def test_clamp_is_the_papers_piecewise_definition():
    assert clamp(0.5, 0.1, 0.3) == 0.3
    assert clamp(0.05, 0.1, 0.3) == 0.1
    assert clamp(0.2, 0.1, 0.3) == 0.2
    assert clamp(0.1, 0.1, 0.3) == 0.1
    assert clamp(math.nan, 0.1, 0.3) == 0.1 and clamp(math.inf, 0.1, 0.3) == 0.3


def test_controller_follows_algorithm_2_by_hand():
    ctl = EhilController(limits(), lam=0.2)
    dt = 1 / 25
    d = ctl.decide([1, 0, 0, 0], None, math.nan)  # approaching: omega_0, whatever F3 says
    assert (d.phase, d.state, d.omega) == (0, 0, 0.5)
    assert d.theta == pytest.approx(0.5 * dt)
    ctl.theta = 0.6
    d = ctl.decide([0, 1, 0, 0], np.eye(N + 2)[3], 0.9)  # pouring in state 3: M(0.9, 3) = 0.15
    assert (d.phase, d.state, d.omega) == (1, 3, 0.15)
    assert d.theta == pytest.approx(0.6 + 0.15 * dt)
    assert any("clamped" in r for r in d.rules)
    d = ctl.decide([0, 0, 1, 0], np.eye(N + 2)[4], -0.1)  # slowing down is state N: M(-0.1, N)
    assert (d.phase, d.state, d.omega) == (2, N, -0.1)
    d = ctl.decide([0, 0, 0, 1], None, 0.3)  # leaving: omega_{N+1}
    assert (d.phase, d.state, d.omega) == (3, N + 1, -0.6)


def test_goal_state_stops_pouring_by_state_ns_constraint():
    ctl = EhilController(limits(), lam=0.0)
    ctl.reset(goal_ml=90, capacity_ml=150)
    ctl.decide([0, 1, 0, 0], np.eye(N + 2)[4], 0.05)
    assert ctl.state == 4
    d = ctl.decide([0, 1, 0, 0], np.eye(N + 2)[5], 0.05)  # s = 5 >= s_goal: M(F3, N)
    assert d.state == N and d.omega == -0.02
    assert any("skipped" in r for r in d.rules)
    ctl.reset()  # the next task without a goal fills up again
    assert ctl.s_goal == N and ctl.desired == desired_states(N)


def test_theta_never_jumps_into_a_new_phases_range():
    ctl = EhilController(limits(), lam=0.0)
    ctl.phase, ctl.state, ctl.theta = 1, 5, 0.8  # below phase 2's range [1.0, 1.4]
    d = ctl.decide([0, 0, 1, 0], np.eye(N + 2)[N], -0.05)
    assert d.theta == pytest.approx(0.8)  # held at theta(t-1), not lifted to 1.0, not lowered further


def test_acceleration_limit_smooths_then_the_range_wins():
    ctl = EhilController(limits(alpha=2.5), lam=0.0)  # 0.1 rad/s per step
    assert ctl.decide([1, 0, 0, 0], None, 0.0).omega == pytest.approx(0.1)
    ctl.omega = 0.5
    d = ctl.decide([0, 1, 0, 0], np.eye(N + 2)[2], 0.02)  # state 2's range is [0.015, 0.15]
    assert d.omega == pytest.approx(0.15)  # smoothing alone would give 0.4


def test_acceleration_limit_from_demonstrations():
    import pandas as pd

    labels = pd.DataFrame({"episode_id": ["a"] * 4, "frame": [0, 1, 2, 3], "omega": [0.0, 0.04, 0.08, 0.08]})
    assert acceleration_limit(labels, 1.0) == pytest.approx(1.0)  # 0.04 rad/s per 40 ms step


# --- invariants under any model output -----------------------------------------------------------
weird = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-1e6, 1e6))
prob_vectors = lambda n: st.one_of(  # noqa: E731
    st.lists(weird, min_size=n, max_size=n), st.lists(st.floats(0, 1), min_size=n, max_size=n),
    st.just([0.0] * n), st.lists(weird, min_size=0, max_size=n + 3))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(prob_vectors(4), prob_vectors(N + 2), weird), min_size=1, max_size=40),
       st.floats(0.0, 0.49), st.sampled_from([None, 3.5]), st.integers(1, N))
def test_controller_invariants_hold_for_any_model_output(steps, lam, alpha, s_goal):
    lim = limits(alpha)
    ctl = EhilController(lim, lam)
    ctl.reset(s_goal=s_goal)
    prev_phase, prev_state, prev_theta = 0, 0, 0.0
    for pp, ps, w in steps:
        d = ctl.decide(pp, ps, w)
        assert d.phase >= prev_phase and d.state >= prev_state  # never backwards
        assert math.isfinite(d.omega) and math.isfinite(d.theta)
        lo, hi = lim.omega_range(d.state if d.state < s_goal or d.state > N else N)
        assert lo <= d.omega <= hi
        assert 0.0 <= d.theta <= lim.theta_max
        tlo, thi = lim.theta_bounds[d.phase]
        if tlo <= prev_theta <= thi:  # inside its phase's range it stays inside
            assert tlo - 1e-12 <= d.theta <= thi + 1e-12
        assert abs(d.theta - prev_theta) <= abs(d.omega) / 25 + 1e-12  # no jumps
        prev_phase, prev_state, prev_theta = d.phase, d.state, d.theta


@settings(max_examples=100, deadline=None)
@given(st.lists(weird, min_size=1, max_size=30))
def test_bc_stays_within_the_robots_limits(outputs):
    lim = limits()
    ctl = BcController(lim, horizon_s=0.4)
    for v in outputs:
        d = ctl.decide(v)
        assert ctl.omega_range[0] <= d.omega <= ctl.omega_range[1] or d.held
        assert 0.0 <= d.theta <= lim.theta_max


# --- the bundle -----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def tiny_bundle(tmp_path_factory, smoke_cfg):
    """Untrained networks of the smoke profile's size, exported: the runtime cannot tell."""
    from conftest import write_untrained_networks

    from ehil.config import to_dict

    root = tmp_path_factory.mktemp("bundle")
    torch.manual_seed(0)
    write_untrained_networks(root / "models", to_dict(smoke_cfg.model), N)
    write_bundle(root / "bundle", root / "models", limits(3.5), 0.2, (64, 48), extra={"git_commit": "test"})
    return root


def test_bundle_round_trip_matches_the_trained_networks(tiny_bundle):
    from ehil.models import io
    from ehil.models.inference import to_tensor

    bundle = load_bundle(tiny_bundle / "bundle")
    m = bundle.manifest
    assert m["n_states"] == N and m["lambda"] == 0.2 and m["constraints"]["alpha_max"] == 3.5
    assert set(m["files"]) == {"phase.onnx", "state.onnx", "action.onnx", "bc.onnx"} and m["onnx_opset"] >= 17
    from ehil.sim.world import PouringWorld

    frame = PouringWorld(resolution=(160, 120)).reset(18, 0).frame  # a real camera frame (BGR) of a scene
    x = preprocess(frame[None], m["preprocessing"])
    import cv2

    rgb = cv2.cvtColor(cv2.resize(frame, (64, 48), interpolation=cv2.INTER_AREA), cv2.COLOR_BGR2RGB)
    assert np.allclose(x, to_tensor(rgb[None]).numpy(), atol=1e-6)  # the same preprocessing as training
    nets = {k: io.load(tiny_bundle / "models" / k / "model.pt")[0] for k in ("phase", "state", "action", "bc")}
    x = np.concatenate([x, -x])  # a batch of two
    with torch.no_grad():  # ONNX Runtime gives what the torch networks give
        t = torch.from_numpy(x)
        f = nets["state"].embed(t)
        want = {"phase": [torch.softmax(nets["phase"](t), -1)],
                "state": [torch.softmax(nets["state"].classify(f), -1), f],
                "action": [nets["action"](f) * 0.1], "bc": [nets["bc"](t) * 1.0]}
    for name, outputs in want.items():
        got = bundle.models[name](f.numpy() if name == "action" else x)
        assert len(got) == len(outputs)
        for g, w in zip(got, outputs):
            assert np.abs(g - w.numpy()).max() < 1e-5, name
    rt = Runtime(bundle)
    d = rt.step(frame)
    assert len(d.phase_probs) == 4 and len(d.state_probs) == N + 2 and d.rules


def test_tampered_or_incompatible_bundles_are_refused(tiny_bundle, tmp_path):
    import shutil

    def copy():
        dst = tmp_path / f"b{len(list(tmp_path.iterdir()))}"
        shutil.copytree(tiny_bundle / "bundle", dst)
        return dst

    b = copy()
    data = bytearray((b / "phase.onnx").read_bytes())
    data[len(data) // 2] ^= 0xFF
    (b / "phase.onnx").write_bytes(bytes(data))
    with pytest.raises(BundleError, match=r"phase\.onnx: checksum mismatch"):
        load_bundle(b)
    b = copy()
    m = json.loads((b / "manifest.json").read_text())
    m["lambda"] = 0.0
    (b / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(BundleError, match="changed after export"):
        load_bundle(b)
    b = copy()
    m = json.loads((b / "manifest.json").read_text())
    m["schema_version"] = 99
    m["manifest_digest"] = manifest_digest(m)
    (b / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(BundleError, match="schema_version"):
        load_bundle(b)
    b = copy()
    (b / "state.onnx").unlink()
    with pytest.raises(BundleError, match=r"state\.onnx: missing"):
        load_bundle(b)


def test_bad_frames_raise_or_hold(tiny_bundle):
    rt = Runtime.load(tiny_bundle / "bundle")
    for bad, what in ((np.zeros((48, 64, 3), np.float32), "dtype"), (np.zeros((48, 64), np.uint8), "shape"),
                      (np.zeros((48, 64, 4), np.uint8), "shape"), ("frame", "numpy array"),
                      (np.zeros((4, 4, 3), np.uint8), "too small")):
        with pytest.raises(FrameError, match=what):
            rt.step(bad)
    rt = Runtime.load(tiny_bundle / "bundle", on_bad_frame="hold")
    rt.reset(theta0=0.3)
    d = rt.step(np.zeros((48, 64), np.uint8))
    assert d.held and d.omega == 0.0 and d.theta == 0.3 and "hold" in d.rules[0]


def test_closed_loop_pour_with_a_tiny_bundle(tiny_bundle):
    from ehil.evaluation.online import summarise
    from ehil.rollout.trial import Trial, run_trial
    from ehil.sim.world import PhysicsConfig

    rt = Runtime.load(tiny_bundle / "bundle")
    res = run_trial(rt, Trial("success", "seen", 18, 1, "ehil"), PhysicsConfig(time_limit_s=4.0), (160, 120))
    tr = res.trace
    assert len(tr) == 100  # 4 s at 25 Hz: the untrained controller never finishes the pour
    assert (np.diff(tr.phase) >= 0).all() and (np.diff(tr.state) >= 0).all()
    assert tr.theta.between(0, rt.limits.theta_max).all()
    assert res.record["steps"] == 100 and res.record["success"] is False
    summary = summarise(__import__("pandas").DataFrame([res.record]))
    assert summary["success"]["ehil"]["seen"]["trials"] == 1


def test_wilson_interval():
    from ehil.evaluation.online import wilson

    lo, hi = wilson(92, 100)
    assert lo == pytest.approx(0.8498, abs=1e-3) and hi == pytest.approx(0.9588, abs=1e-3)
    assert wilson(0, 10)[0] == 0.0 and wilson(10, 10)[1] == 1.0


def test_the_robustness_suite_runs_every_method_on_world_seeds_no_other_suite_uses(smoke_cfg):
    import pandas as pd
    from omegaconf import OmegaConf

    from ehil.evaluation.online import plan_trials, summarise

    robust = {"scenes": [17, 21], "perturbations": ["lighting", "camera_shift"], "trials_per_case": 3}
    ev = OmegaConf.merge(smoke_cfg.evaluate, {"robustness": robust})
    methods = ("ehil", "bc", "ehil_fill_tilt_on")
    trials = plan_trials(ev, 8, methods=methods)
    rob = [t for t in trials if t.suite == "robustness"]
    assert len(rob) == 2 * 2 * 3 * len(methods)
    same = lambda m: [(t.case, t.scene, t.seed) for t in rob if t.method == m]  # noqa: E731
    assert same("bc") == same("ehil") == same("ehil_fill_tilt_on")  # every method, the same pours
    for t in rob:  # the case is the perturbation, and the world gets it
        assert t.perturbations == (t.case,) and t.options().perturbations.names() == [t.case]
    others = {(t.scene, t.seed) for t in trials if t.suite != "robustness"}
    assert not others & {(t.scene, t.seed) for t in rob}
    assert [t for t in trials if t.suite != "robustness"] == plan_trials(smoke_cfg.evaluate.copy(), 8, methods=methods,
                                                                        suites=("success", "adaptability",
                                                                                "manipulability", "lambda", "drawn"))
    with pytest.raises(ValueError, match=r"evaluate.robustness.perturbations: unknown perturbations \['glare'\]"):
        plan_trials(OmegaConf.merge(ev, {"robustness": {"perturbations": ["glare"]}}), 8, methods=methods)
    with pytest.raises(ValueError, match="evaluate.robustness.trials_per_case: 21"):
        plan_trials(OmegaConf.merge(ev, {"robustness": {"trials_per_case": 21}}), 8, methods=methods)
    # summarised per method and perturbation, with its scenes and failures
    records = pd.DataFrame([{"suite": t.suite, "case": t.case, "scene": t.scene, "method": t.method,
                             "success": t.scene == 17, "failure_causes": "" if t.scene == 17 else "overflow"}
                            for t in rob])
    r = summarise(records)["robustness"]["ehil"]
    assert r["lighting"]["trials"] == 6 and r["lighting"]["successes"] == 3 and r["overall"]["trials"] == 12
    assert r["camera_shift"]["per_scene"]["21"]["rate"] == 0.0 and r["camera_shift"]["failures"]["overflow"] == 3


# --- one object per method; lambda through reset ----------------------------------------------
def test_lambda_is_passed_for_one_task_through_reset(tiny_bundle):
    rt = Runtime.load(tiny_bundle / "bundle")
    assert rt.controller.lam == 0.2  # the bundle's
    rt.reset(lam=0.35)
    assert rt.controller.lam == 0.35
    d = rt.step(np.zeros((48, 64, 3), np.uint8))
    assert all("lambda 0.35" in r for r in d.rules if "lambda" in r)
    rt.reset()  # the next task does not inherit the last one's
    assert rt.controller.lam == 0.2
    bc = Runtime.load(tiny_bundle / "bundle", method="bc")
    bc.reset(lam=0.35, goal_ml=50, capacity_ml=100)  # BC reads neither
    assert bc.step(np.zeros((48, 64, 3), np.uint8)).rules[0] == "theta = BC(o_t)"


def test_a_registered_variant_runs_on_its_base_methods_networks(tiny_bundle):
    from ehil.policy.controller import EhilController
    from ehil.policy.methods import METHODS, Ehil, get_method, register

    class Cautious(Ehil):  # a variant: EHIL's networks, a larger lambda whatever the bundle says
        name = "ehil_cautious_test"

        def controller(self, limits, manifest, lam=None):
            return EhilController(limits, 0.9, int(manifest["fps"]))

    register(Cautious())
    try:
        with pytest.raises(ValueError, match="already registered"):
            register(Cautious())
        rt = Runtime.load(tiny_bundle / "bundle", method="ehil_cautious_test")
        assert rt.method is get_method("ehil_cautious_test") and rt.controller.lam == 0.9
        assert rt.step(np.zeros((48, 64, 3), np.uint8)).phase == 0
    finally:
        METHODS.pop("ehil_cautious_test")
    with pytest.raises(ValueError, match="expected one of"):
        get_method("ehil_cautious_test")
    bc_only = tiny_bundle / "bc_only"
    write_bundle(bc_only, tiny_bundle / "models", limits(3.5), None, (64, 48), methods=("bc",))
    assert load_bundle(bc_only).manifest["lambda"] is None
    with pytest.raises(ValueError, match="not the \\['phase', 'state', 'action'\\] that 'ehil' needs"):
        Runtime.load(bc_only, method="ehil")
    with pytest.raises(ValueError, match="a lambda for B"):
        write_bundle(tiny_bundle / "no_lambda", tiny_bundle / "models", limits(3.5), None, (64, 48))


def test_a_network_several_methods_run_on_is_exported_once(tiny_bundle, monkeypatch):
    import ehil.deploy.export as export
    from ehil.policy.methods import METHODS, Ehil, register

    class Shared(Ehil):  # a variant on EHIL's networks, as every ehil_fill_* is
        name = "ehil_shared_test"

    exported, real = [], export.export_onnx
    monkeypatch.setattr(export, "export_onnx", lambda module, x, path, outputs: exported.append(path.name)
                        or real(module, x, path, outputs))
    register(Shared())
    try:
        out = write_bundle(tiny_bundle / "shared", tiny_bundle / "models", limits(3.5), 0.2, (64, 48),
                           methods=("ehil", "ehil_shared_test", "bc"), extra={"git_commit": "test"})
    finally:
        METHODS.pop("ehil_shared_test")
    assert sorted(exported) == ["action.onnx", "bc.onnx", "phase.onnx", "state.onnx"]  # each once
    shared, alone = (json.loads((d / "manifest.json").read_text()) for d in (out, tiny_bundle / "bundle"))
    assert shared["methods"] == ["ehil", "ehil_shared_test", "bc"]
    # The same files (ONNX export is deterministic) and the same descriptions as the bundle of EHIL and BC.
    assert shared["files"] == alone["files"] and shared["models"] == alone["models"]


def test_the_tuned_lambda_is_read_from_beside_the_networks(tmp_path):
    import json

    from ehil.evaluation.lambda_tuning import read_tuned_lambda, write_tuned_lambda

    with pytest.raises(FileNotFoundError, match="lambda.json: no tuned lambda.*tune_lambda"):
        read_tuned_lambda(tmp_path)
    write_tuned_lambda(tmp_path, {"lambda": 0.15, "episodes": 3, "grid": {"0": {}, "0.15": {}}})
    assert read_tuned_lambda(tmp_path) == 0.15
    assert json.loads((tmp_path / "lambda.json").read_text())["grid"] == [0.0, 0.15]
    (tmp_path / "lambda.json").write_text('{"lambda": 7}')
    with pytest.raises(ValueError, match="field 'lambda' is 7"):
        read_tuned_lambda(tmp_path)
