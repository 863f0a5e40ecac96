"""A round of data aggregation for the fill network (method ehil_fill_dagger, issue 12): the
rollouts' plan and what they keep, the frames they write as the runtime reads them, their place in
the training set, train_fill_dagger, and the method in the bundle beside ehil_fill_stop."""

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
from ehil.evaluation.aggregate import collect, kept_frames, plan_rollouts, summarise
from ehil.evaluation.online import plan_trials
from ehil.policy.methods import get_method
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
    plain, joined = PouringDataModule(*args), PouringDataModule(*args, aggregated_dir=view_cfg.train.fill_dagger.rollouts.out_dir)
    plain.setup(), joined.setup()
    assert len(joined.train_set) == len(plain.train_set) + 7 and len(joined.val_set) == len(plain.val_set)
    x, y = joined.train_set[len(joined.train_set) - 1]
    assert x.shape == (3, 25, 36) and float(y) == pytest.approx(0.9)
    bad = PouringDataModule(*args, aggregated_dir=write_rollouts(tmp_path / "no_fill", 3, columns=("sample", "trial_id")))
    with pytest.raises(ValueError, match=r"no_fill/index.parquet: no column 'fill'"):
        bad.setup()
    short = write_rollouts(tmp_path / "short", 3)
    np.save(short / "frames.npy", np.zeros((2, 25, 36, 3), np.uint8))
    with pytest.raises(ValueError, match=r"short/index.parquet: its 3 rows .* do not index the 2 frames"):
        PouringDataModule(*args, aggregated_dir=short).setup()


def test_train_fill_dagger_starts_from_the_fill_network_and_keeps_its_stop(view_cfg):
    from ehil.models import io
    from ehil.training import stages

    cfg = view_cfg
    with pytest.raises(FileNotFoundError, match="fill/model.pt"):
        stages.train_fill_dagger(cfg, fast_dev_run=True)  # it starts from train_fill's network
    stages.train_phase(cfg, fast_dev_run=True)
    stages.train_state_target(cfg, fast_dev_run=True)
    fill, _, fill_path = stages.train_fill(cfg, fast_dev_run=True)
    before = {k: v.clone() for k, v in fill.state_dict().items()}
    net, trainer, path = stages.train_fill_dagger(cfg, fast_dev_run=True)
    assert trainer.global_step == 1 and path.parent.name == "fill_dagger"
    _, doc = io.load(path)
    _, fill_doc = io.load(fill_path)
    assert doc["kind"] == "fill" and doc["initialised_from"] == "fill" and doc["view"] == fill_doc["view"]
    assert (doc["retreat_fill"], doc["overshoot"]) == (fill_doc["retreat_fill"], fill_doc["overshoot"])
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


def test_a_bundle_with_a_bad_fill_dagger_stop_is_refused_by_field(dagger_bundle, tmp_path):
    b = tmp_path / "b"
    shutil.copytree(dagger_bundle / "bundle", b)
    m = json.loads((b / "manifest.json").read_text())
    m["models"]["fill_dagger"]["retreat_fill"] = 2.0
    m["manifest_digest"] = manifest_digest(m)
    (b / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(BundleError, match=r"models\.fill_dagger\.retreat_fill' is 2\.0"):
        load_bundle(b, methods=["ehil_fill_dagger"])
    load_bundle(b, methods=["ehil_fill_stop"])  # ehil_fill_stop's own network and fields are untouched
