"""Videos people open: H.264 in MP4 (yuv420p, the moov atom first), which every browser, the
MLflow UI's artefact viewer and LeRobot's decoders play. OpenCV's pip build writes only mp4v
(MPEG-4 part 2), which browsers show as a black box, so videos are encoded with PyAV's libx264.

The episodes a rig (or the world) records may use any codec OpenCV decodes; this is for the
videos the project writes for people: closed-loop trials, annotated episodes, LeRobot exports.
"""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import numpy as np

CODEC = "libx264"
PIX_FMT = "yuv420p"


class VideoWriter:
    """``with VideoWriter(path, fps) as w: w.write(rgb)``: H.264 frames of one size (taken from the
    first frame). yuv420p needs even sides: an odd width or height gets one edge-replicated pixel.
    x264 is deterministic for the same frames and settings, so a rerun writes the same bytes."""

    def __init__(self, path, fps: float, crf: int = 20, preset: str = "medium", pix_fmt: str = PIX_FMT):
        import av

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._av = av
        self._container = av.open(str(self.path), mode="w", format="mp4",
                                  options={"movflags": "+faststart"})  # playable before it has all loaded
        self._rate = Fraction(fps).limit_denominator(1001)
        self._opts = {"crf": str(crf), "preset": preset}
        self._pix_fmt = pix_fmt  # yuv420p plays everywhere; yuv444p keeps colour edges (not for browsers)
        self._stream = None
        self._size = None
        self.frames = 0

    def write(self, rgb: np.ndarray) -> None:
        rgb = np.asarray(rgb)
        if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
            raise ValueError(f"{self.path}: a frame must be RGB uint8 (height, width, 3), got {rgb.dtype} {rgb.shape}")
        if self._stream is None:
            self._size = rgb.shape[:2]
            s = self._container.add_stream(CODEC, rate=self._rate, options=self._opts)
            s.height, s.width = (v + v % 2 for v in self._size)
            s.pix_fmt = self._pix_fmt
            self._stream = s
        elif rgb.shape[:2] != self._size:
            raise ValueError(f"{self.path}: frame {self.frames} is {rgb.shape[1]}x{rgb.shape[0]}, "
                             f"the video is {self._size[1]}x{self._size[0]}")
        h, w = self._size
        if h % 2 or w % 2:
            rgb = np.pad(rgb, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")
        frame = self._av.VideoFrame.from_ndarray(np.ascontiguousarray(rgb), format="rgb24")
        for packet in self._stream.encode(frame):
            self._container.mux(packet)
        self.frames += 1

    def close(self) -> Path:
        if self._container is None:
            return self.path
        try:
            if self._stream is not None:
                for packet in self._stream.encode():  # flush the encoder's delayed frames
                    self._container.mux(packet)
        finally:
            self._container.close()
            self._container = None
        if self.frames == 0:
            self.path.unlink(missing_ok=True)
            raise ValueError(f"{self.path}: no frames to write")
        return self.path

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:  # an error mid-video: no half-written file is left looking like a video
            try:
                self._container.close()
            except Exception:  # noqa: BLE001 - the first error is the one to report
                pass
            self._container = None
            self.path.unlink(missing_ok=True)


def jpeg_roundtrip(bgr: np.ndarray, quality: int) -> np.ndarray:
    """A BGR uint8 frame as a JPEG of ``quality`` (libjpeg's 1-100) gives it back: what a camera's
    MJPEG stream does to a frame, compressed on the camera and decoded on the host (the world's
    ``mjpeg`` degradation, and the training's augmentation for it)."""
    import cv2

    ok, data = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise RuntimeError(f"JPEG encoding at quality {quality} failed")
    return cv2.imdecode(data, cv2.IMREAD_COLOR)


def write_video(path, frames, fps: float, **kw) -> Path:
    """Every RGB frame of ``frames`` (an iterable) as one H.264 MP4."""
    with VideoWriter(path, fps, **kw) as w:
        for f in frames:
            w.write(f)
    return w.path


def iter_video(path):
    """(t, rgb) for every frame of ``path``: t in seconds from the stream's first frame, rgb
    (height, width, 3) uint8. Decodes any codec PyAV's FFmpeg has (H.264, AV1 through libdav1d,
    MPEG-4), so LeRobot's AV1 videos read as well as ours."""
    import av

    with av.open(str(path)) as c:
        stream = c.streams.video[0]
        t0 = None
        for frame in c.decode(stream):
            t = float(frame.pts * stream.time_base) if frame.pts is not None else float(frame.time)
            t0 = t if t0 is None else t0
            yield t - t0, frame.to_ndarray(format="rgb24")


def read_video(path) -> np.ndarray:
    """Every frame of ``path`` as (n, height, width, 3) RGB uint8."""
    frames = [rgb for _, rgb in iter_video(path)]
    if not frames:
        raise ValueError(f"{path}: no decodable frames")
    return np.stack(frames)
