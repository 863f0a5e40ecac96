"""Running the networks on camera frames: their input (ehil.vocabulary's scaling) and batched inference."""

from __future__ import annotations

import numpy as np
import torch

from ehil.vocabulary import PIXEL_MAX, PIXEL_MEAN, PIXEL_STD


def normalise(x01: torch.Tensor) -> torch.Tensor:
    """Pixels scaled to [0, 1] -> about zero mean and unit spread."""
    return (x01 - PIXEL_MEAN) / PIXEL_STD


def to_tensor(frames_uint8: np.ndarray) -> torch.Tensor:
    """(n, H, W, 3) uint8 RGB -> (n, 3, H, W) float, normalised as the networks expect."""
    x = torch.from_numpy(np.ascontiguousarray(frames_uint8)).permute(0, 3, 1, 2).float()
    return normalise(x / PIXEL_MAX)


@torch.no_grad()
def predict(net, frames, samples, batch: int = 512, fn=None) -> np.ndarray:
    """Run ``net`` (or ``fn(x)``) in eval mode over the given rows of a frame array, in batches
    (read in sorted order, which a memory-mapped array prefers); returns a numpy array."""
    fn = fn or net
    net.eval()
    out = []
    order = np.argsort(samples)
    sorted_samples = np.asarray(samples)[order]
    for i in range(0, len(sorted_samples), batch):
        out.append(fn(to_tensor(frames[sorted_samples[i:i + batch]])).numpy())
    res = np.concatenate(out) if out else np.empty((0,))
    unsorted = np.empty_like(res)
    unsorted[order] = res
    return unsorted


@torch.no_grad()
def embed_frames(state_net, frames: np.ndarray, batch: int = 512) -> torch.Tensor:
    """f(.) of F2 over frames (uint8, NHWC), in eval mode: the features F3 trains on, computed once."""
    state_net.eval()
    out = [state_net.embed(to_tensor(frames[i:i + batch])) for i in range(0, len(frames), batch)]
    return torch.cat(out) if out else torch.empty(0, state_net.embed_features)
