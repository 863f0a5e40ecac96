"""EHIL with a stop read from the fill (preset ehil_fill_stop, issue 12): the fill stop alone in the
fill-paced controller, the fill labels and where the demonstrators slowed down, the fill network in the
bundle and the runtime, and its trials beside the paper's EHIL."""

import json
import math
import shutil

import cv2
import numpy as np
import pandas as pd
import pytest
import torch
from conftest import stats_limits as limits
from conftest import view_training_cfg
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ehil.data.label import LabelError, fill_fractions, retreat_fill
from ehil.deploy.bundle import BundleError, load_bundle, manifest_digest
from ehil.deploy.runtime import Runtime
from ehil.evaluation.online import plan_trials
from ehil.models.inference import to_tensor
from ehil.policy.controller import EhilController, FillPacedController
from ehil.sim.world import PouringWorld
from ehil.vocabulary import crop_view

N = 8
BOX = [0.365, 0.513, 0.865, 0.974]  # conf/data/default.yaml's
POURING = [0.0, 1.0, 0.0, 0.0]
STATE_5 = [0.0] * 5 + [1.0] + [0.0] * (N - 4)


def fill_stop(lim=None, lam: float = 0.2, frames: int = 2, **kw) -> FillPacedController:
    """The controller of preset ehil_fill_stop: the fill stop alone."""
    return FillPacedController(lim or limits(), lam, **{"retreat_fill": 0.93, "overshoot": 0.03, **kw},
                               rules={"fill_stop": {"frames": frames}})



def pour_to_state_5(ctl):
    ctl.reset()
    for _ in range(3):
        d = ctl.decide(POURING, STATE_5, 0.3, 0.5) if isinstance(ctl, FillPacedController) else ctl.decide(POURING, STATE_5, 0.3)
    return d


# --- the rule ---------------------------------------------------------------------------------
def test_below_the_stop_fill_it_decides_as_the_papers_ehil():
    a, b = EhilController(limits(), 0.2), fill_stop()
    a.reset(), b.reset()
    rng = np.random.default_rng(0)
    for i in range(60):
        pp, ps, w = rng.dirichlet(np.ones(4)), rng.dirichlet(np.ones(N + 2)), float(rng.normal(0, 0.3))
        da, db = a.decide(pp, ps, w), b.decide(pp, ps, w, fill=0.9 * i / 60)
        assert (da.phase, da.state, da.omega, da.theta, da.rules) == (db.phase, db.state, db.omega, db.theta, db.rules)


def test_the_target_read_full_on_enough_frames_starts_slowing_down():
    ctl = fill_stop(frames=2)
    d = pour_to_state_5(ctl)
    assert (d.phase, d.state) == (1, 5)
    d = ctl.decide(POURING, STATE_5, 0.3, 0.95)  # one frame: not yet
    assert (d.phase, d.state) == (1, 5)
    d = ctl.decide(POURING, STATE_5, 0.3, float("nan"))  # an unusable reading breaks the run
    assert d.phase == 1
    ctl.decide(POURING, STATE_5, 0.3, 0.95)
    d = ctl.decide(POURING, STATE_5, 0.3, 0.94)  # F1 and F2 still say pouring, state 5
    assert (d.phase, d.state) == (2, N)
    assert d.rules[0].startswith("fill 0.940 >= 0.930 on 2 frames: pouring -> slowing down")
    assert d.fill == 0.94  # the decision carries the reading it acted on (the trace's fill_reading)
    lo, hi = limits().omega_range(N)
    assert lo <= d.omega <= hi  # M(.) of state N, as when F1 says slowing down
    d = ctl.decide([0.0, 0.0, 0.0, 1.0], STATE_5, -0.3, 0.2)  # leaving is still F1's to say
    assert d.phase == 3 and d.state == N + 1


def test_a_goal_below_full_stops_at_the_goal_less_the_overshoot():
    ctl = fill_stop(frames=1)
    ctl.reset(goal_ml=60.0, capacity_ml=150.0)
    assert ctl.stop_fill == pytest.approx(0.37)
    ctl.reset(s_goal=4)
    assert ctl.stop_fill == pytest.approx(0.5 - 0.03)
    ctl.reset(goal_ml=150.0, capacity_ml=150.0)  # full: where the demonstrators began to slow down
    assert ctl.stop_fill == 0.93
    ctl.reset()
    assert ctl.stop_fill == 0.93 and ctl.pour.fill_run == 0


@pytest.mark.parametrize("kwargs", [{"retreat_fill": 0.0}, {"retreat_fill": 1.2}, {"overshoot": 0.95},
                                    {"frames": 0}])
def test_impossible_settings_are_refused(kwargs):
    with pytest.raises(ValueError):
        fill_stop(**kwargs)


weird = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-2, 2))
probs = lambda n: st.one_of(st.lists(st.floats(0, 1), min_size=n, max_size=n), st.lists(weird, min_size=0, max_size=n + 2))  # noqa: E731


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(probs(4), probs(N + 2), weird, weird), min_size=1, max_size=40), st.floats(0.0, 0.49),
       st.integers(1, 4))
def test_invariants_hold_for_any_model_output_and_any_fill(steps, lam, frames):
    lim = limits()
    ctl = fill_stop(lim, lam, frames=frames)
    ctl.reset()
    prev_phase, prev_state = 0, 0
    for pp, ps, w, fill in steps:
        before = ctl.phase
        d = ctl.decide(pp, ps, w, fill)
        assert d.phase >= prev_phase and d.state >= prev_state  # never backwards
        assert math.isfinite(d.omega) and math.isfinite(d.theta) and 0.0 <= d.theta <= lim.theta_max
        lo, hi = lim.omega_range(d.state)
        assert lo <= d.omega <= hi
        if before == 0:  # the fill never skips approaching: only pouring becomes slowing down
            assert not any(r.startswith("fill ") for r in d.rules)
        prev_phase, prev_state = d.phase, d.state


# --- the fill labels --------------------------------------------------------------------------
def test_fill_fractions_are_the_target_volume_over_capacity(dataset):
    fill = fill_fractions(dataset)
    index = pd.read_parquet(dataset / "index.parquet")
    cap = {e["episode_id"]: e["capacity_ml"] for e in json.loads((dataset / "episodes.json").read_text())}
    i = len(index) // 2
    row = index.iloc[i]
    assert fill[int(row["sample"])] == pytest.approx(row.gt_target_ml / cap[row.episode_id], rel=1e-6)
    assert len(fill) == len(index) and fill.min() >= 0 and 0.8 < fill.max() <= 1.05


def test_a_dataset_without_the_target_volume_is_refused_naming_the_column(dataset, tmp_path):
    d = tmp_path / "ds"
    d.mkdir()
    shutil.copy(dataset / "episodes.json", d / "episodes.json")
    pd.read_parquet(dataset / "index.parquet").drop(columns=["gt_target_ml"]).to_parquet(d / "index.parquet")
    with pytest.raises(LabelError, match=r"ds/index\.parquet: no column 'gt_target_ml'"):
        fill_fractions(d)


def test_retreat_fill_is_where_the_demonstrators_began_to_slow_down():
    labels = pd.DataFrame({"episode_id": ["a"] * 4 + ["b"] * 4, "frame": [0, 1, 2, 3] * 2, "sample": range(8),
                           "phase": [1, 1, 2, 3, 1, 2, 2, 3]})
    fill = pd.Series([0.5, 0.9, 0.92, 0.95, 0.6, 0.94, 0.96, 0.97])
    got = retreat_fill(labels, fill)
    assert got["retreat_fill"] == pytest.approx(0.93) and got["overshoot"] == pytest.approx(0.03)
    with pytest.raises(LabelError, match="no demonstration has a slowing-down phase"):
        retreat_fill(labels.assign(phase=1), fill)


# --- bundle and runtime ------------------------------------------------------------------------
@pytest.fixture(scope="module")
def fill_bundle(tmp_path_factory, smoke_cfg):
    from conftest import write_view_bundle

    from ehil.config import to_dict

    return write_view_bundle(tmp_path_factory.mktemp("fill_bundle"), to_dict(smoke_cfg.model), N, BOX,
                             ("ehil", "bc", "ehil_fill_stop"), seed=2)


def test_the_variant_reads_the_fill_from_the_target_view(fill_bundle):
    from ehil.models import io

    bundle = load_bundle(fill_bundle / "bundle")
    m = bundle.manifest
    assert "fill.onnx" in m["files"] and m["models"]["fill"]["view"] == "target"
    assert m["demonstrators"]["retreat_fill"] == 0.93 and m["method_configs"]["ehil_fill_stop"]["rules"] == {
        "fill_stop": {"frames": 2}}  # the preset's rules and where the demonstrators slowed down, in the manifest
    assert set(m["models"]["fill"]) == {"input", "output", "view", "outputs"}  # a network's document: the network
    frame = PouringWorld(resolution=(160, 120)).reset(18, 0).frame
    net = io.load(fill_bundle / "models" / "fill" / "model.pt")[0]
    rgb = cv2.cvtColor(cv2.resize(crop_view(frame, BOX), (36, 25), interpolation=cv2.INTER_AREA), cv2.COLOR_BGR2RGB)
    with torch.no_grad():
        want = float(net(to_tensor(rgb[None]))[0])
    variant, paper = Runtime(bundle, "ehil_fill_stop"), Runtime(bundle, "ehil")
    got, base = variant.infer(frame), paper.infer(frame)
    assert abs(got["fill"] - want) < 1e-5  # the fill network, through ONNX Runtime
    assert np.array_equal(got["state_probs"], base["state_probs"]) and got["omega"] == base["omega"]  # the paper's F2, F3
    assert isinstance(variant.controller, FillPacedController) and variant.controller.retreat_fill == 0.93
    assert [r.name for r in variant.controller.rules] == ["fill_stop"]
    d = variant.step(frame)
    assert len(d.state_probs) == N + 2 and d.rules


def test_a_trial_traces_the_fill_reading_of_every_step(fill_bundle):
    from ehil.rollout.trial import Trial, run_trial

    bundle = load_bundle(fill_bundle / "bundle")
    trial = Trial("success", "seen", 18, 3, "ehil_fill_stop")
    variant = run_trial(Runtime(bundle, "ehil_fill_stop"), trial, resolution=(160, 120)).trace
    assert len(variant) > 10 and variant.fill_reading.notna().all()
    frame = PouringWorld(resolution=(160, 120)).reset(18, 3).frame
    assert variant.fill_reading.iloc[0] == pytest.approx(Runtime(bundle, "ehil_fill_stop").infer(frame)["fill"], abs=1e-6)
    paper = run_trial(Runtime(bundle, "ehil"), Trial("success", "seen", 18, 3, "ehil"), resolution=(160, 120)).trace
    assert paper.fill_reading.isna().all()  # the paper's EHIL reads no fill


@pytest.mark.parametrize("edit, match", [
    (lambda m: m["demonstrators"].update(retreat_fill=1.5), r"demonstrators\.retreat_fill' is 1\.5"),
    (lambda m: m["demonstrators"].update(overshoot="a lot"), r"demonstrators\.overshoot' is 'a lot'"),
    (lambda m: m["method_configs"]["ehil_fill_stop"]["rules"]["fill_stop"].update(frames=0),
     r"method_configs\.ehil_fill_stop': method ehil_fill_stop: rule fill_stop: frames = 0"),
    (lambda m: m["method_configs"]["ehil_fill_stop"]["rules"].update(glare_stop={}), r"rules\.glare_stop: no such rule"),
    (lambda m: m["demonstrators"].update(overshoot=0.95), r"expected less than retreat_fill")])
def test_a_bundle_with_a_bad_stop_is_refused_by_field(fill_bundle, tmp_path, edit, match):
    b = tmp_path / "b"
    shutil.copytree(fill_bundle / "bundle", b)
    m = json.loads((b / "manifest.json").read_text())
    edit(m)
    m["manifest_digest"] = manifest_digest(m)
    (b / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(BundleError, match=match):
        load_bundle(b, methods=["ehil_fill_stop"])
    load_bundle(b, methods=["ehil"])  # the paper's EHIL reads none of it: it still loads


def test_the_variant_runs_on_the_paper_ehils_trials(smoke_cfg):
    trials = plan_trials(smoke_cfg.evaluate, N, methods=("ehil", "bc", "ehil_fill_stop"))
    by = lambda suite, method: [(t.case, t.scene, t.seed) for t in trials if t.suite == suite and t.method == method]  # noqa: E731
    for suite in ("success", "adaptability", "manipulability"):
        assert by(suite, "ehil") and by(suite, "ehil_fill_stop") == by(suite, "ehil"), suite
    assert not by("lambda", "ehil_fill_stop")


# --- training -----------------------------------------------------------------------------------
def test_train_fill_starts_from_the_target_view_f2(recorded, dataset, smoke_cfg,
                                                                                     tmp_path):
    from omegaconf import OmegaConf

    from ehil.models import io
    from ehil.training import stages

    cfg = view_training_cfg(recorded, dataset, smoke_cfg, tmp_path, BOX)
    with pytest.raises(FileNotFoundError, match="state_target/model.pt"):
        stages.train_fill(cfg, fast_dev_run=True)  # it starts from the target-view F2
    stages.train_phase(cfg, fast_dev_run=True)
    target_f2, _, _ = stages.train_state_target(cfg, fast_dev_run=True)
    before = {k: v.clone() for k, v in target_f2.trunk.state_dict().items()}
    net, trainer, path = stages.train_fill(cfg, fast_dev_run=True)
    assert trainer.global_step == 1
    loaded, doc = io.load(path)
    assert doc["kind"] == "fill" and doc["view"]["box"] == BOX and doc["initialised_from"] == "state_target"
    assert "retreat_fill" not in doc  # where the operators slowed down is the label stage's (demonstrators.json)
    demos = json.loads((tmp_path / "labelled" / "demonstrators.json").read_text())
    assert 0.8 < demos["retreat_fill"] < 1.0 and 0.0 <= demos["overshoot"] < 0.1 and demos["split"] == "train"
    moved = [k for k, v in net.trunk.state_dict().items() if v.dtype.is_floating_point and not torch.equal(v, before[k])]
    assert moved  # trained from there, not frozen
    assert all(torch.equal(a, b) for a, b in zip(loaded.state_dict().values(), net.state_dict().values()))
    # A view's key: train.fill is the fill network's alone, so changing it leaves F2's checkpoints where they are.
    other = OmegaConf.merge(cfg, {"train": {"fill": {"lr": 1.0}}})
    assert stages.run_key(other, "train_state", "h") == stages.run_key(cfg, "train_state", "h")
    assert stages.run_key(other, "train_fill", "h") != stages.run_key(cfg, "train_fill", "h")
