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

# The trained networks, one folder each under the models directory (train.out_dir). state_target is
# F2 reading the target's view (crop_view) instead of the whole frame (method ehil_target_view); fill
# reads the target's fill V / V_all from the same view (method ehil_fill_stop); fill_dagger is that
# network after a round of data aggregation (method ehil_fill_dagger), fill_dagger2 after a second
# round on ehil_fill_reckon's visits (method ehil_fill_reckon_dagger2), fill_dagger3 after a third on
# ehil_fill_lead's, in Table IV's situations too (method ehil_fill_lead_dagger3), fill_dagger4 after a
# fourth on the shipped rules' visits in drawn scenes (method ehil_fill_ends_pour), fill_dagger5 after a
# fifth in drawn bowls (the shipped method, ehil_fill_tilt_on). The laboratory's: act,
# the ACT-style baseline (a chunk of tilts per frame), and bc_long_horizon, BC on the tilt further ahead.
NETWORKS = ("phase", "state", "action", "bc", "state_target", "fill", "fill_dagger", "fill_dagger2", "fill_dagger3",
            "fill_dagger4", "fill_dagger5", "act", "bc_long_horizon")


def crop_view(image, box):
    """The part of an image (H x W x ...) a view sees: ``box`` = (x0, y0, x1, y1) as fractions of
    the width and height (resolution-free, so a recording and the runtime crop the same region).
    The view's own resolution comes after, by the same resize as the whole frame's."""
    x0, y0, x1, y1 = (float(v) for v in box)
    if not (0.0 <= x0 < x1 <= 1.0 and 0.0 <= y0 < y1 <= 1.0):
        raise ValueError(f"view box {list(box)}: expected 0 <= x0 < x1 <= 1 and 0 <= y0 < y1 <= 1")
    h, w = image.shape[:2]
    top, bottom = int(round(y0 * h)), max(int(round(y1 * h)), int(round(y0 * h)) + 1)
    left, right = int(round(x0 * w)), max(int(round(x1 * w)), int(round(x0 * w)) + 1)
    return image[top:bottom, left:right]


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
