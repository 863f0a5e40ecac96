"""The LightningDataModule over the ingested, labelled dataset (``frames.npy`` + ``labels.parquet``).

Splits are by episode (the label stage's ``split`` column). Training frames are
subsampled by ``frame_stride`` (neighbouring frames of a pour are nearly the same
picture); evaluation uses every frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import cv2

import lightning as L
import numpy as np
import pandas as pd
import torch
import torch.nn.functional as F
from torch.utils.data import ConcatDataset, DataLoader, Dataset

from ehil.data.ingest import load_frames
from ehil.data.label import add_tilt_ahead, add_tilt_chunk, chunk_columns, fill_fractions
from ehil.models.inference import normalise
from ehil.vocabulary import PIXEL_MAX, on_stride, video

TARGETS = ("phase", "state", "omega", "tilt", "tilt_ahead", "fill", "tilt_chunk")


class FrameDataset(Dataset):
    """Frames held in memory as uint8 (the train split of the default profile is ~0.8 GB), with targets."""

    def __init__(self, frames: np.ndarray, targets: np.ndarray, augment: dict | None = None):
        self.frames = torch.from_numpy(np.ascontiguousarray(frames))
        self.targets = torch.from_numpy(np.array(targets))
        self.augment = augment or {}
        self.camera = CameraPipeline.from_config(self.augment)

    def __len__(self) -> int:
        return len(self.frames)

    def __getitem__(self, i):
        img = self.frames[i]
        if self.camera.jpeg_p and float(torch.rand(())) < self.camera.jpeg_p:  # drawn only where set, as below
            img = torch.from_numpy(jpeg_roundtrip(img.numpy(), self.camera.jpeg_quality_drawn()))
        x = img.permute(2, 0, 1).float() / PIXEL_MAX
        if self.camera.noise_p and float(torch.rand(())) < self.camera.noise_p:
            x = x + torch.randn(x.shape) * (self.camera.noise_sigma_drawn() / PIXEL_MAX)
        a = self.augment
        if a.get("permute_channels", 0) and float(torch.rand(())) < a["permute_channels"]:
            # The scene's colours in another order: the same shapes and fills, another pairing of
            # container and drink colours (drawn only where set, so other trainings' draws are as before).
            x = x[torch.randperm(3)]
        if a:  # torch's global generator: seeded by Lightning's seed_everything
            b = 1.0 + (float(torch.rand(())) * 2 - 1) * a.get("brightness", 0.0)
            c = 1.0 + (float(torch.rand(())) * 2 - 1) * a.get("contrast", 0.0)
            m = x.mean()
            x = ((x - m) * c + m) * b
            if a.get("color", 0):  # per-channel gain: the world's lighting tint varies per episode
                x = x * (1.0 + (torch.rand(3, 1, 1) * 2 - 1) * a["color"])
            if a.get("camera"):
                x = camera_pose(x, a["camera"])
            s = int(a.get("shift_px", 0))
            if s:
                dy, dx = torch.randint(-s, s + 1, (2,)).tolist()
                x = torch.roll(x, (dy, dx), dims=(1, 2))
        return normalise(x), self.targets[i]


def jpeg_roundtrip(rgb: np.ndarray, quality: int) -> np.ndarray:
    """An RGB uint8 image after a camera's JPEG at ``quality`` (``ehil.vocabulary.video.jpeg_roundtrip``,
    which works in OpenCV's BGR: JPEG's colour transform depends on the channels' order)."""
    return cv2.cvtColor(video.jpeg_roundtrip(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), quality), cv2.COLOR_BGR2RGB)


@dataclass(frozen=True)
class CameraPipeline:
    """A real camera's pipeline as augmentation (issue 38): in a share ``jpeg_p`` of the frames, a
    JPEG round trip at a quality drawn uniformly from ``jpeg_quality``; in a share ``noise_p``,
    Gaussian noise of a standard deviation drawn from ``noise_sigma`` (grey levels of 255). Both
    drawn from torch's generator, only where set (``augment.jpeg``, ``augment.noise``)."""

    jpeg_p: float = 0.0
    jpeg_quality: tuple[int, int] = (100, 100)
    noise_p: float = 0.0
    noise_sigma: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self):
        for name in ("jpeg_p", "noise_p"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"augment.{name.split('_')[0]}.p: {getattr(self, name)}; a share of the frames, 0-1")
        lo, hi = self.jpeg_quality
        if not 1 <= lo <= hi <= 100:
            raise ValueError(f"augment.jpeg.quality: {list(self.jpeg_quality)}; [low, high] within libjpeg's 1-100")
        lo, hi = self.noise_sigma
        if not 0.0 <= lo <= hi:
            raise ValueError(f"augment.noise.sigma: {list(self.noise_sigma)}; [low, high] grey levels, 0 <= low <= high")

    @classmethod
    def from_config(cls, augment: dict) -> "CameraPipeline":
        j, n = augment.get("jpeg") or {}, augment.get("noise") or {}
        unknown = sorted(set(j) - {"p", "quality"}) + sorted(set(n) - {"p", "sigma"})
        if unknown:
            raise ValueError(f"augment.jpeg / augment.noise: unknown keys {unknown} (expected p, quality; p, sigma)")
        return cls(float(j.get("p", 0.0)), tuple(int(q) for q in j.get("quality", (100, 100))),
                   float(n.get("p", 0.0)), tuple(float(v) for v in n.get("sigma", (0.0, 0.0))))

    def jpeg_quality_drawn(self) -> int:
        lo, hi = self.jpeg_quality
        return int(lo + int(torch.randint(0, hi - lo + 1, ())))

    def noise_sigma_drawn(self) -> float:
        lo, hi = self.noise_sigma
        return lo + float(torch.rand(())) * (hi - lo)


def camera_pose(x: torch.Tensor, c: dict) -> torch.Tensor:
    """The frame as another camera pose would see it: turned by up to ``rotate_deg``, zoomed by a
    factor in ``zoom`` and moved by up to ``shift`` of the frame's width and height, drawn
    uniformly (torch's generator). Border pixels fill what comes into view. A camera bumped or
    remounted turns a few degrees and moves a few centimetres; a network trained at one pose reads
    the fill line's height in pixels, so it reads another pose's fill wrong."""
    h, w = x.shape[-2:]
    u = lambda lo, hi: lo + float(torch.rand(())) * (hi - lo)  # noqa: E731
    ang = math.radians(u(-1.0, 1.0) * float(c.get("rotate_deg", 0.0)))
    z = u(*map(float, c.get("zoom", (1.0, 1.0))))
    sh = float(c.get("shift", 0.0))
    tx, ty = u(-sh, sh) * 2, u(-sh, sh) * 2  # in grid units: the frame spans -1..1
    cos, sin = math.cos(ang) / z, math.sin(ang) / z
    # in pixels: input = R(ang) output / z; in the grid's units each axis is scaled by its own size
    theta = torch.tensor([[cos, -sin * h / w, tx], [sin * w / h, cos, ty]], dtype=x.dtype)
    grid = F.affine_grid(theta[None], [1, *x.shape], align_corners=False)
    return F.grid_sample(x[None], grid, mode="bilinear", padding_mode="border", align_corners=False)[0]


class PouringDataModule(L.LightningDataModule):
    def __init__(self, dataset_dir, labels_dir, target: str, batch_size: int = 64, num_workers: int = 0,
                 frame_stride: int = 1, augment: dict | None = None, phases=None, seed: int = 0,
                 val_split: str = "test", horizon_frames: int = 0, aggregated_dirs=(), pin_memory: bool = False,
                 chunk: int = 0):
        """``aggregated_dirs``: folders of frames a controller visited in the world, one per round of
        aggregation (``ehil.evaluation.aggregate``: frames.npy and index.parquet with a ``target``
        column), each added to the training split whole, in order. ``pin_memory``: batches in
        page-locked memory, which a CUDA GPU copies from faster (``ehil.training.stages.on_cuda``).
        ``chunk``: for target tilt_chunk, how many tilts ahead (the ACT-style baseline's chunk)."""
        super().__init__()
        if target not in TARGETS:
            raise ValueError(f"target {target!r} is not one of {TARGETS}")
        self.dataset_dir, self.labels_dir = Path(dataset_dir), Path(labels_dir)
        self.target = target
        self.batch_size, self.num_workers = int(batch_size), int(num_workers)
        self.frame_stride = max(1, int(frame_stride))
        self.augment = dict(augment or {})
        self.phases = list(phases) if phases is not None else None
        self.seed = int(seed)
        self.val_split = val_split
        self.horizon_frames = int(horizon_frames)
        self.aggregated_dirs = [Path(d) for d in aggregated_dirs]
        self.pin_memory = bool(pin_memory)
        self.chunk = int(chunk)
        if target == "tilt_chunk" and self.chunk < 1:
            raise ValueError(f"target tilt_chunk: chunk {chunk} must be at least 1 (laboratory.act.network.chunk)")
        # The shuffling order: one generator for the whole training, so a resumed run can restore it.
        self.generator = torch.Generator().manual_seed(self.seed)

    def rows(self, split: str, stride: int = 1) -> pd.DataFrame:
        labels = pd.read_parquet(self.labels_dir / "labels.parquet")
        if self.target == "tilt_ahead":
            labels = add_tilt_ahead(labels, self.horizon_frames)
        if self.target == "tilt_chunk":
            labels = add_tilt_chunk(labels, self.chunk)
        if self.target == "fill":  # the target's fill V / V_all, from the index of the dataset read
            labels["fill"] = fill_fractions(self.dataset_dir).reindex(labels["sample"]).to_numpy()
        rows = labels[labels.split == split]
        if self.phases is not None:
            rows = rows[rows.phase.isin(self.phases)]
        if stride > 1:
            rows = rows[on_stride(rows.frame, stride)]
        if rows.empty:
            raise ValueError(f"{self.labels_dir / 'labels.parquet'}: no frames in split {split!r} for target {self.target}")
        return rows

    def _dataset(self, split: str, stride: int, augment: dict | None) -> FrameDataset:
        rows = self.rows(split, stride)
        frames = load_frames(self.dataset_dir)[np.sort(rows["sample"].to_numpy())]
        rows = rows.sort_values("sample")
        dtype = np.int64 if self.target in ("phase", "state") else np.float32
        columns = chunk_columns(self.chunk) if self.target == "tilt_chunk" else self.target
        return FrameDataset(frames, rows[columns].to_numpy(dtype=dtype), augment)

    def aggregated(self, folder: Path) -> FrameDataset:
        """One folder's aggregated frames with their ``target`` labels; a folder without them fails by name."""
        index_path = folder / "index.parquet"
        index = pd.read_parquet(index_path)
        if self.target not in index:
            raise ValueError(f"{index_path}: no column {self.target!r} (the aggregated frames' labels)")
        frames = load_frames(folder)
        if len(frames) != len(index) or not index["sample"].equals(pd.Series(np.arange(len(index)), name="sample")):
            raise ValueError(f"{index_path}: its {len(index)} rows (column 'sample') do not index the "
                             f"{len(frames)} frames of {folder / 'frames.npy'} in order")
        dtype = np.int64 if self.target in ("phase", "state") else np.float32
        return FrameDataset(np.array(frames), index[self.target].to_numpy(dtype=dtype), self.augment)

    def setup(self, stage: str | None = None) -> None:
        if not hasattr(self, "train_set"):
            self.train_set = self._dataset("train", self.frame_stride, self.augment)
            if self.aggregated_dirs:
                self.train_set = ConcatDataset([self.train_set, *map(self.aggregated, self.aggregated_dirs)])
            self.val_set = self._dataset(self.val_split, self.frame_stride, None)

    def train_dataloader(self):
        return DataLoader(self.train_set, self.batch_size, shuffle=True, num_workers=self.num_workers,
                          generator=self.generator, drop_last=len(self.train_set) > self.batch_size,
                          pin_memory=self.pin_memory)

    def val_dataloader(self):
        return DataLoader(self.val_set, 256, shuffle=False, num_workers=self.num_workers, pin_memory=self.pin_memory)
