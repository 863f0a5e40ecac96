"""The episode format: one folder per teleoperated pour, as a rig (or the world) writes it.

    <episode_id>/
      video.mp4          camera, constant frame rate (25 fps), any resolution
      kinematics.csv     timestamp,vx,vy,vz,wx,wy,wz,tilt   (s, m/s, rad/s, rad)
      meta.json          scene, containers, drink, fps, resolution, source, operator, ...
      annotations.yaml   optional: human phase/state boundaries by frame
      ground_truth.csv   world only: per-frame volumes, flows and tilt
      ground_truth.json  world only: the episode's outcome and scenario

See ``docs/episode_format.md`` for the fields. ``validate_episode`` checks an
episode folder and returns every problem it finds, each naming the file and the
field, without modifying anything.
"""

from __future__ import annotations

import json
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from ehil.vocabulary.scenes import id_ranges

FORMAT_VERSION = 1
VIDEO = "video.mp4"
KINEMATICS = "kinematics.csv"
META = "meta.json"
ANNOTATIONS = "annotations.yaml"
GROUND_TRUTH = "ground_truth.csv"
GROUND_TRUTH_META = "ground_truth.json"

KINEMATICS_COLUMNS = ("timestamp", "vx", "vy", "vz", "wx", "wy", "wz", "tilt")
TILT_AXES = ("wx", "wy", "wz", "-wx", "-wy", "-wz")
SOURCES = ("sim", "teleop")
CONTAINER_SHAPES = ("cylinder", "cone", "bowl")

# meta.json: field -> (type, required)
META_FIELDS = {
    "format_version": (int, True),
    "episode_id": (str, True),
    "scene": (int, True),
    "source": (str, True),  # "sim" (the pouring world) or "teleop" (a real rig)
    "fps": ((int, float), True),
    "resolution": (list, True),  # [width, height] of the video
    "video_start_time": ((int, float), True),  # kinematics clock time of the first video frame
    "tilt_axis": (str, True),  # which angular-velocity column is the tilt rate, with its sign
    "target_container": (dict, True),  # shape, size, color, capacity_ml
    "source_container": (dict, False),
    "drink": (dict, True),  # type, color
    "operator": (str, True),
    "notes": (str, False),
    "success": (bool, False),  # the operator's own verdict, where the rig records one
}


@dataclass
class Problem:
    """One thing wrong with an episode: the file, the field (or row), and what."""

    file: str
    field: str
    message: str

    def __str__(self) -> str:
        return f"{self.file} [{self.field}]: {self.message}"


@dataclass
class EpisodeCheck:
    path: Path
    problems: list[Problem] = field(default_factory=list)
    meta: dict | None = None
    kinematics: pd.DataFrame | None = None
    annotations: dict | None = None
    video_frames: int | None = None
    ground_truth: pd.DataFrame | None = None  # ground_truth.csv, where the recording has one (the world's)
    truth: dict | None = None  # ground_truth.json

    @property
    def ok(self) -> bool:
        return not self.problems

    def add(self, file: str, field_: str, message: str) -> None:
        self.problems.append(Problem(file, field_, message))

    @property
    def reason(self) -> str:
        return "; ".join(str(p) for p in self.problems)


# --- writing ---------------------------------------------------------------------------------
def write_meta(path: Path, meta: dict) -> None:
    (path / META).write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n")


def write_kinematics(path: Path, kin: np.ndarray) -> None:
    """``kin``: (n, 8) in KINEMATICS_COLUMNS order."""
    df = pd.DataFrame(np.asarray(kin), columns=list(KINEMATICS_COLUMNS))
    df.to_csv(path / KINEMATICS, index=False, float_format="%.6f")


def write_annotations(path: Path, n_states: int, phases: dict, states: dict, success: bool | None = None) -> None:
    doc = {"n_states": int(n_states), "phases": {int(k): int(v) for k, v in phases.items()},
           "states": {int(k): int(v) for k, v in states.items()}}
    if success is not None:
        doc["success"] = bool(success)
    (path / ANNOTATIONS).write_text(yaml.safe_dump(doc, sort_keys=False))


# --- reading and checking -----------------------------------------------------------------------
def _non_finite(doc, prefix: str = ""):
    """(field, value) of every NaN or infinite number in a parsed JSON document."""
    items = doc.items() if isinstance(doc, dict) else enumerate(doc) if isinstance(doc, list) else ()
    for k, v in items:
        name = f"{prefix}{k}" if isinstance(doc, dict) else f"{prefix[:-1]}[{k}]"
        if isinstance(v, float) and not math.isfinite(v):
            yield name, v
        elif isinstance(v, (dict, list)):
            yield from _non_finite(v, f"{name}.")


def shown(path) -> str:
    """A path as text that prints anywhere: bytes that are not UTF-8 as \\x escapes."""
    return os.fsencode(str(path)).decode("utf-8", "backslashreplace")


def episode_id_problem(episode_id: str) -> str | None:
    """Why ``episode_id`` cannot name an episode's folder, or None. It becomes a folder name (the
    LeRobot import writes ``out_dir / episode_id``), so it is one plain path component."""
    if not episode_id.strip():
        return "is empty"
    bad = sorted({c for c in episode_id if c in "/\\" or ord(c) < 32 or c == "\x7f"})
    if bad:
        return f"{episode_id!r} contains {', '.join(repr(c) for c in bad)}: an id is one folder name, not a path"
    if episode_id in (".", "..") or episode_id.startswith("."):
        return f"{episode_id!r} would be a hidden or relative folder; start it with a letter or digit"
    if len(episode_id.encode("utf-8", "surrogatepass")) > 200:
        return f"is {len(episode_id)} characters long (at most 200)"
    return None


_DECIMAL_COMMA = re.compile(r"^\s*[+-]?\d+,\d+\s*$")


def _bad_cell(raw) -> str:
    """What is wrong with one cell of a CSV that should hold a finite number."""
    if raw is None or (isinstance(raw, float) and math.isnan(raw)) or (isinstance(raw, str) and not raw.strip()):
        return "missing"
    if isinstance(raw, str) and _DECIMAL_COMMA.match(raw):
        return f"{raw.strip()!r} has a decimal comma (write {raw.strip().replace(',', '.')!r})"
    try:
        float(raw)
    except (TypeError, ValueError):
        return f"{raw!r} is not a number"
    return f"{raw!r} is not finite"


def _number_problems(df: pd.DataFrame, columns) -> tuple[pd.DataFrame, str | None, str | None]:
    """``df``'s ``columns`` as numbers; with the first bad column and a message naming up to five
    bad cells (row numbers as in the file: the header is row 1), or Nones."""
    numeric = df[list(columns)].apply(pd.to_numeric, errors="coerce")
    bad = (numeric.isna() | ~np.isfinite(numeric.to_numpy(dtype=float, na_value=np.nan))).to_numpy()
    if not bad.any():
        return numeric, None, None
    rows, cols = np.nonzero(bad)
    cells = [f"row {r + 2} {columns[c]}: {_bad_cell(df.iat[r, df.columns.get_loc(columns[c])])}"
             for r, c in list(zip(rows, cols))[:5]]
    more = f" (and {len(rows) - 5} more)" if len(rows) > 5 else ""
    return numeric, columns[cols[0]], "; ".join(cells) + more


def _check_meta(chk: EpisodeCheck, known_scenes, fps: float) -> None:
    p = chk.path / META
    if not p.is_file():
        chk.add(META, "-", "missing")
        return
    try:
        meta = json.loads(p.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        chk.add(META, "-", f"not valid JSON ({e})")
        return
    if not isinstance(meta, dict):
        chk.add(META, "-", "must be a JSON object")
        return
    for name, (typ, required) in META_FIELDS.items():
        if name not in meta:
            if required:
                chk.add(META, name, "missing required field")
            continue
        value = meta[name]
        if typ in (int, (int, float)) and isinstance(value, bool) or not isinstance(value, typ):
            want = typ.__name__ if isinstance(typ, type) else "number"
            chk.add(META, name, f"expected {want}, got {type(value).__name__} {value!r}")
    for name, value in _non_finite(meta):  # JSON's NaN and Infinity parse as floats
        chk.add(META, name, f"{value!r} is not a finite number")
    if chk.problems:
        return
    why = episode_id_problem(meta["episode_id"])
    if why:
        chk.add(META, "episode_id", why)
    if meta["format_version"] != FORMAT_VERSION:
        chk.add(META, "format_version", f"version {meta['format_version']} is not {FORMAT_VERSION}")
    if meta["source"] not in SOURCES:
        chk.add(META, "source", f"{meta['source']!r} is not one of {SOURCES}")
    if meta["tilt_axis"] not in TILT_AXES:
        chk.add(META, "tilt_axis", f"{meta['tilt_axis']!r} is not one of {TILT_AXES}")
    if known_scenes is not None and meta["scene"] not in known_scenes:
        chk.add(META, "scene", f"unknown scene {meta['scene']} (known: {id_ranges(known_scenes)})")
    if not math.isclose(float(meta["fps"]), fps, rel_tol=1e-3):
        chk.add(META, "fps", f"frame rate {meta['fps']} is not the pipeline's {fps:g} Hz")
    res = meta["resolution"]
    if len(res) != 2 or not all(isinstance(v, int) and v > 0 for v in res):
        chk.add(META, "resolution", f"expected [width, height] in pixels, got {res!r}")
    tc = meta["target_container"]
    if tc.get("shape") not in CONTAINER_SHAPES:
        chk.add(META, "target_container.shape", f"{tc.get('shape')!r} is not one of {CONTAINER_SHAPES}")
    cap = tc.get("capacity_ml")
    if not isinstance(cap, (int, float)) or isinstance(cap, bool) or not cap > 0:
        chk.add(META, "target_container.capacity_ml", f"expected a positive number, got {cap!r}")
    chk.meta = meta


def _check_kinematics(chk: EpisodeCheck) -> None:
    p = chk.path / KINEMATICS
    if not p.is_file():
        chk.add(KINEMATICS, "-", "missing")
        return
    try:
        df = pd.read_csv(p)
    except Exception as e:  # pandas raises several types for unparsable CSV
        chk.add(KINEMATICS, "-", f"unreadable CSV ({e.__class__.__name__}: {e})")
        return
    missing = [c for c in KINEMATICS_COLUMNS if c not in df.columns]
    if missing:
        chk.add(KINEMATICS, ",".join(missing), "missing columns")
        return
    df = df[list(KINEMATICS_COLUMNS)]
    if len(df) < 2:
        chk.add(KINEMATICS, "-", f"only {len(df)} rows")
        return
    numeric, column, message = _number_problems(df, KINEMATICS_COLUMNS)
    if column:
        chk.add(KINEMATICS, column, message)
        return
    ts = numeric["timestamp"].to_numpy()
    d = np.diff(ts)
    if (d <= 0).any():
        i = int(np.argmax(d <= 0))
        kind = "duplicated" if d[i] == 0 else "decreasing"
        chk.add(KINEMATICS, "timestamp", f"{kind} timestamp at row {i + 3} ({float(ts[i + 1]):.6f} s after "
                                         f"{float(ts[i]):.6f} s); timestamps must increase")
        return
    chk.kinematics = numeric


def _check_annotations(chk: EpisodeCheck) -> None:
    p = chk.path / ANNOTATIONS
    if not p.exists():
        return
    try:
        doc = yaml.safe_load(p.read_text())
    except yaml.YAMLError as e:
        chk.add(ANNOTATIONS, "-", f"not valid YAML ({e})")
        return
    if not isinstance(doc, dict):
        chk.add(ANNOTATIONS, "-", "must be a mapping with n_states, phases and states")
        return
    n = doc.get("n_states")
    if not isinstance(n, int) or n < 2:
        chk.add(ANNOTATIONS, "n_states", f"expected an integer N >= 2, got {n!r}")
        return
    for key, hi in (("phases", 3), ("states", n + 1)):
        b = doc.get(key)
        if not isinstance(b, dict) or not b:
            chk.add(ANNOTATIONS, key, "expected a mapping 'first frame: label'")
            return
        if not all(isinstance(k, int) and isinstance(v, int) for k, v in b.items()):
            chk.add(ANNOTATIONS, key, "frames and labels must be integers")
            return
        if 0 not in b:
            chk.add(ANNOTATIONS, key, "must give the label of frame 0")
        early = sorted(k for k in b if k < 0)
        if early:
            chk.add(ANNOTATIONS, key, f"frames {early} before the video's first frame (0)")
        bad = [v for v in b.values() if not 0 <= v <= hi]
        if bad:
            chk.add(ANNOTATIONS, key, f"labels {bad} outside 0..{hi}")
    if "success" in doc and not isinstance(doc["success"], bool):
        chk.add(ANNOTATIONS, "success", f"expected true or false, got {doc['success']!r}")
    if not chk.problems:
        chk.annotations = doc


def _check_video(chk: EpisodeCheck, decode: bool) -> None:
    import cv2

    p = chk.path / VIDEO
    if not p.is_file():
        chk.add(VIDEO, "-", "missing")
        return
    cap = cv2.VideoCapture(str(p))
    try:
        if not cap.isOpened():
            chk.add(VIDEO, "-", "cannot be opened as a video")
            return
        fps = cap.get(cv2.CAP_PROP_FPS)
        w, h = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
        meta = chk.meta
        if meta is not None:
            if not math.isclose(fps, float(meta["fps"]), rel_tol=1e-3):
                chk.add(VIDEO, "fps", f"video runs at {fps:g} fps but meta.json says {meta['fps']}")
            if [w, h] != list(meta["resolution"]):
                chk.add(VIDEO, "resolution", f"video is {w}x{h} but meta.json says {meta['resolution']}")
        if decode:
            count = 0
            while cap.grab():
                count += 1
            if count == 0:
                chk.add(VIDEO, "-", "no decodable frames")
            elif n > 0 and count < n:
                chk.add(VIDEO, "frames", f"truncated: {count} decodable frames of {n} in the header")
            n = count
        chk.video_frames = n
    finally:
        cap.release()


def _check_ground_truth(chk: EpisodeCheck) -> None:
    """ground_truth.csv and ground_truth.json, where the recording has them (the world writes them;
    a rig has none). Volumes (``*_ml``) and flows (``*_ml_s``) are finite and not negative."""
    p = chk.path / GROUND_TRUTH
    if p.is_file():
        try:
            gt = pd.read_csv(p)
        except Exception as e:  # pandas raises several types for unparsable CSV
            chk.add(GROUND_TRUTH, "-", f"unreadable CSV ({e.__class__.__name__}: {e})")
        else:
            # numbers, where any value of a column is one (the world's operator_mode is text)
            columns = [c for c in gt.columns if c != "frame" and pd.to_numeric(gt[c], errors="coerce").notna().any()]
            numeric, column, message = _number_problems(gt, columns) if columns else (gt, None, None)
            if column:
                chk.add(GROUND_TRUTH, column, message)
            else:
                for c in (c for c in columns if c.endswith(("_ml", "_ml_s"))):
                    negative = np.flatnonzero(numeric[c].to_numpy() < 0)
                    if len(negative):
                        r = int(negative[0])
                        chk.add(GROUND_TRUTH, c, f"negative volume {float(numeric[c].iat[r]):g} at row {r + 2}"
                                                 f"{f' (and {len(negative) - 1} more rows)' if len(negative) > 1 else ''}"
                                                 "; volumes and flows are at least 0")
                        break
                else:
                    chk.ground_truth = gt
    p = chk.path / GROUND_TRUTH_META
    if p.is_file():
        try:
            truth = json.loads(p.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as e:
            chk.add(GROUND_TRUTH_META, "-", f"not valid JSON ({e})")
        else:
            if isinstance(truth, dict):
                chk.truth = truth
            else:
                chk.add(GROUND_TRUTH_META, "-", "must be a JSON object")


FILES = (META, VIDEO, KINEMATICS, ANNOTATIONS, GROUND_TRUTH, GROUND_TRUTH_META)


def _check_place(chk: EpisodeCheck, root: Path | None) -> None:
    """The folder's name is text, and the folder and its files are inside ``root`` (links out are
    refused: ingest reads what is in the input folder, nothing else)."""
    try:
        str(chk.path).encode("utf-8")
    except UnicodeEncodeError:
        chk.add("-", "folder name", f"{shown(chk.path.name)!r} is not valid UTF-8; rename the folder")
        return
    if root is None:
        return
    inside = Path(root).resolve()
    target = chk.path.resolve()
    if not target.is_relative_to(inside):
        chk.add("-", "folder", f"a link to {target}, outside the input folder {root}; copy the episode in instead")
        return
    for name in FILES:
        f = chk.path / name
        if f.is_symlink() and not f.resolve().is_relative_to(inside):
            chk.add(name, "-", f"a link to {f.resolve()}, outside the input folder {root}; copy the file in instead")


def validate_episode(path: Path, known_scenes=None, fps: float = 25.0, decode: bool = True,
                     root: Path | None = None) -> EpisodeCheck:
    """Check one episode folder against the format. ``decode`` reads every frame (catches
    truncation); ``root``: the input folder it must lie in (links out of it are refused). The
    video is opened only once the folder's name and meta.json have passed."""
    chk = EpisodeCheck(Path(path))
    _check_place(chk, root)
    if chk.problems:
        return chk
    if not chk.path.is_dir():
        chk.add("-", "-", "not a directory")
        return chk
    _check_meta(chk, known_scenes, fps)
    _check_kinematics(chk)
    _check_annotations(chk)
    _check_ground_truth(chk)
    if chk.meta is not None:
        _check_video(chk, decode)
    if chk.ok:
        check_lengths(chk)
    return chk


def check_lengths(chk: EpisodeCheck) -> None:
    """Video and kinematics must cover the same time span (to within one frame)."""
    fps = float(chk.meta["fps"])
    ts = chk.kinematics["timestamp"].to_numpy()
    t0 = float(chk.meta["video_start_time"])
    video_end = t0 + (chk.video_frames - 1) / fps
    if ts[0] > t0 + 0.5 / fps or ts[-1] < video_end - 1.0 / fps:
        chk.add(KINEMATICS, "timestamp",
                f"kinematics cover {ts[0]:.3f}-{ts[-1]:.3f} s but the video's {chk.video_frames} frames span "
                f"{t0:.3f}-{video_end:.3f} s: video and kinematics differ in length")
    elif ts[-1] > video_end + 1.5 / fps:
        chk.add(KINEMATICS, "timestamp",
                f"kinematics run to {ts[-1]:.3f} s, past the video's last frame at {video_end:.3f} s: "
                "video and kinematics differ in length")
    if chk.ground_truth is not None and len(chk.ground_truth) != chk.video_frames:
        chk.add(GROUND_TRUTH, "-", f"{len(chk.ground_truth)} rows for {chk.video_frames} video frames")
    if chk.annotations is not None:
        for key in ("phases", "states"):
            late = [f for f in chk.annotations[key] if f >= chk.video_frames]
            if late:
                chk.add(ANNOTATIONS, key, f"frames {late} beyond the video's {chk.video_frames} frames")


def find_episodes(root: Path) -> list[Path]:
    """Episode folders under ``root``: every directory holding a meta.json or a video.mp4, and
    every other folder directly under ``root`` that holds none (an empty or half-copied episode:
    it is validated, and quarantined for what it lacks, rather than skipped without a word).
    ``root`` itself when it is one episode folder. Hidden folders (.dvc, .git) are not episodes."""
    root = Path(root)
    found = {p.parent for pat in (META, VIDEO) for p in root.rglob(pat)
             if not any(part.startswith(".") for part in p.relative_to(root).parts)}
    if root not in found:
        found |= {d for d in root.iterdir() if d.is_dir() and not d.name.startswith(".")
                  and not any(f == d or d in f.parents for f in found)}
    return sorted(found)


def tilt_rate(kinematics: pd.DataFrame, tilt_axis: str) -> np.ndarray:
    """The angular velocity about the wrist roll axis, signed like the tilt."""
    sign = -1.0 if tilt_axis.startswith("-") else 1.0
    return sign * kinematics[tilt_axis.lstrip("-")].to_numpy(dtype=float)


def expand_boundaries(boundaries: dict, n_frames: int) -> np.ndarray:
    """{first frame: label} to one label per frame."""
    out = np.empty(n_frames, dtype=np.int64)
    starts = sorted(boundaries)
    for i, f in enumerate(starts):
        end = starts[i + 1] if i + 1 < len(starts) else n_frames
        out[f:end] = boundaries[f]
    return out


def boundaries_of(labels: np.ndarray) -> dict:
    """One label per frame to {first frame: label}: the inverse of ``expand_boundaries``."""
    labels = np.asarray(labels)
    change = np.flatnonzero(np.diff(labels)) + 1
    return {int(f): int(labels[f]) for f in np.concatenate([[0], change])}
