"""Rounds of data aggregation for the fill network (methods ehil_fill_dagger and
ehil_fill_reckon_dagger2, issue 12): the rollouts' plan and what they keep, the frames they write as
the runtime reads them, their place in the training set, train_fill_dagger and train_fill_dagger2,
a sweep job's rounds, and the methods in the bundle beside ehil_fill_stop."""

import json
import shutil

import cv2
import numpy as np
import pandas as pd
import pytest
import torch
from conftest import view_training_cfg, write_view_bundle
from omegaconf import OmegaConf

from ehil.deploy.bundle import BundleError, load_bundle, manifest_digest
from ehil.deploy.runtime import Runtime
from ehil.evaluation.aggregate import ROUNDS, collect, kept_frames, plan_rollouts, summarise
from ehil.evaluation.offline import distinct_predictions
from ehil.evaluation.online import plan_trials
from ehil.policy.methods import get_method, known_methods, networks_of
from ehil.sim.world import PouringWorld
from ehil.vocabulary import crop_view

N = 8
BOX = [0.365, 0.513, 0.865, 0.974]  # conf/data/default.yaml's


def test_rollouts_use_world_seeds_no_suite_uses(smoke_cfg):
    trials = plan_rollouts([1, 18], 3, 0, 500, "ehil_fill_stop")
    assert [(t.scene, t.seed) for t in trials] == [(1, 600), (1, 601), (1, 602), (18, 2300), (18, 2301), (18, 2302)]
    suites = {(t.scene, t.seed) for t in plan_trials(smoke_cfg.evaluate, N, methods=("ehil", "ehil_fill_stop"))}
    assert suites and not suites & {(t.scene, t.seed) for t in plan_rollouts(range(1, 35), 20, 0, 500, "ehil")}
    with pytest.raises(ValueError, match="seed_offset 70: offsets below 100 are the evaluation suites'"):
        plan_rollouts([1], 1, 0, 70, "ehil_fill_stop")
    # Each round its own names and, by the config's offsets, its own world seeds.
    first, second = plan_rollouts([1], 4, 0, 500, "ehil_fill_stop"), plan_rollouts([1], 4, 0, 600, "ehil_fill_reckon", 2)
    assert {t.case for t in first} == {"round1"} and {t.case for t in second} == {"round2"}
    assert not {t.seed for t in first} & {t.seed for t in second}
    assert not {t.trial_id for t in first} & {t.trial_id for t in second}


def test_the_config_names_each_round_after_the_one_before(smoke_cfg):
    from ehil.config import load_params

    for cfg in (smoke_cfg, load_params()):  # the smoke profile and the default params.yaml
        r1, r2, r3, r4, r5 = (cfg.train[n] for n in ("fill_dagger", "fill_dagger2", "fill_dagger3", "fill_dagger4",
                                                      "fill_dagger5"))
        assert list(ROUNDS.values()) == ["fill_dagger", "fill_dagger2", "fill_dagger3", "fill_dagger4", "fill_dagger5"]
        assert list(r1.earlier_rollouts) == []  # the first round: none before it
        assert list(r2.earlier_rollouts) == [r1.rollouts.out_dir] and r2.rollouts.out_dir != r1.rollouts.out_dir
        assert list(r3.earlier_rollouts) == [r1.rollouts.out_dir, r2.rollouts.out_dir]
        assert list(r4.earlier_rollouts) == [r1.rollouts.out_dir, r2.rollouts.out_dir, r3.rollouts.out_dir]
        assert r2.init_from == "fill_dagger" and r2.rollouts.method == "ehil_fill_reckon"
        assert r3.init_from == "fill_dagger2" and r3.rollouts.method == "ehil_fill_lead"
        assert get_method(r2.rollouts.method).networks[-1] == "fill_dagger"  # round 2 pours on round 1's network
        assert get_method(r3.rollouts.method).networks[-1] == "fill_dagger2"  # round 3 on round 2's
        assert r4.init_from == "fill_dagger3" and get_method(r4.rollouts.method).networks[-1] == "fill_dagger3"
        # Round 4 pours the shipped rules on round 3's network, as they were then: the lead stop's lead 0.28 s
        # and the stall stop (the shipped 0.4 s and the stall stop's removal were chosen after round 4, on the
        # design trials)
        shipped, poured = get_method("ehil_fill_ends_pour").config()["rules"], get_method(r4.rollouts.method).config()["rules"]
        assert poured["lead_stop"] == {"lead_s": 0.28} and shipped["lead_stop"] == {"lead_s": 0.4}
        assert {k: v for k, v in {**poured, "lead_stop": shipped["lead_stop"]}.items() if k != "stall_stop"} == shipped
        shipped = get_method("ehil_fill_ends_pour")
        assert shipped.fill_network == "fill_dagger4"
        # Round 5 pours the shipped rules as they are, on round 4's network; the shipped method reads round 5's
        assert list(r5.earlier_rollouts) == [r.rollouts.out_dir for r in (r1, r2, r3, r4)]
        assert r5.init_from == "fill_dagger4" and get_method(r5.rollouts.method).networks[-1] == "fill_dagger4"
        shipped, poured = get_method("ehil_fill_tilt_on"), get_method(r5.rollouts.method)
        assert shipped.fill_network == "fill_dagger5" and poured.config()["rules"] == shipped.config()["rules"]
        for before, after in ((r1, r2), (r2, r3), (r3, r4)):
            assert after.rollouts.seed_offset >= before.rollouts.seed_offset + before.rollouts.trials_per_scene


def test_a_rounds_rollouts_pour_in_its_situations_drawn_from_their_world_seeds():
    """Round 3 pours in Table IV's situations as well: the i-th rollout of a scene in situations[i % 4],
    its states drawn from its own world seed (the same plan every time)."""
    from ehil.sim.scenes import get_scene

    plan = plan_rollouts([3, 18], 8, 0, 700, "ehil_fill_lead", 3, ["empty", "initial", "drink", "ice"], N)
    assert plan == plan_rollouts([3, 18], 8, 0, 700, "ehil_fill_lead", 3, ["empty", "initial", "drink", "ice"], N)
    assert [t.case for t in plan[:4]] == ["round3", "round3_initial", "round3_drink", "round3_ice"]
    assert [t.case for t in plan[4:8]] == [t.case for t in plan[:4]] and len({t.seed for t in plan}) == 16
    for t in plan:
        k = get_scene(t.scene).container.capacity * 1e6 / N
        if t.case == "round3_initial":  # in the middle of state 2..N-3, nothing added
            assert (t.initial_fill_ml / k - 0.5) in range(1, N - 3) and t.additions == ()
        elif t.case in ("round3_drink", "round3_ice"):
            (a,) = t.additions
            assert a.kind == t.case.split("_")[1] and t.initial_fill_ml == 0.0
            assert round(a.at_target_ml / k + 0.5) in (2, 3, 4) and round(a.volume_ml / k) in (1, 2)
        else:
            assert t.initial_fill_ml == 0.0 and t.additions == ()
    states = {round(t.initial_fill_ml / get_scene(t.scene).container.capacity / 1e6 * N + 0.5)
              for t in plan if t.case == "round3_initial"}
    assert len(states) > 1  # drawn, not one state for all
    assert [t.case for t in plan_rollouts([3], 2, 0, 500, "ehil_fill_stop")] == ["round1", "round1"]  # rounds 1, 2
    with pytest.raises(ValueError, match="rollout situation 'spill': expected one of"):
        plan_rollouts([3], 2, 0, 700, "ehil_fill_lead", 3, ["empty", "spill"], N)


def test_every_stride_th_step_and_every_step_near_full_is_kept():
    fill = np.array([0.1, 0.2, 0.3, 0.5, 0.79, 0.8, 0.95, 0.99, 0.4])
    keep = kept_frames(fill, 4, 0.8)
    assert keep.tolist() == [True, False, False, False, True, True, True, True, True]


@pytest.fixture(scope="module")
def dagger_bundle(tmp_path_factory, smoke_cfg):
    from ehil.config import to_dict

    return write_view_bundle(tmp_path_factory.mktemp("dagger_bundle"), to_dict(smoke_cfg.model), N, BOX,
                             ("ehil", "ehil_fill_stop", "ehil_fill_dagger"), seed=3)


def test_a_rollout_keeps_the_view_the_runtime_read_with_the_true_fill(dagger_bundle, tmp_path):
    trials = plan_rollouts([18], 1, 0, 500, "ehil_fill_stop")
    records, index = collect(dagger_bundle / "bundle", trials, tmp_path / "rollouts", "target", 4, 0.8,
                             resolution=(160, 120), workers=1, progress=False)
    frames = np.load(tmp_path / "rollouts" / "frames.npy")
    assert frames.shape == (len(index), 25, 36, 3) and frames.dtype == np.uint8
    assert index.equals(pd.read_parquet(tmp_path / "rollouts" / "index.parquet"))
    assert index["sample"].tolist() == list(range(len(index))) and (index.frame % 4 == 0).sum() >= 1
    assert ((index.frame % 4 == 0) | (index.fill >= 0.8)).all() and index.fill.between(0, 1.2).all()
    assert (index.step == index.frame + 1).all()  # the controller's step counts from 1
    # The first kept frame is frame 0: the world's first frame, cropped and resized as ingest reads a view (RGB).
    first = PouringWorld(resolution=(160, 120)).reset(18, trials[0].seed).frame
    view = cv2.cvtColor(cv2.resize(crop_view(first, BOX), (36, 25), interpolation=cv2.INTER_AREA), cv2.COLOR_BGR2RGB)
    assert index.frame.iloc[0] == 0 and np.array_equal(frames[0], view)
    assert index.fill.iloc[0] == 0.0  # the label: the target's true fill (empty at the start)
    rt = Runtime(load_bundle(dagger_bundle / "bundle"), "ehil_fill_stop")
    assert index.fill_reading.iloc[0] == pytest.approx(rt.infer(first)["fill"], abs=1e-5)  # what the network read
    s = summarise(records, index, 0.8)
    assert s["rollouts"]["trials"] == 1 and s["frames"] == len(index)
    assert s["frames_above_top"] == int((index.fill >= 0.8).sum())


def write_rollouts(folder, n, fill=0.9, columns=("sample", "trial_id", "fill")):
    """n aggregated frames of two rollouts, as stage aggregate_fill writes them (only the columns training reads)."""
    folder.mkdir(parents=True, exist_ok=True)
    np.save(folder / "frames.npy", np.full((n, 25, 36, 3), 128, np.uint8))
    pd.DataFrame({"sample": np.arange(n), "trial_id": [f"r{i % 2}" for i in range(n)],
                  "fill": np.full(n, fill, np.float32)})[list(columns)].to_parquet(folder / "index.parquet")
    return folder


# --- training -------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def view_cfg(recorded, dataset, smoke_cfg, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("dagger_training")
    return view_training_cfg(recorded, dataset, smoke_cfg, tmp, BOX,
                             {"fill_dagger": {"rollouts": {"out_dir": str(write_rollouts(tmp / "rollouts", 7))}}})


def test_the_aggregated_frames_join_the_training_split_only(view_cfg, tmp_path):
    from ehil.training.data import PouringDataModule

    args = (view_cfg.data.target_view.out_dir, view_cfg.data.label.out_dir, "fill")
    plain = PouringDataModule(*args)
    joined = PouringDataModule(*args, aggregated_dirs=[view_cfg.train.fill_dagger.rollouts.out_dir])
    plain.setup(), joined.setup()
    assert len(joined.train_set) == len(plain.train_set) + 7 and len(joined.val_set) == len(plain.val_set)
    x, y = joined.train_set[len(joined.train_set) - 1]
    assert x.shape == (3, 25, 36) and float(y) == pytest.approx(0.9)
    # Two rounds: the demonstrations, then each round's frames, in the rounds' order.
    two = PouringDataModule(*args, aggregated_dirs=[view_cfg.train.fill_dagger.rollouts.out_dir,
                                                    write_rollouts(tmp_path / "round2", 4, fill=0.97)])
    two.setup()
    n = len(plain.train_set)
    assert len(two.train_set) == n + 11 and len(two.val_set) == len(plain.val_set)
    assert [round(float(two.train_set[i][1]), 2) for i in (n, n + 6, n + 7, n + 10)] == [0.9, 0.9, 0.97, 0.97]
    bad = PouringDataModule(*args, aggregated_dirs=[write_rollouts(tmp_path / "no_fill", 3, columns=("sample", "trial_id"))])
    with pytest.raises(ValueError, match=r"no_fill/index.parquet: no column 'fill'"):
        bad.setup()
    short = write_rollouts(tmp_path / "short", 3)
    np.save(short / "frames.npy", np.zeros((2, 25, 36, 3), np.uint8))
    with pytest.raises(ValueError, match=r"short/index.parquet: its 3 rows .* do not index the 2 frames"):
        PouringDataModule(*args, aggregated_dirs=[short]).setup()


def train_fill_and_what_it_starts_from(cfg):
    """F1, the target-view F2 and the fill network, one step each (the fill network starts from F2's trunk)."""
    from ehil.training import stages

    stages.train_phase(cfg, fast_dev_run=True)
    stages.train_state_target(cfg, fast_dev_run=True)
    fill, _, fill_path = stages.train_fill(cfg, fast_dev_run=True)
    return fill, fill_path


def test_train_fill_dagger_starts_from_the_fill_network_and_keeps_its_stop(view_cfg):
    from ehil.models import io
    from ehil.training import stages

    cfg = view_cfg
    with pytest.raises(FileNotFoundError, match="fill/model.pt"):
        stages.train_fill_dagger(cfg, fast_dev_run=True)  # it starts from train_fill's network
    fill, fill_path = train_fill_and_what_it_starts_from(cfg)
    before = {k: v.clone() for k, v in fill.state_dict().items()}
    net, trainer, path = stages.train_fill_dagger(cfg, fast_dev_run=True)
    assert trainer.global_step == 1 and path.parent.name == "fill_dagger"
    _, doc = io.load(path)
    _, fill_doc = io.load(fill_path)
    assert doc["kind"] == "fill" and doc["initialised_from"] == "fill" and doc["view"] == fill_doc["view"]
    assert "retreat_fill" not in doc  # a network's document describes the network (demonstrators.json the stop)
    assert doc["aggregated"] == {"rounds": 1, "rollouts": 2, "frames": 7, "frames_above_top": 7,
                                 "method": "ehil_fill_stop"}
    start = [k for k, v in net.state_dict().items() if v.dtype.is_floating_point]
    assert any(not torch.equal(net.state_dict()[k], before[k]) for k in start)  # trained from fill's weights
    # Its settings stay out of every other training's key; train.fill's are in its key (it starts there).
    other = OmegaConf.merge(cfg, {"train": {"fill_dagger": {"lr": 1.0, "rollouts": {"trials_per_scene": 9}}}})
    for stage in ("train_state", "train_fill", "train_state_target"):
        assert stages.run_key(other, stage, "h") == stages.run_key(cfg, stage, "h"), stage
    assert stages.run_key(other, "train_fill_dagger", "h") != stages.run_key(cfg, "train_fill_dagger", "h")
    fill_lr = OmegaConf.merge(cfg, {"train": {"fill": {"lr": 1.0}}})
    assert stages.run_key(fill_lr, "train_fill_dagger", "h") != stages.run_key(cfg, "train_fill_dagger", "h")


def test_train_fill_dagger2_starts_from_round_1s_network_and_trains_on_both_rounds(view_cfg, tmp_path):
    from ehil.models import io
    from ehil.training import stages

    cfg = OmegaConf.merge(view_cfg, {"train": {"fill_dagger2": {
        "earlier_rollouts": [view_cfg.train.fill_dagger.rollouts.out_dir],
        "rollouts": {"out_dir": str(write_rollouts(tmp_path / "round2", 5, fill=0.97))}}}})
    train_fill_and_what_it_starts_from(cfg)
    round1, _, round1_path = stages.train_fill_dagger(cfg, fast_dev_run=True)
    before = {k: v.clone() for k, v in round1.state_dict().items()}
    net, trainer, path = stages.train_fill_dagger2(cfg, fast_dev_run=True)
    assert trainer.global_step == 1 and path.parent.name == "fill_dagger2"
    assert len(trainer.datamodule.train_set) == len(trainer.datamodule.train_set.datasets[0]) + 7 + 5
    _, doc = io.load(path)
    _, round1_doc = io.load(round1_path)
    assert doc["initialised_from"] == "fill_dagger" and doc["view"] == round1_doc["view"]
    assert doc["aggregated"] == {"rounds": 2, "rollouts": 4, "frames": 12, "frames_above_top": 12,
                                 "method": "ehil_fill_reckon"}
    assert any(not torch.equal(net.state_dict()[k], before[k]) for k in before if before[k].dtype.is_floating_point)
    # Its own settings and both rounds' folders are in its key alone; round 1's key does not see round 2's.
    other = OmegaConf.merge(cfg, {"train": {"fill_dagger2": {"lr": 1.0, "earlier_rollouts": []}}})
    for stage in ("train_fill", "train_fill_dagger"):
        assert stages.run_key(other, stage, "h") == stages.run_key(cfg, stage, "h"), stage
    assert stages.run_key(other, "train_fill_dagger2", "h") != stages.run_key(cfg, "train_fill_dagger2", "h")
    assert stages.stage_dataset(cfg, "train_fill_dagger2") == stages.stage_dataset(cfg, "train_fill_dagger")


def test_a_sweep_jobs_rounds_write_and_read_its_own_folders(smoke_cfg, tmp_path):
    from ehil.ablation import STEPS, job_rounds

    rounds = job_rounds(smoke_cfg, tmp_path / "job")
    first, second = str(tmp_path / "job/fill_rollouts"), str(tmp_path / "job/fill_rollouts2")
    third, fourth = str(tmp_path / "job/fill_rollouts3"), str(tmp_path / "job/fill_rollouts4")
    fifth = str(tmp_path / "job/fill_rollouts5")
    assert rounds == {"fill_dagger": {"rollouts": {"out_dir": first}},
                      "fill_dagger2": {"rollouts": {"out_dir": second}, "earlier_rollouts": [first]},
                      "fill_dagger3": {"rollouts": {"out_dir": third}, "earlier_rollouts": [first, second]},
                      "fill_dagger4": {"rollouts": {"out_dir": fourth}, "earlier_rollouts": [first, second, third]},
                      "fill_dagger5": {"rollouts": {"out_dir": fifth}, "earlier_rollouts": [first, second, third, fourth]}}
    assert set(STEPS) == set(ROUNDS) == {"aggregate_fill", "aggregate_fill2", "aggregate_fill3", "aggregate_fill4",
                                         "aggregate_fill5"}


def test_train_fill_dagger_refuses_a_network_that_is_not_a_fill_network(view_cfg):
    from ehil.training import stages

    cfg = OmegaConf.merge(view_cfg, {"train": {"fill_dagger": {"init_from": "phase"}}})
    stages.train_phase(cfg, fast_dev_run=True)
    with pytest.raises(ValueError, match=r"phase/model.pt: a 'phase' network; train.fill_dagger.init_from must name"):
        stages.train_fill_dagger(cfg, fast_dev_run=True)


# --- the method -------------------------------------------------------------------------------------
def test_the_variant_reads_its_own_fill_network_with_the_same_stop(dagger_bundle):
    bundle = load_bundle(dagger_bundle / "bundle")
    m = bundle.manifest
    assert {"fill.onnx", "fill_dagger.onnx"} <= set(m["files"]) and m["models"]["fill_dagger"]["view"] == "target"
    frame = PouringWorld(resolution=(160, 120)).reset(18, 0).frame
    dagger, stop = Runtime(bundle, "ehil_fill_dagger"), Runtime(bundle, "ehil_fill_stop")
    a, b = dagger.infer(frame), stop.infer(frame)
    assert a["fill"] != b["fill"]  # two networks (the test's have different random weights) ...
    assert np.array_equal(a["state_probs"], b["state_probs"]) and a["omega"] == b["omega"]  # ... the same F2, F3
    assert dagger.controller.retreat_fill == stop.controller.retreat_fill == 0.93
    assert get_method("ehil_fill_dagger").training_stages[-2:] == ("aggregate_fill", "train_fill_dagger")


def test_the_second_round_variant_is_ehil_fill_reckon_on_its_own_network(dagger_bundle, tmp_path):
    r2, reckon = get_method("ehil_fill_reckon_dagger2"), get_method("ehil_fill_reckon")
    assert r2.networks == (*reckon.networks[:-1], "fill_dagger2") and r2.views == {"fill_dagger2": "target"}
    assert r2.training_stages == (*reckon.training_stages, "aggregate_fill2", "train_fill_dagger2")
    assert r2.rules == reckon.rules  # the same rules, another fill network
    params = r2.params()
    assert params["method.class"] == "FillPacedEhil" and params["method.networks"].endswith("fill_dagger2")
    with pytest.raises(BundleError, match="fill_dagger2"):  # a bundle without its network is refused by name
        load_bundle(dagger_bundle / "bundle", methods=["ehil_fill_reckon_dagger2"])


def test_the_third_round_variant_is_ehil_fill_lead_on_its_own_network(dagger_bundle):
    name, network = "ehil_fill_lead_dagger3", "fill_dagger3"
    later, before = get_method(name), get_method("ehil_fill_lead")
    assert later.networks == (*before.networks[:-1], network) and later.views == {network: "target"}
    assert later.training_stages == (*before.training_stages, "aggregate_fill3", "train_fill_dagger3")
    assert later.rules == before.rules
    with pytest.raises(BundleError, match=network):  # a bundle without its network is refused by name
        load_bundle(dagger_bundle / "bundle", methods=[name])


def test_a_bundle_with_a_bad_fill_dagger_stop_is_refused_by_field(dagger_bundle, tmp_path):
    b = tmp_path / "b"
    shutil.copytree(dagger_bundle / "bundle", b)
    m = json.loads((b / "manifest.json").read_text())
    m["method_configs"]["ehil_fill_dagger"]["fill_network"] = "fill_dagger7"
    m["manifest_digest"] = manifest_digest(m)
    (b / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(BundleError, match=r"method_configs\.ehil_fill_dagger': method ehil_fill_dagger: fill_network "
                                          r"'fill_dagger7'"):
        load_bundle(b, methods=["ehil_fill_dagger"])
    load_bundle(b, methods=["ehil_fill_stop"])  # ehil_fill_stop's own config is untouched


def test_offline_evaluation_runs_each_network_once_however_many_variants_share_it():
    methods = known_methods()
    kept = [m.name for m in distinct_predictions(methods)]
    # The first method of each fill network, in known_methods' order; the other presets predict the same column.
    assert kept == ["ehil", "bc", "ehil_target_view", "ehil_fill_stop", "ehil_fill_dagger", "ehil_fill_lead",
                    "ehil_fill_ends_pour_dagger3", "ehil_fill_ends_pour", "ehil_fill_tilt_on"]
    # Every network is still run: the kept methods' networks are all the methods'.
    assert networks_of(kept) == networks_of(methods)
    assert [m.name for m in distinct_predictions(["ehil_fill_stream_tilt", "ehil"])] == ["ehil_fill_stream_tilt", "ehil"]


def test_a_round_with_no_frame_near_the_top_scores_no_reading_instead_of_nan():
    """A round whose kept frames are all below the top (a smoke round, a short pour) has no reading to
    score there: the two figures are left out, and the document is plain JSON (no NaN)."""
    from ehil.evaluation.aggregate import summarise

    records = pd.DataFrame({"success": [True, False], "case": ["empty", "empty"], "failure_causes": ["", "overflow"]})
    low = pd.DataFrame({"fill": [0.2, 0.5, 0.7], "fill_reading": [0.25, 0.5, 0.65]})
    s = summarise(records, low, top=0.8)
    assert s["frames_above_top"] == 0 and "reading_bias_pts_above_top" not in s
    json.dumps(s, allow_nan=False)  # no NaN anywhere
    high = pd.concat([low, pd.DataFrame({"fill": [0.85, 0.9], "fill_reading": [0.83, 0.93]})])
    s = summarise(records, high, top=0.8)
    assert s["reading_bias_pts_above_top"] == pytest.approx(0.5) and s["reading_mae_pts_above_top"] == pytest.approx(2.5)
