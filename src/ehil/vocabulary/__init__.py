"""The vocabulary every layer shares: the paper's phases, the camera's picture, how the
networks read an image, where trained artefacts live, which frames are trained on.

It depends on nothing of the project's and imports no heavy library (no torch, no
simulator), so that a rig's data layer, the robot's runtime and the simulator can all use it.
The episode format (``episode_format``) and the scene catalogue (``scenes``) live beside it.
"""

from __future__ import annotations

from pathlib import Path

# The paper's phases c = 0..3 (Section II-B).
PHASE_NAMES = ("approaching", "pouring", "slowing down", "leaving")
N_PHASES = len(PHASE_NAMES)
PHASE_COLORS = ((200, 200, 200), (60, 170, 255), (255, 190, 60), (120, 220, 120))  # RGB, one per phase


def state_names(n_states: int) -> list[str]:
    """s = 0..N+1: 0 is approaching, 1..N-1 pouring, N slowing down, N+1 leaving (paper Section II-B)."""
    return ["0 approaching", *[f"{s} pouring" for s in range(1, n_states)], f"{n_states} slowing down",
            f"{n_states + 1} leaving"]


# The camera: what the rig records and the world renders (world.resolution in conf/ sets it per profile).
CAMERA_RESOLUTION = (320, 240)  # width, height
FPS = 25  # the control rate of Algorithm 2 and the recordings' frame rate

# How the networks read an image: uint8 RGB scaled to [0, 1], then to about zero mean and unit spread.
PIXEL_MAX = 255.0  # training divides by it; the bundle's manifest states the same as a scale, 1 / 255
PIXEL_MEAN, PIXEL_STD = 0.5, 0.25

# The trained networks, one folder each under the models directory (train.out_dir).
NETWORKS = ("phase", "state", "action", "bc")


def model_path(models_dir, kind: str) -> Path:
    """``<models_dir>/<kind>/model.pt``: a trained network (ehil.models.io writes and reads it)."""
    if kind not in NETWORKS:
        raise ValueError(f"unknown network {kind!r} (expected one of {NETWORKS})")
    return Path(models_dir) / kind / "model.pt"


def lambda_path(models_dir) -> Path:
    """``<models_dir>/lambda.json``: the lambda of B(.) that stage tune_lambda chose for these networks."""
    return Path(models_dir) / "lambda.json"


def on_stride(frames, stride: int):
    """Which frames of an episode are trained on: every ``stride``-th (neighbouring frames of a
    pour are nearly the same picture). Works on an int or on an array/Series of frame numbers."""
    return frames % max(1, int(stride)) == 0
