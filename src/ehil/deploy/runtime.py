"""The runtime: a loaded bundle stepping on camera frames.

    rt = Runtime.load("bundle")            # or method="bc"
    rt.reset(goal_ml=90, capacity_ml=150)  # a goal volume sets s_goal (EHIL; BC ignores it)
    d = rt.step(frame)                     # frame: H x W x 3 uint8, BGR, any size
    robot.command(d.theta)                 # d.omega, d.phase, d.state, d.rules: why

Frames: a frame of another size is resized to the networks' input (as ingest resizes
recordings). Anything that is not an H x W x 3 uint8 image raises FrameError naming what
is wrong; with ``on_bad_frame="hold"`` the runtime instead holds the robot still (omega
0, theta, phase and state unchanged) and says so in the decision's rules.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from ehil.deploy.bundle import Bundle, load_bundle, manifest_methods
from ehil.policy.constraints import SafetyLimits
from ehil.policy.controller import Decision
from ehil.vocabulary import crop_view

MIN_SIDE = 8


class FrameError(ValueError):
    pass


def check_frame(frame) -> None:
    if not isinstance(frame, np.ndarray):
        raise FrameError(f"frame: expected a numpy array (H x W x 3 uint8, BGR), got {type(frame).__name__}")
    if frame.dtype != np.uint8:
        raise FrameError(f"frame: dtype {frame.dtype}, expected uint8 (H x W x 3, BGR as a camera gives it)")
    if frame.ndim != 3 or frame.shape[2] != 3:
        raise FrameError(f"frame: shape {frame.shape}, expected H x W x 3 (BGR)")
    if min(frame.shape[:2]) < MIN_SIDE:
        raise FrameError(f"frame: {frame.shape[1]}x{frame.shape[0]} pixels is too small to read")


def preprocess(frames_bgr: np.ndarray, prep: dict) -> np.ndarray:
    """uint8 BGR frames (n, H, W, 3) -> the networks' float32 NCHW input, as the manifest specifies."""
    w, h = prep["resize"]
    out = np.empty((len(frames_bgr), h, w, 3), np.uint8)
    for i, f in enumerate(frames_bgr):
        if f.shape[:2] != (h, w):
            f = cv2.resize(f, (w, h), interpolation=cv2.INTER_AREA)
        out[i] = cv2.cvtColor(f, cv2.COLOR_BGR2RGB) if prep["color_order"] == "RGB" else f
    x = out.transpose(0, 3, 1, 2).astype(np.float32) * np.float32(prep["scale"])
    return (x - np.float32(prep["mean"])) / np.float32(prep["std"])


class Runtime:
    """A method of a bundle (``method``: its name in the registry) stepping on camera frames."""

    def __init__(self, bundle: Bundle, method: str = "ehil", lam: float | None = None, on_bad_frame: str = "raise"):
        if on_bad_frame not in ("raise", "hold"):
            raise ValueError(f"on_bad_frame must be 'raise' or 'hold', got {on_bad_frame!r}")
        # A method the bundle ships is built from the manifest alone (a preset: its method_configs entry).
        self.method = manifest_methods(bundle.manifest, bundle.path, [method])[method]
        missing = [k for k in self.method.networks if k not in bundle.models]
        if missing:  # a variant runs on its base method's networks
            raise ValueError(f"{bundle.path}: the bundle holds {bundle.manifest['methods']} (networks "
                             f"{sorted(bundle.models)}), not the {missing} that {method!r} needs")
        self.bundle = bundle
        self.on_bad_frame = on_bad_frame
        m = bundle.manifest
        self.limits = SafetyLimits.from_dict(m["constraints"])
        self.prep = m["preprocessing"]
        self.controller = self.method.controller(self.limits, m, lam)
        # The views its networks read (a crop of the frame each, then the same preprocessing at the
        # view's resolution); load_bundle checked that the manifest describes them.
        self.views = {name: {**self.prep, "resize": m["views"][name]["resize"], "box": m["views"][name]["box"]}
                      for name in dict.fromkeys(self.method.views.values())}

    @classmethod
    def load(cls, path, method: str = "ehil", lam: float | None = None, on_bad_frame: str = "raise") -> "Runtime":
        return cls(load_bundle(Path(path), methods=[method]), method, lam, on_bad_frame)

    def reset(self, theta0: float = 0.0, goal_ml: float | None = None, capacity_ml: float | None = None,
              s_goal: int | None = None, lam: float | None = None) -> None:
        """A new task: the goal as a volume (with the container's capacity) or as s_goal, and
        lambda for this task (None: the runtime's, i.e. the bundle's unless the constructor said
        otherwise). A method without a goal input or a lambda (BC) ignores them."""
        self.controller.reset(theta0, s_goal=s_goal, goal_ml=goal_ml, capacity_ml=capacity_ml, lam=lam)

    def infer(self, frame: np.ndarray) -> dict:
        """The networks' raw outputs for one frame (no B(.), no M(.))."""
        inputs = {"frame": preprocess(frame[None], self.prep)}
        for name, view in self.views.items():
            inputs[name] = preprocess(crop_view(frame, view["box"])[None], view)
        return self.method.infer(self.bundle.models, inputs)

    def step(self, frame) -> Decision:
        try:
            check_frame(frame)
        except FrameError as e:
            if self.on_bad_frame == "raise":
                raise
            return self.controller.hold(str(e))
        return self.method.decide(self.controller, self.infer(frame))
