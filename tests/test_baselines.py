"""The baselines (issue 36): the ACT-style policy (its chunk targets, network and ONNX export, temporal
ensembling in the torch-free controller, training, bundle, a closed-loop pour), BC at its honest best
(a preset of BC on another network) and how a pour ended."""

import math

import numpy as np
import pandas as pd
import pytest
import torch
from conftest import ROOT, STATS, stats_limits
from hypothesis import given, settings
from hypothesis import strategies as st
from omegaconf import OmegaConf

from ehil.data.label import add_tilt_chunk, chunk_columns
from ehil.models import io
from ehil.models.networks import sine_positions
from ehil.policy.controller import ChunkController
from ehil.policy.methods import get_method
from ehil.training import stages


def test_the_chunk_target_is_the_next_tilts_of_the_same_episode_then_its_last():
    labels = pd.DataFrame({"episode_id": ["a"] * 4 + ["b"] * 3, "frame": [0, 1, 2, 3, 0, 1, 2],
                           "tilt": [0.0, 0.1, 0.2, 0.3, 1.0, 1.1, 1.2]})
    got = add_tilt_chunk(labels.sample(frac=1, random_state=0), 2).sort_index()
    assert chunk_columns(2) == ["tilt_ahead_1", "tilt_ahead_2"]
    assert got.tilt_ahead_1.tolist() == pytest.approx([0.1, 0.2, 0.3, 0.3, 1.1, 1.2, 1.2])
    assert got.tilt_ahead_2.tolist() == pytest.approx([0.2, 0.3, 0.3, 0.3, 1.2, 1.2, 1.2])
    with pytest.raises(ValueError, match="chunk 0"):
        add_tilt_chunk(labels, 0)


def test_the_sine_positions_differ_per_cell_and_need_a_multiple_of_four():
    pos = sine_positions(3, 4, 16)
    assert pos.shape == (12, 16) and len({tuple(r) for r in pos.round(decimals=5).tolist()}) == 12
    with pytest.raises(ValueError, match="multiple of 4"):
        sine_positions(3, 4, 10)


def test_ensembling_is_the_weighted_mean_of_every_chunk_that_predicts_the_step():
    ctl = ChunkController(stats_limits(), chunk=3, ensemble_m=0.5)
    ctl.reset(0.5)
    ctl.decide([0.50, 0.60, 0.70])  # made at step 0: steps 1, 2, 3
    d = ctl.decide([0.55, 0.65, 0.75])  # made at step 1: steps 2, 3, 4
    w = np.exp(-0.5 * np.arange(2))  # the oldest first
    want = (w[0] * 0.60 + w[1] * 0.55) / w.sum()
    assert ctl.ensembled(2) == pytest.approx(want)
    omega = min((want - 0.5) * 25, ctl.omega_range[1])  # theta 0.5 after step 1; then there in one step, if allowed
    assert ctl.omega_range[1] == 1.6 and omega == 1.6 and d.theta == pytest.approx(0.5 + omega / 25)
    assert "clamped" in d.rules[-1]
    ctl.decide([0.6, 0.7, 0.8])
    ctl.decide([0.6, 0.7, 0.8])
    assert len(ctl.chunks) == 3  # the chunk of step 0 covers steps up to 3: dropped at step 4
    ctl.reset(0.0)
    assert ctl.chunks == [] and ctl.theta == 0.0


@settings(max_examples=100, deadline=None)
@given(st.lists(st.lists(st.one_of(st.floats(-10, 10), st.just(float("nan")), st.just(float("inf"))),
                         min_size=2, max_size=4), min_size=1, max_size=30))
def test_the_chunk_controller_stays_within_the_robots_limits(outputs):
    lim = stats_limits()
    ctl = ChunkController(lim, chunk=3)
    prev = ctl.theta
    for v in outputs:
        d = ctl.decide(v)
        assert ctl.omega_range[0] <= d.omega <= ctl.omega_range[1]
        assert 0.0 <= d.theta <= lim.theta_max
        assert abs(d.theta - prev) <= max(abs(x) for x in ctl.omega_range) / 25 + 1e-12
        if len(v) != 3 or not all(map(math.isfinite, v)):
            assert d.held and d.omega == 0.0 and "hold" in d.rules[0]
        prev = d.theta


def test_a_bad_chunk_setting_is_refused():
    with pytest.raises(ValueError, match="chunk 0"):
        ChunkController(stats_limits(), chunk=0)
    with pytest.raises(ValueError, match="ensemble_m nan"):
        ChunkController(stats_limits(), chunk=2, ensemble_m=float("nan"))


@pytest.fixture(scope="module")
def act_cfg(dataset, smoke_cfg, tmp_path_factory):
    from conftest import smoke_training_cfg

    root = tmp_path_factory.mktemp("act")
    return smoke_training_cfg(dataset, smoke_cfg, root), root


@pytest.fixture(scope="module")
def act_bundle(act_cfg):
    """One training step of the ACT-style baseline on the smoke dataset, and its bundle."""
    from ehil.deploy.export import write_bundle
    from ehil.policy.constraints import SafetyLimits

    cfg, root = act_cfg
    net, trainer, path = stages.STAGES["train_act"](cfg, fast_dev_run=True)
    write_bundle(root / "bundle", cfg.train.out_dir, SafetyLimits.from_stats(STATS), None, (64, 48), methods=["act"])
    return cfg, root, net, trainer, path


def test_act_trains_on_chunks_exports_and_pours_through_the_runtime(act_bundle):
    from ehil.deploy.runtime import Runtime, preprocess
    from ehil.rollout.trial import Trial, run_trial
    from ehil.sim.world import PhysicsConfig, PouringWorld

    cfg, root, net, trainer, path = act_bundle
    assert trainer.global_step == 1
    loaded, doc = io.load(path)
    chunk = int(cfg.laboratory.act.network.chunk)
    assert doc["kind"] == "act" and doc["chunk"] == chunk and doc["ensemble_m"] == cfg.laboratory.act.ensemble_m
    for a, b in zip(loaded.state_dict().values(), net.state_dict().values()):
        assert torch.equal(a, b)
    data = stages.datamodule(cfg, "tilt_chunk")
    data.setup()
    x, y = data.train_set[0]
    assert y.shape == (chunk,)  # one target per step of the chunk
    rt = Runtime.load(root / "bundle", "act")
    assert rt.bundle.manifest["models"]["act"]["chunk"] == chunk
    frame = PouringWorld(resolution=(160, 120)).reset(18, 0).frame
    with torch.no_grad():
        want = loaded(torch.from_numpy(preprocess(frame[None], rt.prep))).numpy()[0]
    assert np.abs(rt.infer(frame)["tilts"] - want).max() < 1e-5  # ONNX Runtime gives what torch gives
    res = run_trial(rt, Trial("success", "seen", 18, 1, "act"), PhysicsConfig(time_limit_s=2.0), (160, 120))
    assert len(res.trace) == 50 and res.trace.theta.between(0, rt.limits.theta_max).all()


def test_a_bundle_with_a_bad_chunk_setting_is_refused(act_bundle, tmp_path):
    import json
    import shutil

    from ehil.deploy.bundle import BundleError, load_bundle, manifest_digest

    _, root, *_ = act_bundle
    for field, value in (("chunk", 0), ("ensemble_m", "x"), ("lead", 99)):
        bad = tmp_path / field
        shutil.copytree(root / "bundle", bad)
        m = json.loads((bad / "manifest.json").read_text())
        m["models"]["act"][field] = value
        m["manifest_digest"] = manifest_digest(m)
        (bad / "manifest.json").write_text(json.dumps(m))
        with pytest.raises(BundleError, match=rf"models\.act\.{field}"):
            load_bundle(bad, methods=["act"])


def test_the_act_method_reads_what_bc_reads_and_predicts_its_chunk_offline(act_cfg):
    cfg, root = act_cfg
    act, bc = get_method("act"), get_method("bc")
    assert act.views == bc.views == {} and not act.uses_lambda
    net = io.build("act", stages.act_model_cfg(cfg), 8).eval()
    frames = np.random.default_rng(0).integers(0, 255, (5, 48, 64, 3), dtype=np.uint8)
    pred = act.predict_offline({"act": (net, {"output_scale": 1.0, "chunk": int(cfg.laboratory.act.network.chunk)})},
                               {"frame": frames}, np.arange(5))
    columns = chunk_columns(cfg.laboratory.act.network.chunk)
    assert sorted(pred) == sorted(c.replace("tilt_ahead_", "act_pred_") for c in columns)


def test_how_a_pour_ended_is_read_from_its_trace_and_each_method_is_paired_on_ehils_trials():
    from ehil.evaluation.baselines import anatomy, pour_ends, table

    def trial(tid, method, seed, success, causes, thetas, duration):
        rec = {"trial_id": tid, "suite": "success", "case": "seen", "scene": 17, "seed": seed, "method": method,
               "success": success, "failure_causes": causes, "fill_fraction": 0.95 if success else 0.5,
               "duration_s": duration}
        tr = pd.DataFrame({"trial_id": tid, "t": np.arange(len(thetas)) / 25, "theta": thetas})
        return rec, tr

    rows = [trial("e1", "ehil", 1, True, "", [0.0, 1.0, 0.0], 10.0),
            trial("e2", "ehil", 2, False, "underfill", [0.0, 0.5, 0.5], 40.0),
            trial("b1", "bc", 1, False, "underfill", [0.0, 0.8, 0.6], 12.0),  # ended tilted, not at the time limit
            trial("b2", "bc", 2, True, "", [0.0, 1.2, 0.01], 9.0)]
    records = pd.DataFrame([r for r, _ in rows])
    traces = pd.concat([t for _, t in rows])
    ends = pour_ends(records, traces, 40.0).set_index("trial_id")
    assert ends.end.to_dict() == {"e1": "upright", "e2": "time_limit", "b1": "held_tilted", "b2": "upright"}
    assert ends.loc["b2", "max_tilt_deg"] == pytest.approx(math.degrees(1.2)) and ends.loc["b1", "peak_s"] == 0.04
    a = anatomy(records, traces, 40.0)
    assert a["bc"]["causes"] == {"underfill": 1} and a["bc"]["failures_end"] == {"held_tilted": 1}
    assert a["ehil"]["successes"] == 1 and a["ehil"]["trials"] == 2
    t = table(records).set_index("method")
    assert t.loc["bc", "rate"] == 0.5 and t.loc["bc", "gain"] == 0.0 and math.isnan(t.loc["ehil", "gain"])


def test_with_a_lead_the_robot_heads_for_the_ensembled_tilt_further_ahead_at_the_pace_that_reaches_it():
    ctl = ChunkController(stats_limits(), chunk=4, ensemble_m=0.0, lead=3)
    ctl.reset(0.5)
    d = ctl.decide([0.51, 0.52, 0.53, 0.54])  # made at step 0: the tilt of step 3 is 0.53
    assert d.omega == pytest.approx((0.53 - 0.5) / (3 / 25)) and d.theta == pytest.approx(0.5 + 0.01)
    assert "3 steps ahead" in d.rules[0]
    for lead in (0, 5):
        with pytest.raises(ValueError, match=f"lead {lead}"):
            ChunkController(stats_limits(), chunk=4, lead=lead)


def test_bc_at_its_best_is_a_preset_of_bc_on_its_own_network_and_only_the_laboratory_lists_it(tmp_path):
    from conftest import write_untrained_networks

    from ehil.deploy.export import write_bundle
    from ehil.deploy.runtime import Runtime
    from ehil.policy.constraints import SafetyLimits
    from ehil.policy.methods import Bc, known_methods, method_from_config
    from ehil.sim.world import PouringWorld

    best = get_method("bc_long_horizon")
    assert isinstance(best, Bc) and best.networks == ("bc_long_horizon",) and best.laboratory
    assert best.training_stages == ("train_bc_long_horizon",) and not get_method("bc").laboratory
    assert "bc_long_horizon" not in known_methods() and "act" not in known_methods()  # the product's evaluate_offline
    assert {"bc_long_horizon", "act"} <= set(known_methods(laboratory=True))
    with pytest.raises(ValueError, match="network 'fill'"):
        method_from_config({"name": "x", "algorithm": "bc", "network": "fill"})
    with pytest.raises(ValueError, match=r"unknown keys \['horizon'\]"):
        method_from_config({"name": "x", "algorithm": "bc", "network": "bc", "horizon": 1})
    # its network is BC's, with its own horizon; the bundle carries the preset, the runtime builds it from that
    model_cfg = OmegaConf.to_container(OmegaConf.load(ROOT / "conf" / "model" / "default.yaml"))
    model_cfg["trunk"] = {**model_cfg["trunk"], "widths": [8, 16, 16, 32], "stem_channels": 8}
    write_untrained_networks(tmp_path / "models", model_cfg, 8)
    net = io.build("bc", model_cfg, 8)
    io.save(tmp_path / "models" / "bc_long_horizon" / "model.pt", net, "bc", model_cfg, 8, output_scale=1.0,
            horizon_s=1.0, horizon_frames=25)
    write_bundle(tmp_path / "bundle", tmp_path / "models", SafetyLimits.from_stats(STATS), None, (64, 48),
                 methods=["bc", "bc_long_horizon"])
    rt = Runtime.load(tmp_path / "bundle", "bc_long_horizon")
    assert rt.bundle.manifest["method_configs"] == {"bc_long_horizon": best.config()}
    assert rt.controller.horizon_s == 1.0 and Runtime.load(tmp_path / "bundle", "bc").controller.horizon_s == 0.4
    d = rt.step(PouringWorld(resolution=(160, 120)).reset(18, 0).frame)
    assert d.rules[0] == "theta = BC(o_t)"


def test_the_baselines_run_table_ivs_cases_for_policies_without_a_graph_on_the_same_pours(smoke_cfg):
    from ehil.evaluation.online import plan_trials

    ev = smoke_cfg.evaluate
    product = plan_trials(ev, 8, suites=("adaptability",), methods=("ehil", "bc", "act"))
    assert {t.method for t in product} == {"ehil"}  # evaluate_online: the methods with a logical graph
    lab = plan_trials(ev, 8, suites=("adaptability",), methods=("ehil", "bc", "act"), adaptability_needs_graph=False)
    pours = lambda m: [(t.case, t.scene, t.seed, t.initial_fill_ml, t.additions) for t in lab if t.method == m]  # noqa: E731
    assert pours("bc") == pours("act") == pours("ehil") == [(t.case, t.scene, t.seed, t.initial_fill_ml, t.additions)
                                                             for t in product]
    assert len(pours("bc")) == len(ev.adaptability.cases) * int(ev.adaptability.trials_per_case)


def test_a_suite_the_baselines_do_not_know_is_refused_naming_the_setting(monkeypatch):
    import runpy

    monkeypatch.chdir(ROOT)  # the stage reads params.yaml
    main = runpy.run_path(str(ROOT / "pipelines" / "baselines.py"))["main"]
    with pytest.raises(ValueError, match=r"laboratory.baselines.runs.sucess: no such suite; one of success, "):
        main(["+laboratory.baselines.runs.sucess=[bc]"])  # + adds a key, as in Hydra


def test_the_headline_table_reads_a_suite_evaluate_online_did_not_run_from_the_laboratorys_baselines(tmp_path):
    import json
    import shutil

    from ehil.evaluation.report import headline_table

    for d in ("metrics", "breakdowns"):
        (tmp_path / d).mkdir()
    shutil.copy(ROOT / "metrics" / "offline.json", tmp_path / "metrics")
    cell = lambda k, n: {"successes": k, "trials": n, "rate": k / n, "ci95": [0.0, 1.0]}  # noqa: E731
    online = {"success": {m: {"seen": cell(1, 2), "unseen": cell(1, 2), "overall": cell(2, 4)} for m in ("ehil", "bc")},
              "adaptability": {"ehil": {"C1": cell(3, 5)}}}
    lab = {"success": {m: {"seen": cell(1, 2), "unseen": cell(0, 2), "overall": cell(1, 4)} for m in ("ehil", "act")},
           "adaptability": {"bc": {"C1": cell(1, 5)}, "act": {"C1": cell(2, 5)}},
           "against_ehil": [{"method": "ehil"}, {"method": "act"}]}
    (tmp_path / "breakdowns" / "online.json").write_text(json.dumps(online))
    (tmp_path / "breakdowns" / "baselines.json").write_text(json.dumps(lab))
    rows = {r.split(" | ")[0].lstrip("| "): r for r in headline_table(tmp_path).splitlines() if r.startswith("| ")}
    assert "| 3/5 |" in rows["the paper's EHIL"]  # evaluate_online's figure stays where it has one
    assert "| 1/5 |" in rows["the paper's BC (ResNet)"] and "| 2/5 |" in rows["ACT-style policy (laboratory)"]
    assert "1/2 = 0.50" in rows["ACT-style policy (laboratory)"].split(" | ")[1]


def test_the_fill_gauge_is_white_for_the_fill_and_black_beyond_along_the_frames_bottom():
    from ehil.evaluation.bc_oracle import paint_fill_gauge

    frame = np.random.default_rng(0).integers(1, 255, (96, 128, 3), dtype=np.uint8)
    before = frame.copy()
    g = paint_fill_gauge(frame, 0.25)
    assert (g[:90] == frame[:90]).all() and (frame == before).all()  # above the gauge as it was; a copy
    assert (g[90:, :32] == 255).all() and (g[90:, 32:] == 0).all()  # six rows: a sixteenth of 96
    assert (paint_fill_gauge(frame, 1.3)[90:] == 255).all() and (paint_fill_gauge(frame, -0.1)[90:] == 0).all()
    big = paint_fill_gauge(np.zeros((240, 320, 3), np.uint8), 0.5)
    assert (big[225:, :160] == 255).all() and (big[:225] == 0).all() and (big[225:, 160:] == 0).all()


def test_the_gauged_dataset_carries_each_frames_recorded_fill_and_keeps_its_index(dataset, tmp_path):
    from ehil.data.ingest import load_frames
    from ehil.data.label import fill_fractions
    from ehil.evaluation.bc_oracle import paint_fill_gauge, write_gauged_dataset

    out = write_gauged_dataset(dataset, tmp_path / "gauged", chunk=7, progress=False)
    frames, gauged, fill = load_frames(dataset), load_frames(out), fill_fractions(dataset)
    assert gauged.shape == frames.shape and (out / "index.parquet").read_bytes() == (dataset / "index.parquet").read_bytes()
    assert fill.min() == 0 and fill.max() > 0.9  # the pours fill: the gauges differ
    for i in (0, len(frames) // 2, len(frames) - 1):
        assert (gauged[i] == paint_fill_gauge(frames[i], fill[i])).all()


def test_the_oracle_runtime_shows_its_networks_the_worlds_true_fill(tmp_path):
    from ehil.evaluation.bc_oracle import GAUGE_ROWS, GaugedRuntime
    from ehil.sim.world import PouringWorld

    seen = []

    class Recording:  # the runtime's networks: what they were shown
        method = "bc"

        def infer(self, frame):
            seen.append(frame)
            return {"theta": 0.0}

    world = PouringWorld(resolution=(160, 120))
    obs = world.reset(18, 0)
    while world.truth().target_ml < 0.3 * world.target.capacity * 1e6:  # pour until the target holds some
        obs = world.step(0.6 if world.theta < 2.0 else 0.0)
    fill = world.truth().target_ml / (world.target.capacity * 1e6)
    assert 0.05 < fill < 1.0
    g = GaugedRuntime(Recording())
    assert g.infer(obs.frame) is obs.frame and g.method == "bc"  # the frame waits for the world
    assert g.perceive(world, obs.frame) == {"theta": 0.0}
    rows = round(120 * GAUGE_ROWS)
    assert (seen[0][-rows:, :round(fill * 160)] == 255).all() and (seen[0][-rows:, round(fill * 160):] == 0).all()


def test_the_oracle_is_paired_on_the_same_trials_and_refuses_trials_the_baselines_did_not_run(tmp_path):
    from ehil.evaluation.bc_oracle import beside

    def run(method, seeds, won):
        rec = pd.DataFrame([{"trial_id": f"s_{s}_{method}", "suite": "success", "case": "seen", "scene": 17, "seed": s,
                             "method": method, "success": s in won, "failure_causes": "" if s in won else "underfill",
                             "duration_s": 40.0, "fill_fraction": 0.5} for s in seeds])
        tr = pd.DataFrame([{"trial_id": t, "t": 0.0, "theta": 0.9} for t in rec.trial_id])
        return rec, tr

    (bc, bc_tr), (oracle, oracle_tr) = run("bc", range(4), {0}), run("bc_oracle_fill", range(4), {0, 1, 2})
    bc.to_csv(tmp_path / "trials.csv", index=False)
    bc_tr.to_parquet(tmp_path / "traces.parquet", index=False)
    s = beside(oracle, oracle_tr, tmp_path, ["bc"], 40.0)
    assert s["success"]["bc_oracle_fill"]["overall"]["successes"] == 3 and s["diagnostic"] == ["bc_oracle_fill"]
    row = next(r for r in s["against"]["bc"] if r["method"] == "bc_oracle_fill")
    assert row["gain"] == pytest.approx(0.5) and s["pour_ends"]["bc"]["ends"] == {"time_limit": 4}
    more, more_tr = run("bc_oracle_fill", range(5), set())
    with pytest.raises(ValueError, match=r"trials.csv: 1 of the oracle's trials are not there"):
        beside(more, more_tr, tmp_path, ["bc"], 40.0)
