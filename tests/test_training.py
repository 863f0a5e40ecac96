"""Lightning training of each hierarchy on a tiny labelled dataset."""

import pytest
import torch
from omegaconf import OmegaConf

from ehil.models import io
from ehil.training import stages
from ehil.training.data import PouringDataModule
from ehil.training.modules import ClassifierModule


@pytest.fixture(scope="module")
def train_cfg(dataset, smoke_cfg, tmp_path_factory):
    from conftest import smoke_training_cfg

    return smoke_training_cfg(dataset, smoke_cfg, tmp_path_factory.mktemp("train"))


def test_each_hierarchy_trains_with_fast_dev_run(train_cfg):
    for name in ("train_phase", "train_state", "train_action", "train_bc"):
        net, trainer, path = stages.STAGES[name](train_cfg, fast_dev_run=True)
        assert trainer.global_step == 1, name
        loaded, doc = io.load(path)
        assert doc["kind"] == name.removeprefix("train_")
        for a, b in zip(loaded.state_dict().values(), net.state_dict().values()):
            assert torch.equal(a, b)


def test_a_small_fixed_batch_is_overfitted(train_cfg):
    torch.manual_seed(0)
    dm = PouringDataModule(train_cfg.data.ingest.out_dir, train_cfg.data.label.out_dir, "state", frame_stride=8)
    dm.setup()
    x, y = next(iter(torch.utils.data.DataLoader(dm.train_set, 16, shuffle=True)))
    module = ClassifierModule(io.build("state", OmegaConf.to_container(train_cfg.model), 8), lr=3e-3)
    opt = module.configure_optimizers()
    module.train()
    losses = []
    for _ in range(60):
        loss = torch.nn.functional.cross_entropy(module(x), y)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert losses[-1] < losses[0] / 20, (losses[0], losses[-1])


def test_state_training_starts_from_phase_weights_and_action_training_leaves_f_untouched(train_cfg):
    phase, _, _ = stages.train_phase(train_cfg, fast_dev_run=True)
    cfg = OmegaConf.merge(train_cfg, {"train": {"epochs": {"state": 0}}})  # initialise, train nothing
    state, _, path = stages.train_state(cfg)
    assert io.load(path)[1]["initialised_from_phase"] > 0
    for k, v in phase.trunk.state_dict().items():
        assert torch.equal(state.trunk.state_dict()[k], v), k
    before = {k: v.clone() for k, v in io.load(stages.model_path(train_cfg, "state"))[0].state_dict().items()}
    action, trainer, _ = stages.train_action(train_cfg)
    assert trainer.global_step > 0
    # F3 trains on f(.) features computed once, without a graph back into f(.) ...
    state_net = io.load(stages.model_path(train_cfg, "state"))[0]
    feats, _ = stages.action_features(train_cfg, state_net, "train", 8)
    assert not feats.requires_grad and feats.grad_fn is None
    # ... and its optimiser holds F3's parameters only.
    optimised = {id(p) for g in trainer.optimizers[0].param_groups for p in g["params"]}
    assert optimised == {id(p) for p in action.parameters()}
    after = io.load(stages.model_path(train_cfg, "state"))[0].state_dict()
    assert all(torch.equal(before[k], after[k]) for k in before)
    assert sum(p.numel() for p in action.parameters()) < sum(p.numel() for p in state.parameters())


def test_a_finished_training_run_again_trains_nothing_and_a_changed_one_starts_over(train_cfg):
    cfg = OmegaConf.merge(train_cfg, {"train": {"checkpoints_dir": train_cfg.train.checkpoints_dir + "_resume",
                                                "epochs": {"phase": 2}}})
    _, first, _ = stages.train_phase(cfg)
    steps_per_epoch = first.global_step // 2
    # Run again when finished: nothing trains, and the stage still reports its train and validation metrics.
    _, again, _ = stages.train_phase(cfg)
    assert again.global_step == 2 * steps_per_epoch
    assert {"val_loss", "val_acc", "train_loss", "train_acc"} <= set(again.callback_metrics)
    assert float(again.callback_metrics["train_loss"]) == float(first.callback_metrics["train_loss"])
    # Fewer epochs (a different cosine schedule): a new run, not a crash on the longer one's checkpoint.
    _, fewer, _ = stages.train_phase(OmegaConf.merge(cfg, {"train": {"epochs": {"phase": 1}}}))
    assert fewer.global_step == steps_per_epoch and fewer.current_epoch == 1
    # Another hierarchy's epochs are not this one's run.
    assert stages.run_key(cfg, "train_phase", "d") == stages.run_key(
        OmegaConf.merge(cfg, {"train": {"epochs": {"state": 99}}}), "train_phase", "d")
    assert stages.run_key(cfg, "train_phase", "d") != stages.run_key(
        OmegaConf.merge(cfg, {"train": {"epochs": {"phase": 3}}}), "train_phase", "d")


def test_training_is_reproducible_for_a_seed(train_cfg):
    runs = []
    for i in range(2):
        cfg = OmegaConf.merge(train_cfg, {"train": {"checkpoints_dir": f"{train_cfg.train.checkpoints_dir}_seed{i}",
                                                    "epochs": {"phase": 1}}})
        net, _, _ = stages.train_phase(cfg)
        runs.append({k: v.clone() for k, v in net.state_dict().items()})
    assert all(torch.equal(runs[0][k], runs[1][k]) for k in runs[0])


def test_the_fill_networks_channel_order_augmentation_permutes_colours_and_leaves_other_trainings_draws(train_cfg):
    import numpy as np

    from ehil.training.data import FrameDataset

    rng = np.random.default_rng(0)
    frames = rng.integers(0, 256, (32, 8, 8, 3), dtype=np.uint8)
    targets = np.zeros(32, np.float32)
    plain = {"brightness": 0.0, "contrast": 0.0}
    # Always permuted, no other change: each frame's channels are its own, in some order, and not always in order.
    permuted = FrameDataset(frames, targets, {**plain, "permute_channels": 1.0})
    reference = FrameDataset(frames, targets, plain)
    orders = set()
    torch.manual_seed(0)
    for i in range(len(frames)):
        x, ref = permuted[i][0], reference[i][0]
        match = [next(j for j in range(3) if torch.allclose(x[c], ref[j])) for c in range(3)]
        assert sorted(match) == [0, 1, 2]
        orders.add(tuple(match))
    assert len(orders) > 1
    # Unset, it draws nothing: the same augmentation stream as before the setting existed.
    a = {"brightness": 0.2, "contrast": 0.2, "color": 0.1, "shift_px": 2}
    torch.manual_seed(1)
    without = torch.stack([FrameDataset(frames, targets, a)[i][0] for i in range(8)])
    torch.manual_seed(1)
    zero = torch.stack([FrameDataset(frames, targets, {**a, "permute_channels": 0.0})[i][0] for i in range(8)])
    assert torch.equal(without, zero)
    # train_fill and train_fill_dagger read it on top of every training's augmentation; the others do not.
    assert stages.fill_augment(train_cfg)["permute_channels"] == train_cfg.train.fill.augment.permute_channels
    assert "permute_channels" not in train_cfg.train.augment


def test_the_camera_pose_augmentation_moves_turns_and_zooms_the_picture(train_cfg):
    from ehil.training.data import camera_pose

    x = torch.zeros(3, 40, 60)
    x[:, 16:24, 26:34] = 1.0  # an 8x8 square in the middle
    assert torch.allclose(camera_pose(x, {}), x, atol=1e-6)  # no setting: the same picture
    torch.manual_seed(0)
    moved = [camera_pose(x, {"shift": 0.2}) for _ in range(20)]
    centres = [(m[0].sum(0) * torch.arange(60)).sum() / m[0].sum() for m in moved]
    assert max(centres) - min(centres) > 6  # moved sideways by up to a fifth of each way ...
    assert all(abs(float(m[0].sum()) - 64) < 1 for m in moved)  # ... the square whole, not resized
    assert float(camera_pose(x, {"zoom": [0.8, 0.8]})[0].sum()) == pytest.approx(64 * 0.64, rel=0.05)  # zoomed out
    turned = camera_pose(x, {"rotate_deg": 45, "zoom": [1.0, 1.0]})  # some angle up to 45 degrees: still a square
    assert float(turned[0].sum()) == pytest.approx(64, rel=0.05) and float(turned[0, 20, 30]) == pytest.approx(1.0)
    # Only train_fill_dagger3 reads it (train.fill_dagger3.augment), on top of the fill network's augmentation,
    # beside a real camera's pipeline (its JPEG and noise: ehil.training.data.CameraPipeline).
    own = OmegaConf.to_container(train_cfg.train.fill_dagger3.augment)
    assert set(own) == {"camera", "jpeg", "noise"}
    assert stages.round_augment(train_cfg, "fill_dagger3") == {**stages.fill_augment(train_cfg), **own}
    # Round 4 (drawn scenes) trains as round 3 did, as the laboratory's round that decided it.
    assert stages.round_augment(train_cfg, "fill_dagger4") == stages.round_augment(train_cfg, "fill_dagger3")
    assert stages.round_augment(train_cfg, "fill_dagger5") == stages.round_augment(train_cfg, "fill_dagger3")  # and round 5
    for other in (stages.round_augment(train_cfg, "fill_dagger2"), stages.fill_augment(train_cfg)):
        assert not {"camera", "jpeg", "noise"} & set(other)


def test_a_restored_training_keeps_every_epochs_curves(train_cfg, tmp_path):
    from ehil.training.cli import curve_series

    cfg = OmegaConf.merge(train_cfg, {"train": {"out_dir": str(tmp_path / "models"),
                                                "checkpoints_dir": str(tmp_path / "ckpt"), "epochs": {"phase": 2}}})
    _, first, _ = stages.train_phase(cfg)
    history, restored = stages.epoch_history(first)
    assert restored == 0 and [h["epoch"] for h in history] == [0, 1]
    # each epoch's entry holds that epoch's figures: the last one's are what the training ended with
    assert history[-1]["metrics"]["train_loss"] == pytest.approx(float(first.callback_metrics["train_loss"]))
    assert history[0]["metrics"]["val_loss"] != history[1]["metrics"]["val_loss"]
    _, again, _ = stages.train_phase(cfg)  # its finished checkpoint: no epoch runs in this process
    history2, restored2 = stages.epoch_history(again)
    assert restored2 == 2 and history2 == history
    series = curve_series(history2)  # the curves: both epochs, not the one point this process validated
    assert {"train_loss", "train_acc", "val_loss", "val_acc"} <= set(series)
    assert all(xs == [1, 2] for xs, _ in series.values())
    assert series["val_loss"][1][-1] == pytest.approx(float(again.callback_metrics["val_loss"]))


def test_the_epochs_a_checkpoint_restored_are_logged_to_the_new_run(tmp_path):
    import mlflow

    from ehil.training.cli import log_history

    client = mlflow.MlflowClient(tracking_uri=f"sqlite:///{tmp_path / 'mlflow.db'}")
    run = client.create_run(client.create_experiment("curves"))
    history = [{"epoch": e, "step": 9 + 10 * e, "metrics": {"train_loss": 1.0 / (e + 1), "val_loss": 2.0 / (e + 1),
                                                           "lr-Adam": 0.1}} for e in range(3)]
    log_history(run.info.run_id, history, client)
    got = sorted((m.step, m.value) for m in client.get_metric_history(run.info.run_id, "val_loss"))
    assert got == [(9, 2.0), (19, 1.0), (29, pytest.approx(2.0 / 3))]
    assert sorted(m.value for m in client.get_metric_history(run.info.run_id, "epoch")) == [0.0, 1.0, 2.0]
    assert "lr-Adam" not in client.get_run(run.info.run_id).data.metrics  # only what the curves draw


def test_the_memory_format_and_gpu_precision_keys_leave_the_cpu_default_and_its_checkpoints(train_cfg, monkeypatch):
    bare = OmegaConf.create(OmegaConf.to_container(train_cfg))
    del bare.train["memory_format"], bare.train["gpu_precision"]
    # At their defaults the keys train as before they existed, and resume the same checkpoints.
    assert stages.run_key(train_cfg, "train_state", "d") == stages.run_key(bare, "train_state", "d")
    nhwc = OmegaConf.merge(train_cfg, {"train": {"memory_format": "channels_last"}})
    assert stages.run_key(nhwc, "train_state", "d") != stages.run_key(train_cfg, "train_state", "d")
    with pytest.raises(ValueError, match=r"train.memory_format: 'nchw' is not one of"):
        stages.memory_format(OmegaConf.merge(train_cfg, {"train": {"memory_format": "nchw"}}))
    # The GPU precision applies where a CUDA GPU trains, never on the CPU.
    amp = OmegaConf.merge(train_cfg, {"train": {"gpu_precision": "bf16-mixed"}, "trainer": {"accelerator": "auto"}})
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert stages.precision(amp) == {} and not stages.on_cuda(amp)
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    assert stages.precision(amp) == {"precision": "bf16-mixed"} and stages.on_cuda(amp)
    assert stages.precision(OmegaConf.merge(amp, {"trainer": {"accelerator": "cpu"}})) == {}
    assert stages.precision(train_cfg) == {}


def test_a_channels_last_training_is_the_contiguous_one_to_rounding(train_cfg):
    nets = {}
    for fmt in ("contiguous", "channels_last"):
        cfg = OmegaConf.merge(train_cfg, {"train": {"checkpoints_dir": f"{train_cfg.train.checkpoints_dir}_{fmt}",
                                                    "out_dir": f"{train_cfg.train.out_dir}_{fmt}",
                                                    "memory_format": fmt, "epochs": {"phase": 3}}})
        net, trainer, path = stages.train_phase(cfg)
        assert trainer.global_step >= 3
        convs = [m.weight for m in net.modules() if isinstance(m, torch.nn.Conv2d)]
        assert convs and all(w.is_contiguous(memory_format=getattr(torch, fmt if fmt == "channels_last"
                                                                   else "contiguous_format")) for w in convs)
        nets[fmt] = io.load(path)[0].state_dict()
    a, b = nets["contiguous"], nets["channels_last"]
    assert a.keys() == b.keys()
    # The kernels sum in another order: the same network, not the same bits.
    for k in a:
        assert torch.allclose(a[k].float(), b[k].float(), rtol=1e-3, atol=1e-4), k
