"""Grad-CAM (Selvaraju et al. 2017) for F1's and F2's decisions, and the paper's
region-of-interest view (Section III-D-2).

The map of class c: a residual stage's activations A_k, weighted by the spatial mean of
d y_c / d A_k, summed, ReLU, upsampled to the frame's size and scaled to [0, 1]. The stage is
the deepest one whose map has at least MIN_CELLS cells on its shorter side: the last stage of
ResNet-34 at 640x480 (15x20), an earlier one for the default 128x96 input, whose last stage
is only 3x4 and would smear one blob over the whole frame. It is
computed on the whole frame, as the network sees it; the region of interest (the target
container) is then cropped from the frame and the map, its brightness and contrast adjusted
for the eye, and the map laid over it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from torch import nn

from ehil.models.inference import to_tensor
from ehil.plotting import pyplot, save_figure

MIN_CELLS = 6


def target_layer(net: nn.Module, x: torch.Tensor) -> nn.Module:
    """The residual stage Grad-CAM reads (F1, F2 and BC share the trunk's layout)."""
    trunk = getattr(net, "trunk", None)
    if trunk is None or not hasattr(trunk, "stages"):
        raise TypeError(f"{type(net).__name__}: Grad-CAM needs a network with a residual trunk (trunk.stages)")
    sizes = []
    hooks = [stage.register_forward_hook(lambda _m, _i, out: sizes.append(min(out.shape[-2:])))
             for stage in trunk.stages]
    try:
        with torch.no_grad():
            trunk(x)
    finally:
        for h in hooks:
            h.remove()
    usable = [i for i, s in enumerate(sizes) if s >= MIN_CELLS]
    return trunk.stages[usable[-1] if usable else 0]


def grad_cam(net: nn.Module, x: torch.Tensor, class_index: int | None = None, size=None) -> tuple[np.ndarray, int, np.ndarray]:
    """The map (H x W in [0, 1]; ``size`` = (W, H) to resize to another frame size), the class it
    explains (the predicted one by default) and the class probabilities, for one input x (1, 3, H, W)."""
    import cv2

    if x.ndim != 4 or x.shape[0] != 1:
        raise ValueError(f"grad_cam explains one frame at a time: input of shape {tuple(x.shape)}")
    store = {}
    was_training = net.training
    net.eval()  # before any forward pass: batch norm must not learn from the frame explained
    layer = target_layer(net, x)

    def keep(_module, _inp, out):
        store["a"] = out
        out.register_hook(lambda g: store.__setitem__("g", g))

    handle = layer.register_forward_hook(keep)
    try:
        with torch.enable_grad():
            logits = net(x)
            probs = torch.softmax(logits, -1)[0].detach().numpy()
            c = int(probs.argmax()) if class_index is None else int(class_index)
            net.zero_grad(set_to_none=True)
            logits[0, c].backward()
    finally:
        handle.remove()
        net.train(was_training)
    a, g = store["a"][0].detach(), store["g"][0].detach()
    cam = torch.relu((g.mean(dim=(1, 2), keepdim=True) * a).sum(0)).numpy()
    w, h = size if size is not None else (x.shape[3], x.shape[2])
    cam = cv2.resize(cam.astype(np.float32), (int(w), int(h)), interpolation=cv2.INTER_LINEAR)
    top = float(cam.max())
    return (cam / top if top > 0 else cam), c, probs


def roi_box(frame_shape, roi) -> tuple[int, int, int, int]:
    """Pixel box (x0, y0, x1, y1) of a region of interest given as fractions of the frame."""
    h, w = frame_shape[:2]
    x0, y0, x1, y1 = roi
    if not (0 <= x0 < x1 <= 1 and 0 <= y0 < y1 <= 1):
        raise ValueError(f"region of interest {roi}: expected fractions 0 <= x0 < x1 <= 1, 0 <= y0 < y1 <= 1")
    return int(x0 * w), int(y0 * h), int(np.ceil(x1 * w)), int(np.ceil(y1 * h))


def overlay(frame_rgb: np.ndarray, cam: np.ndarray, alpha: float = 0.45) -> np.ndarray:
    import cv2

    heat = cv2.applyColorMap((255 * np.clip(cam, 0, 1)).astype(np.uint8), cv2.COLORMAP_JET)[..., ::-1]
    return (alpha * heat + (1 - alpha) * frame_rgb).clip(0, 255).astype(np.uint8)


def roi_view(frame_rgb: np.ndarray, cam: np.ndarray, roi, gain: float = 1.3, bias: float = 10.0,
             scale: int = 3) -> np.ndarray:
    """The region of interest, brightness/contrast adjusted (the paper's crop), with the map on it."""
    import cv2

    x0, y0, x1, y1 = roi_box(frame_rgb.shape, roi)
    crop = cv2.convertScaleAbs(frame_rgb[y0:y1, x0:x1], alpha=gain, beta=bias)
    view = overlay(crop, cam[y0:y1, x0:x1])
    return cv2.resize(view, (view.shape[1] * scale, view.shape[0] * scale), interpolation=cv2.INTER_NEAREST)


def explain_frames(phase_net, state_net, frames_rgb: np.ndarray, titles, out: Path, roi, phase_names,
                   n_states: int) -> Path:
    """A sheet: per frame, F1's and F2's Grad-CAM on the whole frame and on the region of interest."""
    plt = pyplot()


    rows = len(frames_rgb)
    fig, axes = plt.subplots(rows, 4, figsize=(12, 2.6 * rows), squeeze=False)
    for r, (frame, title) in enumerate(zip(frames_rgb, titles)):
        x = to_tensor(frame[None])
        for k, (net, names) in enumerate(((phase_net, phase_names), (state_net, [str(s) for s in range(n_states + 2)]))):
            cam, c, probs = grad_cam(net, x)
            label = f"{'F1' if k == 0 else 'F2'}: {names[c]} (P {probs[c]:.2f})"
            axes[r, 2 * k].imshow(overlay(frame, cam))
            axes[r, 2 * k].set_title(f"{title}\n{label}", fontsize=7)
            axes[r, 2 * k + 1].imshow(roi_view(frame, cam, roi))
            axes[r, 2 * k + 1].set_title("region of interest", fontsize=7)
    for ax in axes.ravel():
        ax.axis("off")
    return save_figure(fig, out)
