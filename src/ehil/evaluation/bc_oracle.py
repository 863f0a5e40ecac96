"""BC's oracle rung (issue 36): the paper's BC fed the target's true fill beside the image, to
measure how much of BC's gap is perception.

    paint_fill_gauge(frame, fill)                  # the frame with a gauge of the fill along its bottom
    write_gauged_dataset(dataset, out)             # every recorded frame with its own fill's gauge
    train_oracle(cfg, models_dir, horizon_s)       # the paper's BC trained on those
    run_oracle(cfg, models_dir, labels, trials)    # ... run with the world's true fill in each frame
    beside(records, traces, beside_dir, methods)   # ... paired with other methods on the same trials

The fill enters as pixels, so the network, its training and the runtime are BC's own: a band
along the frame's bottom (a sixteenth of its height, the table in front of the target) is black,
and white from the left for the fill's fraction of its width (V / V_all, 1 at the brim). At 128x96
that is 128 levels, where the camera gives the last tenth of a small bowl under one pixel.

It is a diagnosis: at run time it reads the world's ground truth, which no controller can. It is
no method of the registry, so no bundle holds it, and every record it leaves says
``diagnostic: True``."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

from ehil.config import paths, to_dict
from ehil.data.ingest import load_frames
from ehil.data.label import fill_fractions
from ehil.evaluation import online
from ehil.evaluation.baselines import TRIAL_KEY, anatomy, table
from ehil.rollout.trial import run_trial
from ehil.sim.world import PhysicsConfig

RUNG = "bc_oracle_fill"
GAUGE_ROWS = 1 / 16  # of the frame's height: 6 rows at 128x96, 15 at the camera's 320x240


def paint_fill_gauge(frame: np.ndarray, fill: float) -> np.ndarray:
    """``frame`` (H x W x 3, uint8) with the fill gauge in its bottom rows: black, and white over
    the first ``fill`` (clipped to 0..1) of its width. Black and white read the same in RGB and BGR."""
    out = np.array(frame, copy=True)
    h, w = out.shape[:2]
    rows = max(1, round(h * GAUGE_ROWS))
    out[h - rows:] = 0
    out[h - rows:, :round(float(np.clip(fill, 0.0, 1.0)) * w)] = 255
    return out


def write_gauged_dataset(dataset_dir, out_dir, chunk: int = 4096, progress: bool = True) -> Path:
    """A copy of the ingested dataset (its index, episodes and report as they are) whose every
    frame carries its own recorded fill (``fill_fractions``: the scale under the target over its
    capacity) in the gauge."""
    dataset_dir, out_dir = Path(dataset_dir), Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    frames = load_frames(dataset_dir)
    fill = fill_fractions(dataset_dir).reindex(np.arange(len(frames)))
    if fill.isna().any():
        raise ValueError(f"{dataset_dir / 'index.parquet'}: no fill for samples {list(fill.index[fill.isna()][:5])} "
                         f"of the {len(frames)} frames of {dataset_dir / 'frames.npy'}")
    painted = np.lib.format.open_memmap(out_dir / "frames.npy", mode="w+", dtype=frames.dtype, shape=frames.shape)
    for a in tqdm(range(0, len(frames), chunk), desc="fill gauges", unit="chunk", disable=not progress):
        block = np.array(frames[a:a + chunk])
        for i, f in enumerate(fill.to_numpy()[a:a + chunk]):
            block[i] = paint_fill_gauge(block[i], f)
        painted[a:a + len(block)] = block
    painted.flush()
    del painted
    for f in dataset_dir.iterdir():
        if f.name != "frames.npy" and f.is_file():
            shutil.copy2(f, out_dir / f.name)
    return out_dir


class GaugedRuntime:
    """A runtime whose every frame carries the world's true fill in the gauge before its networks
    see it: ``run_trial``'s perception hook (``perceive``) gets the frame (``infer`` passes it on)
    and the world. A diagnosis: no controller can read the world's ground truth."""

    def __init__(self, runtime):
        self.runtime = runtime

    def __getattr__(self, name):  # the method, its controller, reset: the runtime's
        return getattr(self.runtime, name)

    def infer(self, frame):
        return frame

    def perceive(self, world, frame):
        fill = world.truth().target_ml / (world.target.capacity * 1e6)
        return self.runtime.infer(paint_fill_gauge(frame, fill))


def _run_gauged(args):
    trial, _ = args
    w = online._WORKER
    gauged = GaugedRuntime(w["runtimes"][trial.method])
    res = run_trial(gauged, trial, w["physics"], w["resolution"], perception=gauged.perceive)
    trial_id = f"{res.record['trial_id']}_{RUNG}"
    res.record.update(trial_id=trial_id, method=RUNG, diagnostic=True)
    return res.record, res.trace.assign(trial_id=trial_id)


def train_oracle(cfg, models_dir, horizon_s: float):
    """The paper's BC (``train_bc``: its network, augmentation, optimiser and epochs) trained on the
    dataset's frames with their fill gauges, at ``horizon_s``, into ``models_dir``/bc. The gauged
    frames are written beside ``models_dir`` and removed after, at a fixed path, so an interrupted
    training resumes from its checkpoint. Returns the trainer and the network's file."""
    from omegaconf import OmegaConf

    from ehil.tracking import data_hash
    from ehil.training.stages import train_bc  # torch: the training's alone

    models_dir = Path(models_dir)
    gauged = models_dir.parent / f".{RUNG}_frames"
    try:
        write_gauged_dataset(paths(cfg)["dataset"], gauged)
        tcfg = OmegaConf.merge(cfg, {"data": {"ingest": {"out_dir": str(gauged)}},
                                     "train": {"out_dir": str(models_dir), "bc_horizon_s": float(horizon_s)}})
        read = data_hash(tcfg, gauged)
        _, trainer, model_file = train_bc(tcfg, read, None)
    finally:
        shutil.rmtree(gauged, ignore_errors=True)
    return trainer, model_file


def run_oracle(cfg, models_dir, labels_dir, trials, progress: bool = True) -> tuple[pd.DataFrame, pd.DataFrame]:
    """``trials`` (method bc) by the BC network in ``models_dir`` (trained on gauged frames), the
    world's true fill in each frame's gauge; records and traces named ``bc_oracle_fill``."""
    with online.exported_bundle(cfg, models_dir, labels_dir, ["bc"]) as tmp:
        return online.run_trials(tmp, trials, PhysicsConfig(**to_dict(cfg.world.physics)), cfg.world.resolution,
                                 int(cfg.evaluate.workers), None, progress, job=_run_gauged)


def beside(records: pd.DataFrame, traces: pd.DataFrame, beside_dir, methods, time_limit_s: float) -> dict:
    """The oracle's success trials with ``methods``' on the same trials (``beside_dir``'s
    trials.csv and traces.parquet, stage baselines'): each one's rates, how its pours ended
    (``anatomy``), and every method paired with each of ``methods`` (``table``). Trials the
    oracle ran that ``beside_dir`` lacks fail by the file."""
    beside_dir = Path(beside_dir)
    other = pd.read_csv(beside_dir / "trials.csv")
    other = other[(other.suite == "success") & other.method.isin(list(methods))]
    missing = set(map(tuple, records[TRIAL_KEY].to_numpy())) - set(map(tuple, other[TRIAL_KEY].to_numpy()))
    if missing:
        raise ValueError(f"{beside_dir / 'trials.csv'}: {len(missing)} of the oracle's trials are not there, e.g. "
                         f"{sorted(missing)[0]}: stage baselines ran other trials (dvc repro research/dvc.yaml:baselines)")
    other_traces = pd.read_parquet(beside_dir / "traces.parquet")
    both = pd.concat([records, other], ignore_index=True)
    return {**online.summarise(both), "diagnostic": [RUNG],
            "pour_ends": anatomy(both, pd.concat([traces, other_traces[other_traces.trial_id.isin(other.trial_id)]]),
                                 time_limit_s),
            "against": {ref: table(both, reference=ref).to_dict(orient="records") for ref in methods}}

