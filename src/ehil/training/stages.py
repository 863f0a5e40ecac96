"""The training stages (Algorithm 1): F1, then F2 initialised from F1, then F3 on
the features of F2's f(.) computed once; and the BC baseline end to end. ``train_state_target``
trains a second F2, from F1 as well, on the target's view (``data.target_view``), for the
method ehil_target_view; ``train_fill`` the fill network on that view, from that F2's trunk, for
the method ehil_fill_stop; ``train_fill_dagger`` that network again after a round of data
aggregation (``ehil.evaluation.aggregate``'s frames), for the method ehil_fill_dagger.

Each stage runs inside an MLflow run (``ehil.tracking.stage_run``); Lightning's
MLFlowLogger writes the per-epoch metrics into that same run. Checkpoints live
under ``train.checkpoints_dir/<stage>/<key>``, the key hashing the config and the
data, so a stopped training resumes from ``last.ckpt`` and a changed one starts over.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import random
from pathlib import Path

import lightning as L
import numpy as np
import pandas as pd
import torch
from hydra.utils import instantiate
from lightning.pytorch.callbacks import ModelCheckpoint
from omegaconf import OmegaConf
from torch.utils.data import DataLoader, TensorDataset

from ehil import vocabulary
from ehil.config import paths, to_dict
from ehil.data.ingest import check_aligned, load_frames
from ehil.models import io
from ehil.models.inference import embed_frames
from ehil.tracking import digest_files, tracking_uri
from ehil.training.data import PouringDataModule
from ehil.training.modules import ClassifierModule, FillModule, RegressionModule

OMEGA_SCALE = 0.1  # rad/s: F3's outputs are O(1) in these units
THETA_SCALE = 1.0  # rad


def is_rank_zero() -> bool:
    return all(int(os.environ.get(v, "0")) == 0 for v in ("RANK", "LOCAL_RANK", "NODE_RANK"))


def save_model(path, net, kind, cfg, model_cfg: dict | None = None, **extra):
    """Write the trained network (rank zero only: DDP's other processes hold the same weights) with
    the model config that rebuilds it (default: ``cfg.model``)."""
    if is_rank_zero():
        io.save(path, net, kind, to_dict(cfg.model) if model_cfg is None else model_cfg, int(cfg.data.label.n_states),
                **extra)
    return Path(path)


def model_path(cfg, kind: str) -> Path:
    return vocabulary.model_path(paths(cfg)["models"], kind)


def run_key(cfg, stage: str, data_hash: str) -> str:
    """The checkpoints' folder of one training: every setting that changes it, its own epoch count
    included (the cosine schedule spans the epochs), so a changed config starts a new run and only
    an interrupted identical one resumes."""
    relevant = {k: to_dict(cfg[k]) for k in ("model", "train", "trainer", "data") if k in cfg}
    if stage not in VIEW_STAGES:  # a view only these read
        relevant.get("data", {}).pop("target_view", None)
    for key, readers in OWN_SETTINGS.items():  # a network's own settings: in its trainings' keys alone
        if stage not in readers:
            relevant.get("train", {}).pop(key, None)
    for key, default in TRAIN_DEFAULTS.items():  # settings added since: at their default, the keys are as before
        if relevant["train"].get(key, default) == default:
            relevant["train"].pop(key, None)
    epochs = relevant["train"].pop("epochs", {}) or {}
    relevant["train"]["epochs"] = epochs.get(stage.removeprefix("train_"))  # not the other hierarchies'
    relevant["seed"] = cfg.seed
    if stage in LABORATORY_SETTINGS:  # its own settings are the laboratory's (no product training reads them)
        relevant[LABORATORY_SETTINGS[stage]] = to_dict(cfg.laboratory[LABORATORY_SETTINGS[stage]])
    blob = json.dumps({"stage": stage, "cfg": relevant, "data": data_hash}, sort_keys=True, default=str)
    return hashlib.md5(blob.encode()).hexdigest()[:12]


# The trainings that read the target's view.
VIEW_STAGES = ("train_state_target", "train_fill", "train_fill_dagger", "train_fill_dagger2", "train_fill_dagger3",
               "train_fill_dagger4", "train_fill_dagger5")
# train.<key> -> the trainings that read it (the fill network's round of aggregation starts from it)
OWN_SETTINGS = {"fill": ("train_fill", "train_fill_dagger", "train_fill_dagger2", "train_fill_dagger3",
                         "train_fill_dagger4", "train_fill_dagger5"),
                "fill_dagger": ("train_fill_dagger",), "fill_dagger2": ("train_fill_dagger2",),
                "fill_dagger3": ("train_fill_dagger3",), "fill_dagger4": ("train_fill_dagger4",),
                "fill_dagger5": ("train_fill_dagger5",)}


# The laboratory's trainings -> their settings' block under ``laboratory`` (in their checkpoints' keys)
LABORATORY_SETTINGS = {"train_act": "act", "train_bc_long_horizon": "bc_long_horizon"}


# train.<key>: the value that trains as the code did before the key existed (run_key leaves it out there)
TRAIN_DEFAULTS = {"memory_format": "contiguous", "gpu_precision": None}
MEMORY_FORMATS = {"contiguous": torch.contiguous_format, "channels_last": torch.channels_last}


def on_cuda(cfg) -> bool:
    """Whether the configured Trainer trains on a CUDA GPU: its accelerator allows one and one is there."""
    return str(cfg.trainer.get("accelerator", "cpu")) in ("auto", "gpu", "cuda") and torch.cuda.is_available()


def memory_format(cfg) -> torch.memory_format:
    name = str(cfg.train.get("memory_format", "contiguous"))
    if name not in MEMORY_FORMATS:
        raise ValueError(f"train.memory_format: {name!r} is not one of {tuple(MEMORY_FORMATS)}")
    return MEMORY_FORMATS[name]


def precision(cfg) -> dict:
    """The Trainer's precision where it is not ``trainer.precision``: ``train.gpu_precision`` on a CUDA GPU."""
    gpu_precision = cfg.train.get("gpu_precision")
    return {"precision": str(gpu_precision)} if gpu_precision and on_cuda(cfg) else {}


def bc_horizon_frames(cfg) -> int:
    return int(round(float(cfg.train.bc_horizon_s) * int(cfg.data.ingest.fps)))


def datamodule(cfg, target: str, phases=None, augment: bool = True, dataset=None) -> PouringDataModule:
    """The frames of ``dataset`` (default: the ingested whole frames) with the labels' ``target``."""
    p = paths(cfg)
    t = cfg.train
    return PouringDataModule(p["dataset"] if dataset is None else dataset, p["labels"], target, t.batch_size,
                             t.num_workers, t.frame_stride,
                             to_dict(t.augment) if augment else None, phases, int(cfg.seed),
                             horizon_frames=bc_horizon_frames(cfg), pin_memory=on_cuda(cfg),
                             chunk=int(cfg.laboratory.act.network.chunk) if target == "tilt_chunk" else 0)


class ResumeExactly(L.Callback):
    """What a checkpoint needs besides Lightning's own state for a resumed training to equal an
    uninterrupted one: the random states (torch's, which the augmentation draws from; numpy's;
    Python's) and the shuffling generator's, as they were when the checkpoint was written; the
    epoch's metrics, so that a finished training run again still reports them; and every epoch's
    metrics so far (``history``), so that a resumed or restored training's curves and MLflow run
    show the whole training, not only the epochs this process ran. Stored as tensors and plain
    numbers (checkpoints load with weights_only)."""

    KEY = "ehil_resume"

    def __init__(self, generator: torch.Generator):
        self.generator = generator
        self.restored_metrics: dict[str, float] = {}
        # One entry per epoch: {"epoch": 0-based, "step": the global step Lightning logs its end at,
        # "metrics": {name: value}}. The first ``restored_epochs`` came from the checkpoint.
        self.history: list[dict] = []
        self.restored_epochs = 0

    def on_save_checkpoint(self, trainer, pl_module, checkpoint) -> None:
        mt = np.random.get_state()
        metrics = {k: float(v) for k, v in trainer.callback_metrics.items()}
        epoch = int(trainer.current_epoch)  # a save at an epoch's end: the top-k file and last.ckpt both
        self.history = [h for h in self.history if h["epoch"] != epoch] + [
            {"epoch": epoch, "step": max(int(trainer.global_step) - 1, 0), "metrics": metrics}]
        checkpoint[self.KEY] = {
            "torch": torch.get_rng_state(), "shuffle": self.generator.get_state(),
            "numpy": {"keys": torch.from_numpy(mt[1].astype(np.int64)), "pos": int(mt[2]), "has_gauss": int(mt[3]),
                      "cached_gaussian": float(mt[4])},
            "python": [list(random.getstate()[1]), random.getstate()[0]],
            "metrics": metrics,
            "history": [dict(h, metrics=dict(h["metrics"])) for h in self.history],
        }

    def on_load_checkpoint(self, trainer, pl_module, checkpoint) -> None:
        # Before the data loaders draw their first batch: restore what the run had drawn so far.
        state = checkpoint.get(self.KEY)
        if state is None:
            return
        torch.set_rng_state(state["torch"])
        self.generator.set_state(state["shuffle"])
        n = state["numpy"]
        np.random.set_state(("MT19937", n["keys"].numpy().astype(np.uint32), n["pos"], n["has_gauss"],
                             n["cached_gaussian"]))
        random.setstate((state["python"][1], tuple(state["python"][0]), None))
        self.restored_metrics = dict(state["metrics"])
        # A checkpoint written before the history was kept has none: its curves show this run's epochs.
        self.history = [dict(h, metrics=dict(h["metrics"])) for h in state.get("history", [])]
        self.restored_epochs = len(self.history)


def epoch_history(trainer) -> tuple[list[dict], int]:
    """A fitted trainer's per-epoch metrics (``ResumeExactly.history``) and how many of those epochs
    a checkpoint restored; ([], 0) for a trainer without checkpoints (``fast_dev_run``)."""
    for callback in trainer.callbacks:
        if isinstance(callback, ResumeExactly):
            return callback.history, callback.restored_epochs
    return [], 0


def fit(cfg, stage: str, module: L.LightningModule, data, epochs: int, data_hash: str, run_id: str | None,
        fast_dev_run: bool = False, generator: torch.Generator | None = None) -> L.Trainer:
    """Train with the configured Trainer; resume from this stage's last checkpoint when one exists
    (``generator``: the training data's shuffling generator, restored with it)."""
    ckpt_dir = Path(cfg.train.checkpoints_dir) / stage / run_key(cfg, stage, data_hash)
    resume = ResumeExactly(data.generator if generator is None else generator)
    callbacks = [] if fast_dev_run else [resume, ModelCheckpoint(
        dirpath=ckpt_dir, filename="epoch{epoch:03d}", save_last=True, monitor="val_loss", save_top_k=1,
        auto_insert_metric_name=False)]
    logger = False
    if run_id is not None:
        # Imported here: Lightning's MLFlowLogger reads MLFLOW_TRACKING_URI when it is imported.
        from lightning.pytorch.loggers import MLFlowLogger

        logger = MLFlowLogger(tracking_uri=tracking_uri(), run_id=run_id, experiment_name=cfg.mlflow.experiment)
    fmt = memory_format(cfg)
    if fmt is not torch.contiguous_format:  # the weights here, each image batch in the module's steps
        module.net.to(memory_format=fmt)
        module.memory_format = fmt
    trainer = instantiate(cfg.trainer, max_epochs=int(epochs), callbacks=callbacks, logger=logger,
                          default_root_dir=str(ckpt_dir), fast_dev_run=fast_dev_run,
                          enable_checkpointing=not fast_dev_run, **precision(cfg))
    last = ckpt_dir / "last.ckpt"
    kwargs = {"datamodule": data} if isinstance(data, L.LightningDataModule) else {
        "train_dataloaders": data[0], "val_dataloaders": data[1]}
    trainer.fit(module, ckpt_path=str(last) if last.is_file() and not fast_dev_run else None, **kwargs)
    if not fast_dev_run and "val_loss" not in trainer.callback_metrics:
        # Resumed from a finished training: no epoch ran, so validate once to report its metrics.
        trainer.validate(module, **({"datamodule": data} if "datamodule" in kwargs else {"dataloaders": data[1]}),
                         verbose=False)
        for k, v in resume.restored_metrics.items():  # the train metrics of its last epoch
            trainer.callback_metrics.setdefault(k, torch.tensor(v))
    return trainer


def seeded(stage):
    """Seed everything before the stage builds its network: initial weights, shuffling, augmentation."""
    @functools.wraps(stage)
    def run(cfg, *args, **kwargs):
        L.seed_everything(int(cfg.seed), workers=True)
        return stage(cfg, *args, **kwargs)
    return run


@seeded
def train_phase(cfg, data_hash: str = "", run_id: str | None = None, fast_dev_run: bool = False):
    n = int(cfg.data.label.n_states)
    net = io.build("phase", to_dict(cfg.model), n)
    module = ClassifierModule(net, float(cfg.train.lr), float(cfg.train.weight_decay), str(cfg.train.lr_schedule))
    trainer = fit(cfg, "train_phase", module, datamodule(cfg, "phase"), cfg.train.epochs.phase, data_hash, run_id, fast_dev_run)
    path = save_model(model_path(cfg, "phase"), net, "phase", cfg)
    return net, trainer, path


def _train_f2(cfg, kind: str, dataset, data_hash: str, run_id: str | None, fast_dev_run: bool, **extra):
    """An F2 (saved as ``kind``) on the frames of ``dataset``, initialised from F1."""
    n = int(cfg.data.label.n_states)
    phase, _ = io.load(model_path(cfg, "phase"))
    net = io.build("state", to_dict(cfg.model), n)
    copied = net.init_from_phase(phase)  # F2 starts from F1's feature extractor
    module = ClassifierModule(net, float(cfg.train.lr), float(cfg.train.weight_decay), str(cfg.train.lr_schedule))
    trainer = fit(cfg, f"train_{kind}", module, datamodule(cfg, "state", dataset=dataset), cfg.train.epochs[kind],
                  data_hash, run_id, fast_dev_run)
    path = save_model(model_path(cfg, kind), net, "state", cfg, initialised_from_phase=len(copied), **extra)
    return net, trainer, path


@seeded
def train_state(cfg, data_hash: str = "", run_id: str | None = None, fast_dev_run: bool = False):
    return _train_f2(cfg, "state", None, data_hash, run_id, fast_dev_run)


@seeded
def train_state_target(cfg, data_hash: str = "", run_id: str | None = None, fast_dev_run: bool = False):
    """F2 on the target's view: the box of each frame ``data.target_view`` names, at its resolution.
    The network's document carries the view, so the bundle crops the camera's frame the same way."""
    v = cfg.data.target_view
    dataset = stage_dataset(cfg, "train_state_target")
    check_aligned(paths(cfg)["dataset"], dataset)
    view = {"name": "target", "box": [float(b) for b in v.box], "resize": [int(r) for r in v.resolution]}
    return _train_f2(cfg, "state_target", dataset, data_hash, run_id, fast_dev_run, view=view)


def stage_dataset(cfg, stage: str) -> Path:
    """The dataset whose frames a training stage reads (its data hash fingerprints them)."""
    return Path(cfg.data.target_view.out_dir) if stage in VIEW_STAGES else paths(cfg)["dataset"]


def fill_augment(cfg) -> dict:
    """The fill network's augmentation: every training's (``train.augment``) and its own (``train.fill.augment``)."""
    return {**to_dict(cfg.train.augment), **to_dict(cfg.train.fill.get("augment") or {})}


def round_augment(cfg, network: str) -> dict:
    """A round of aggregation's augmentation: the fill network's (``fill_augment``) and the round's
    own (``train.<network>.augment``), where it has one."""
    return {**fill_augment(cfg), **to_dict(cfg.train[network].get("augment") or {})}


@seeded
def train_fill(cfg, data_hash: str = "", run_id: str | None = None, fast_dev_run: bool = False):
    """The fill network of method ehil_fill_stop: V / V_all of the target from its view, the trunk
    initialised from the target-view F2's (it already reads the fill there), trained on every
    phase's frames. Its document carries the view it reads."""
    f = cfg.train.fill
    dataset = stage_dataset(cfg, "train_fill")
    check_aligned(paths(cfg)["dataset"], dataset)
    init, init_doc = io.load(model_path(cfg, str(f.init_from)))
    view = init_doc.get("view")
    if not view:
        raise ValueError(f"{model_path(cfg, str(f.init_from))}: the network's document names no view; train.fill.init_from "
                         f"must be a network trained on the target's view (state_target)")
    net = io.build("fill", to_dict(cfg.model), int(cfg.data.label.n_states))
    net.trunk.load_state_dict(init.trunk.state_dict())
    t = cfg.train
    data = PouringDataModule(dataset, paths(cfg)["labels"], "fill", t.batch_size, t.num_workers, int(f.frame_stride),
                             fill_augment(cfg), None, int(cfg.seed), pin_memory=on_cuda(cfg))
    module = FillModule(net, float(f.lr), float(t.weight_decay), str(t.lr_schedule), float(f.top_fill),
                        float(f.top_weight))
    trainer = fit(cfg, "train_fill", module, data, t.epochs.fill, data_hash, run_id, fast_dev_run)
    path = save_model(model_path(cfg, "fill"), net, "fill", cfg, view=view, initialised_from=str(f.init_from))
    return net, trainer, path


def _train_fill_round(cfg, network: str, data_hash: str, run_id: str | None, fast_dev_run: bool):
    """A round of data aggregation's training (config ``train.<network>``): the network named by
    ``init_from`` trained on the demonstrations' frames and on every round's aggregated frames
    (``earlier_rollouts``, then this round's ``rollouts.out_dir``), saved as ``network``."""
    f, d = cfg.train.fill, cfg.train[network]
    stage = f"train_{network}"
    dataset = stage_dataset(cfg, stage)
    check_aligned(paths(cfg)["dataset"], dataset)
    folders = [Path(p) for p in (*(d.get("earlier_rollouts") or ()), d.rollouts.out_dir)]
    init_path = model_path(cfg, str(d.init_from))
    net, doc = io.load(init_path)
    if doc.get("kind") != "fill" or not doc.get("view"):
        raise ValueError(f"{init_path}: a {doc.get('kind')!r} network; train.{network}.init_from must name a fill "
                         f"network trained on the target's view")
    net.train()  # io.load gives it in eval mode, and Lightning keeps the mode it finds (batch norm's statistics)
    t = cfg.train
    data = PouringDataModule(dataset, paths(cfg)["labels"], "fill", t.batch_size, t.num_workers, int(f.frame_stride),
                             round_augment(cfg, network), None, int(cfg.seed), aggregated_dirs=folders,
                             pin_memory=on_cuda(cfg))
    module = FillModule(net, float(d.lr), float(t.weight_decay), str(t.lr_schedule), float(f.top_fill),
                        float(f.top_weight))
    # The rollouts are part of what it read: new ones (another fill network's) start a new run.
    read = f"{data_hash}+{digest_files([p / name for p in folders for name in ('index.parquet', 'frames.npy')])}"
    trainer = fit(cfg, stage, module, data, t.epochs[network], read, run_id, fast_dev_run)
    indexes = [pd.read_parquet(p / "index.parquet", columns=["trial_id", "fill"]) for p in folders]
    index = pd.concat(indexes)
    path = save_model(model_path(cfg, network), net, "fill", cfg, view=doc["view"],
                      initialised_from=str(d.init_from), aggregated={
                          "rounds": len(folders), "rollouts": sum(int(i.trial_id.nunique()) for i in indexes),
                          "frames": int(len(index)),
                          "frames_above_top": int((index.fill >= float(f.top_fill)).sum()),
                          "method": str(d.rollouts.method)})
    return net, trainer, path


@seeded
def train_fill_dagger(cfg, data_hash: str = "", run_id: str | None = None, fast_dev_run: bool = False):
    """The fill network after one round of data aggregation (method ehil_fill_dagger): it starts as
    train_fill's network and trains on the demonstrations' frames and on the frames the controller
    visited in the world (stage aggregate_fill), each labelled with its true fill."""
    return _train_fill_round(cfg, "fill_dagger", data_hash, run_id, fast_dev_run)


@seeded
def train_fill_dagger2(cfg, data_hash: str = "", run_id: str | None = None, fast_dev_run: bool = False):
    """The fill network after a second round (method ehil_fill_reckon_dagger2): round 1's network
    trained on the demonstrations' frames and on both rounds' frames, the second round's being the
    states ehil_fill_reckon visited on round 1's network (stage aggregate_fill2). DAgger's next
    round: the learner's better controller reaches states the first round's seldom did (pours that
    stop near the brim, not past it), and every round's data stays in the set."""
    return _train_fill_round(cfg, "fill_dagger2", data_hash, run_id, fast_dev_run)


@seeded
def train_fill_dagger3(cfg, data_hash: str = "", run_id: str | None = None, fast_dev_run: bool = False):
    """The fill network after a third round (method ehil_fill_lead_dagger3): round 2's network
    trained on the demonstrations' frames and on all three rounds' frames, the third round's being
    the states ehil_fill_lead visited on round 2's network in Table IV's situations as well (stage
    aggregate_fill3): a target not empty at the start, drink or ice added while it pours. The
    earlier rounds and the demonstrations poured into empty targets alone. It alone trains on
    other camera poses too (``train.fill_dagger3.augment.camera``): on the robustness suite's
    camera_shift pours the network trained without them read the fill with a spread of 0.08-0.12
    (0.02-0.03 with the lighting changed), and the shipped variant poured 24 of 40."""
    return _train_fill_round(cfg, "fill_dagger3", data_hash, run_id, fast_dev_run)


@seeded
def train_fill_dagger4(cfg, data_hash: str = "", run_id: str | None = None, fast_dev_run: bool = False):
    """The fill network after a fourth round (the shipped method's, issue 38): round 3's network
    trained on the demonstrations' frames and on all four rounds' frames, the fourth round's being
    the states the shipped rules visited on round 3's network in drawn scenes of the design draw
    (stage aggregate_fill4): containers, drinks and colours no training scene has. The earlier
    rounds poured the training scenes alone; on the design draw the network read milk and
    cylinders worst. It trains with round 3's augmentation (``train.fill_dagger4.augment``)."""
    return _train_fill_round(cfg, "fill_dagger4", data_hash, run_id, fast_dev_run)


@seeded
def train_fill_dagger5(cfg, data_hash: str = "", run_id: str | None = None, fast_dev_run: bool = False):
    """The fill network after a fifth round (the shipped method's, issue 38): round 4's network
    trained on the demonstrations' frames and on all five rounds' frames, the fifth round's being
    the states the shipped rules visited on round 4's network in drawn bowls of the design draw
    (stage aggregate_fill5). On the design trials round 4's network read bowls 0.03 of the capacity
    above the truth on average, and the shipped method poured them least. It trains with round 3's
    augmentation (``train.fill_dagger5.augment``)."""
    return _train_fill_round(cfg, "fill_dagger5", data_hash, run_id, fast_dev_run)


@seeded
def train_hierarchy_dagger(cfg, kind: str, init_dir, out_dir, folders, epochs: int, lr: float, data_hash: str = "",
                           run_id: str | None = None, fast_dev_run: bool = False):
    """F1 (``kind`` phase) or F2 (state) after a round of data aggregation of the robot's own frames
    (the laboratory's ``ehil.evaluation.hierarchy_dagger``): the network in ``init_dir`` trained on
    the demonstrations' frames and on ``folders``' frames with their labels, saved in ``out_dir``."""
    if kind not in ("phase", "state"):
        raise ValueError(f"train_hierarchy_dagger: kind {kind!r}; DAgger relabels F1 (phase) and F2 (state)")
    folders = [Path(f) for f in folders]
    init_path = vocabulary.model_path(init_dir, kind)
    net, doc = io.load(init_path)
    net.train()  # io.load gives it in eval mode, and Lightning keeps the mode it finds (batch norm's statistics)
    t = cfg.train
    data = PouringDataModule(paths(cfg)["dataset"], paths(cfg)["labels"], kind, t.batch_size, t.num_workers,
                             t.frame_stride, to_dict(t.augment), None, int(cfg.seed), aggregated_dirs=folders,
                             pin_memory=on_cuda(cfg))
    module = ClassifierModule(net, float(lr), float(t.weight_decay), str(t.lr_schedule))
    read = f"{data_hash}+{digest_files([f / name for f in folders for name in ('index.parquet', 'frames.npy')])}"
    trainer = fit(cfg, f"dagger_{kind}", module, data, int(epochs), read, run_id, fast_dev_run)
    extra = {k: v for k, v in doc.items() if k == "initialised_from_phase"}
    path = save_model(vocabulary.model_path(out_dir, kind), net, kind, cfg, initialised_from=str(init_path),
                      aggregated={"folders": [str(f) for f in folders],
                                  "frames": int(sum(len(pd.read_parquet(f / "index.parquet", columns=["sample"]))
                                                    for f in folders))}, **extra)
    return net, trainer, path


def action_features(cfg, state_net, split: str, stride: int):
    """(features, omega) for one split: frames of the action phases, through the frozen f(.)."""
    dm = datamodule(cfg, "omega", phases=list(cfg.train.action_phases), augment=False)
    rows = dm.rows(split, stride).sort_values("sample")
    frames = load_frames(paths(cfg)["dataset"])[rows["sample"].to_numpy()]
    return embed_frames(state_net, frames), torch.from_numpy(rows.omega.to_numpy(np.float32))


@seeded
def train_action(cfg, data_hash: str = "", run_id: str | None = None, fast_dev_run: bool = False):
    n = int(cfg.data.label.n_states)
    state_net, _ = io.load(model_path(cfg, "state"))
    for p in state_net.parameters():
        p.requires_grad_(False)  # f(.) is inherited from F2 and frozen
    xtr, ytr = action_features(cfg, state_net, "train", 1)
    xva, yva = action_features(cfg, state_net, "test", 1)
    g = torch.Generator().manual_seed(int(cfg.seed))
    pin = on_cuda(cfg)
    loaders = (DataLoader(TensorDataset(xtr, ytr), int(cfg.train.batch_size), shuffle=True, generator=g, pin_memory=pin),
               DataLoader(TensorDataset(xva, yva), 1024, pin_memory=pin))
    net = io.build("action", to_dict(cfg.model), n, in_features=state_net.embed_features)
    module = RegressionModule(net, float(cfg.train.lr), OMEGA_SCALE, float(cfg.train.weight_decay), str(cfg.train.lr_schedule))
    trainer = fit(cfg, "train_action", module, loaders, cfg.train.epochs.action, data_hash, run_id, fast_dev_run,
                  generator=g)
    path = save_model(model_path(cfg, "action"), net, "action", cfg, output_scale=OMEGA_SCALE,
                      action_phases=list(cfg.train.action_phases))
    return net, trainer, path


def _train_bc(cfg, stage: str, folder: str, data_hash: str, run_id: str | None, fast_dev_run: bool):
    n = int(cfg.data.label.n_states)
    net = io.build("bc", to_dict(cfg.model), n)
    module = RegressionModule(net, float(cfg.train.lr), THETA_SCALE, float(cfg.train.weight_decay), str(cfg.train.lr_schedule))
    trainer = fit(cfg, stage, module, datamodule(cfg, "tilt_ahead"), cfg.train.epochs.bc, data_hash, run_id, fast_dev_run)
    path = save_model(model_path(cfg, folder), net, "bc", cfg, output_scale=THETA_SCALE,
                      horizon_frames=bc_horizon_frames(cfg), horizon_s=float(cfg.train.bc_horizon_s))
    return net, trainer, path


@seeded
def train_bc(cfg, data_hash: str = "", run_id: str | None = None, fast_dev_run: bool = False):
    return _train_bc(cfg, "train_bc", "bc", data_hash, run_id, fast_dev_run)


@seeded
def train_bc_long_horizon(cfg, data_hash: str = "", run_id: str | None = None, fast_dev_run: bool = False):
    """BC trained on the tilt ``laboratory.bc_long_horizon.horizon_s`` ahead (issue 36), everything
    else the paper's BC's: the same network, frames, augmentation and optimiser."""
    cfg = OmegaConf.merge(cfg, {"train": {"bc_horizon_s": float(cfg.laboratory.bc_long_horizon.horizon_s)}})
    return _train_bc(cfg, "train_bc_long_horizon", "bc_long_horizon", data_hash, run_id, fast_dev_run)


def act_model_cfg(cfg) -> dict:
    """The ACT-style baseline's model config: the trunk of ``model``, its transformer and chunk from
    ``laboratory.act.network`` (``model.act`` in the saved document, which rebuilds it)."""
    return {**to_dict(cfg.model), "act": to_dict(cfg.laboratory.act.network)}


@seeded
def train_act(cfg, data_hash: str = "", run_id: str | None = None, fast_dev_run: bool = False):
    """The ACT-style baseline (method act): frames to the next ``laboratory.act.network.chunk``
    tilts, trained as BC is (its frames, augmentation, optimiser), with ``laboratory.act.loss``."""
    n = int(cfg.data.label.n_states)
    a = cfg.laboratory.act
    model_cfg = act_model_cfg(cfg)
    net = io.build("act", model_cfg, n)
    module = RegressionModule(net, float(cfg.train.lr), THETA_SCALE, float(cfg.train.weight_decay),
                              str(cfg.train.lr_schedule), loss=str(a.loss))
    trainer = fit(cfg, "train_act", module, datamodule(cfg, "tilt_chunk"), a.epochs, data_hash, run_id, fast_dev_run)
    path = save_model(model_path(cfg, "act"), net, "act", cfg, model_cfg, output_scale=THETA_SCALE,
                      chunk=int(a.network.chunk), ensemble_m=float(a.ensemble_m), lead=int(a.lead))
    return net, trainer, path


STAGES = {"train_phase": train_phase, "train_state": train_state, "train_action": train_action, "train_bc": train_bc,
          "train_state_target": train_state_target, "train_fill": train_fill, "train_fill_dagger": train_fill_dagger,
          "train_fill_dagger2": train_fill_dagger2, "train_fill_dagger3": train_fill_dagger3,
          "train_fill_dagger4": train_fill_dagger4, "train_fill_dagger5": train_fill_dagger5, "train_act": train_act,
          "train_bc_long_horizon": train_bc_long_horizon}
