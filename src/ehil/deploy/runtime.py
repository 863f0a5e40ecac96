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

import numpy as np

from ehil.deploy.bundle import Bundle, load_bundle
from ehil.deploy.constraints import SafetyLimits
from ehil.deploy.controller import BcController, Decision, EhilController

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


def preprocess(frames_bgr: np.ndarray, prep: dict):
    """uint8 BGR frames (n, H, W, 3) -> the networks' float tensor, as the manifest specifies."""
    import cv2
    import torch

    w, h = prep["resize"]
    out = np.empty((len(frames_bgr), h, w, 3), np.uint8)
    for i, f in enumerate(frames_bgr):
        if f.shape[:2] != (h, w):
            f = cv2.resize(f, (w, h), interpolation=cv2.INTER_AREA)
        out[i] = cv2.cvtColor(f, cv2.COLOR_BGR2RGB) if prep["color_order"] == "RGB" else f
    x = torch.from_numpy(out).permute(0, 3, 1, 2).float() * float(prep["scale"])
    return (x - float(prep["mean"])) / float(prep["std"])


class Runtime:
    def __init__(self, bundle: Bundle, method: str = "ehil", lam: float | None = None, on_bad_frame: str = "raise"):
        if method not in ("ehil", "bc"):
            raise ValueError(f"method must be 'ehil' or 'bc', got {method!r}")
        if on_bad_frame not in ("raise", "hold"):
            raise ValueError(f"on_bad_frame must be 'raise' or 'hold', got {on_bad_frame!r}")
        if method not in bundle.manifest["methods"]:
            raise ValueError(f"{bundle.path}: the bundle holds {bundle.manifest['methods']}, not {method!r}")
        self.bundle = bundle
        self.method = method
        self.on_bad_frame = on_bad_frame
        m = bundle.manifest
        self.limits = SafetyLimits.from_dict(m["constraints"])
        self.prep = m["preprocessing"]
        self.lam = float(m["lambda"] if lam is None else lam)
        fps = int(m.get("fps", 25))
        self.controller = (EhilController(self.limits, self.lam, fps) if method == "ehil"
                           else BcController(self.limits, fps, float(m["models"]["bc"].get("horizon_s", 0.0))))

    @classmethod
    def load(cls, path, method: str = "ehil", lam: float | None = None, on_bad_frame: str = "raise") -> "Runtime":
        return cls(load_bundle(Path(path)), method, lam, on_bad_frame)

    def reset(self, theta0: float = 0.0, goal_ml: float | None = None, capacity_ml: float | None = None,
              s_goal: int | None = None) -> None:
        if self.method == "ehil":
            self.controller.reset(theta0, s_goal=s_goal, goal_ml=goal_ml, capacity_ml=capacity_ml)
        else:
            self.controller.reset(theta0)

    def infer(self, frame: np.ndarray) -> dict:
        """The networks' raw outputs for one frame (no B(.), no M(.))."""
        import torch

        x = preprocess(frame[None], self.prep)
        models = self.bundle.models
        with torch.inference_mode():
            if self.method == "bc":
                return {"theta": float(models["bc"](x)[0])}
            p_phase = models["phase"](x)[0].numpy()
            p_state, f = models["state"](x)
            omega = float(models["action"](f)[0])
        return {"phase_probs": p_phase, "state_probs": p_state[0].numpy(), "omega": omega}

    def step(self, frame) -> Decision:
        try:
            check_frame(frame)
        except FrameError as e:
            if self.on_bad_frame == "raise":
                raise
            return self.controller.hold(str(e))
        out = self.infer(frame)
        if self.method == "bc":
            return self.controller.decide(out["theta"])
        return self.controller.decide(out["phase_probs"], out["state_probs"], out["omega"])
