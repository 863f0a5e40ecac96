"""LeRobot's dataset format (v3.0) in and out, read and written directly with pyarrow and PyAV
(the ``lerobot`` package needs an older torch than this project's).

    python -m ehil.data.lerobot export data/episodes lerobot/pouring      # demonstrations -> LeRobot v3
    python -m ehil.data.lerobot import lerobot/pouring recordings/        # LeRobot v3 -> episode folders

The layout is LeRobot's (``lerobot/datasets/utils.py``, CODEBASE_VERSION "v3.0")::

    meta/info.json                                   codebase_version, fps, features, path templates, totals
    meta/stats.json                                  min, max, mean, std, count of every feature
    meta/tasks.parquet                               index ``task`` (the instruction), column ``task_index``
    meta/episodes/chunk-000/file-000.parquet         one row per episode: length, tasks, the rows and the
                                                     stretch of video file it owns, its stats
    data/chunk-000/file-000.parquet                  one row per frame: the features, timestamp,
                                                     frame_index, episode_index, index, task_index
    videos/<camera>/chunk-000/file-000.mp4           the episodes' frames one after another (H.264)

An episode maps to it frame by frame, at the video's frame times (as ingest aligns it):

    observation.images.camera  the camera (video)
    observation.state          [tilt]: the wrist roll of the source container (rad)
    action                     [vx, vy, vz, wx, wy, wz]: the velocity commanded from that frame on
    annotation.phase / .state  a person's labels per frame, where every episode has annotations.yaml
    ground_truth.<column>      the world's per-frame truth, where every episode has ground_truth.csv

and per episode, in the episodes table, ``ehil.meta`` (meta.json), ``ehil.annotations`` and
``ehil.ground_truth`` (ground_truth.json) as JSON text, so an export imports back to the same
episodes. A LeRobot dataset recorded elsewhere has none of these: ``import_lerobot`` then takes
the camera, the tilt (a feature and an index or a name), optionally the 6-D velocity, and the
meta.json fields the format needs (scene, containers, drink, operator) from its arguments.
Every imported episode goes through the episode format's validator, as a recording does.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import yaml
from tqdm import tqdm

from ehil.vocabulary import episode_format as fmt
from ehil.vocabulary.video import VideoWriter, iter_video

CODEBASE_VERSION = "v3.0"
INFO = "meta/info.json"
STATS = "meta/stats.json"
TASKS = "meta/tasks.parquet"
CHUNK_FILE = "chunk-{chunk_index:03d}/file-{file_index:03d}"
EPISODES_PATH = "meta/episodes/" + CHUNK_FILE + ".parquet"
DATA_PATH = "data/" + CHUNK_FILE + ".parquet"
VIDEO_PATH = "videos/{video_key}/" + CHUNK_FILE + ".mp4"
CHUNKS_SIZE = 1000  # files per chunk folder (LeRobot's DEFAULT_CHUNK_SIZE)
DATA_FILE_MB = 100  # LeRobot's DEFAULT_DATA_FILE_SIZE_IN_MB
VIDEO_FILE_MB = 200  # LeRobot's DEFAULT_VIDEO_FILE_SIZE_IN_MB
DEFAULT_FEATURES = ("timestamp", "frame_index", "episode_index", "index", "task_index")

CAMERA = "observation.images.camera"
STATE = "observation.state"
ACTION = "action"
VELOCITY_NAMES = ("vx", "vy", "vz", "wx", "wy", "wz")
PHASE = "annotation.phase"
STATE_LABEL = "annotation.state"
GROUND_TRUTH = "ground_truth."
META_COLUMN, ANNOTATIONS_COLUMN, GROUND_TRUTH_COLUMN = "ehil.meta", "ehil.annotations", "ehil.ground_truth"
# A dataset's video: H.264 yuv420p as LeRobot records it (its decoders and the Hub's viewer play it),
# near-transparent (mean error 1.8 grey levels on the world's textured frames, most of it the 4:2:0
# chroma). An imported episode's video is for OpenCV, not a browser: 4:4:4 at a lower crf, so the
# import adds less than the export took (mean error 1.0).
EXPORT_VIDEO = {"crf": 16, "preset": "veryfast"}
IMPORT_VIDEO = {"crf": 12, "preset": "veryfast", "pix_fmt": "yuv444p"}


class LeRobotError(ValueError):
    """A LeRobot dataset (or an export's input) that cannot be used; names the file and the field."""


def task_of(meta: dict) -> str:
    """The instruction LeRobot stores per episode: what is poured into what."""
    t = meta.get("target_container", {})
    return f"pour {meta.get('drink', {}).get('type', 'the drink')} into the {t.get('color', '')} {t.get('shape', 'container')}".replace("  ", " ")


# --- export ------------------------------------------------------------------------------------------
def _episode_frames(path: Path, n: int):
    import cv2

    cap = cv2.VideoCapture(str(path / fmt.VIDEO))
    try:
        for _ in range(n):
            ok, img = cap.read()
            if not ok:
                break
            yield cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    finally:
        cap.release()


def _stats(values: np.ndarray) -> dict:
    """LeRobot's per-feature statistics of (n, d) values."""
    v = np.asarray(values, dtype=np.float64).reshape(len(values), -1)
    return {"min": v.min(0).tolist(), "max": v.max(0).tolist(), "mean": v.mean(0).tolist(),
            "std": v.std(0).tolist(), "count": [int(len(v))]}


def _image_stats(sums: np.ndarray, squares: np.ndarray, lo: np.ndarray, hi: np.ndarray, count: int) -> dict:
    """Per-channel statistics of frames scaled to [0, 1], shaped (3, 1, 1) as LeRobot's."""
    mean = sums / count
    std = np.sqrt(np.maximum(squares / count - mean ** 2, 0.0))
    shape = lambda a: np.asarray(a, dtype=float).reshape(3, 1, 1).tolist()  # noqa: E731
    return {"min": shape(lo), "max": shape(hi), "mean": shape(mean), "std": shape(std), "count": [int(count)]}


def _aggregate(stats: list[dict]) -> dict:
    """Dataset statistics from per-episode ones (count-weighted mean and pooled variance)."""
    counts = np.array([s["count"][0] for s in stats], dtype=float)
    means = [np.asarray(s["mean"], dtype=float) for s in stats]
    stds = [np.asarray(s["std"], dtype=float) for s in stats]
    total = counts.sum()
    mean = sum(c * m for c, m in zip(counts, means)) / total
    var = sum(c * (sd ** 2 + (m - mean) ** 2) for c, m, sd in zip(counts, means, stds)) / total
    return {"min": np.minimum.reduce([np.asarray(s["min"], dtype=float) for s in stats]).tolist(),
            "max": np.maximum.reduce([np.asarray(s["max"], dtype=float) for s in stats]).tolist(),
            "mean": mean.tolist(), "std": np.sqrt(var).tolist(), "count": [int(total)]}


@dataclass
class _Files:
    """Which chunk and file the next episode goes to, moving on when a file reaches its size."""

    limit_mb: float
    chunk: int = 0
    file: int = 0

    def next(self) -> None:
        self.file += 1
        if self.file == CHUNKS_SIZE:
            self.chunk, self.file = self.chunk + 1, 0


def export_lerobot(episodes_dir, out_dir, robot_type: str | None = None, fps: int = 25, known_scenes=None,
                   progress: bool = True, video_file_mb: float = VIDEO_FILE_MB, data_file_mb: float = DATA_FILE_MB) -> dict:
    """Every episode under ``episodes_dir`` as one LeRobot v3 dataset in ``out_dir`` (see the module's
    doc). Every episode must pass the episode format's validator: a bad one is named, with its
    problems, and nothing is written. ``out_dir`` must not exist (nothing is overwritten); the
    dataset is written beside it and moved into place when complete. Returns meta/info.json."""
    episodes_dir, out_dir = Path(episodes_dir), Path(out_dir)
    if out_dir.exists():
        raise LeRobotError(f"{out_dir}: already exists; LeRobot datasets are written to a new folder")
    paths = fmt.find_episodes(episodes_dir) if episodes_dir.is_dir() else []
    if not paths:
        raise LeRobotError(f"{episodes_dir}: no episode folders found")
    checks = [fmt.validate_episode(p, known_scenes=known_scenes, fps=fps, decode=False) for p in paths]
    bad = [c for c in checks if not c.ok]
    if bad:
        raise LeRobotError("episodes that are not valid, nothing exported:\n" + "\n".join(
            f"  {c.path}: {c.reason}" for c in bad))
    sizes = {tuple(c.meta["resolution"]) for c in checks}
    if len(sizes) > 1:
        raise LeRobotError(f"{episodes_dir}: episodes of several resolutions {sorted(sizes)}; a LeRobot camera "
                           f"feature has one shape: export them as separate datasets")
    width, height = sizes.pop()
    with_labels = all(c.annotations is not None for c in checks)
    gt_columns = _common_ground_truth_columns(paths)
    tmp = out_dir.with_name(out_dir.name + ".partial")
    if tmp.exists():
        shutil.rmtree(tmp)
    try:
        info = _write_export(tmp, checks, width, height, fps, robot_type, with_labels, gt_columns, progress,
                             video_file_mb, data_file_mb)
        tmp.rename(out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return info


def _common_ground_truth_columns(paths) -> list[str] | None:
    cols = None
    for p in paths:
        f = Path(p) / fmt.GROUND_TRUTH
        if not f.is_file():
            return None
        head = [c for c in pd.read_csv(f, nrows=1).columns if c != "frame"]
        cols = head if cols is None else [c for c in cols if c in head]
    return cols


def _write_export(root: Path, checks, width: int, height: int, fps: float, robot_type, with_labels: bool,
                  gt_columns, progress: bool, video_file_mb: float, data_file_mb: float) -> dict:
    tasks: dict[str, int] = {}
    episodes, data_tables, per_feature_stats = [], [], {}
    video_files, data_files = _Files(video_file_mb), _Files(data_file_mb)
    writer, video_t, data_bytes, index = None, 0.0, 0, 0
    gt_types: dict[str, str] = {}
    for chk in tqdm(checks, desc="exporting to LeRobot v3", unit="episode", disable=not progress):
        path, meta = chk.path, chk.meta
        n = chk.video_frames
        if writer is None:
            writer = VideoWriter(root / VIDEO_PATH.format(video_key=CAMERA, chunk_index=video_files.chunk,
                                                         file_index=video_files.file), fps, **EXPORT_VIDEO)
        start_frames = writer.frames
        sums, squares = np.zeros(3), np.zeros(3)
        lo, hi = np.ones(3), np.zeros(3)
        for i, rgb in enumerate(_episode_frames(path, n)):
            writer.write(rgb)
            if i % 10 == 0:  # image statistics from every 10th frame, as LeRobot samples them
                px = rgb.reshape(-1, 3).astype(np.float64) / 255.0
                sums += px.mean(0)
                squares += (px ** 2).mean(0)
                lo, hi = np.minimum(lo, px.min(0)), np.maximum(hi, px.max(0))
        n_written = writer.frames - start_frames
        if n_written != n:
            raise LeRobotError(f"{path / fmt.VIDEO}: {n_written} decodable frames of {n} in the header")
        sampled = len(range(0, n, 10))
        t = float(meta["video_start_time"]) + np.arange(n) / float(meta["fps"])
        kin = chk.kinematics
        ts = kin["timestamp"].to_numpy()
        aligned = {c: np.interp(t, ts, kin[c].to_numpy()) for c in fmt.KINEMATICS_COLUMNS[1:]}
        task = task_of(meta)
        task_index = tasks.setdefault(task, len(tasks))
        ep_index = len(episodes)
        # LeRobot stores a feature of shape [1] as a scalar column, a longer one as a fixed-size list.
        table = {
            STATE: aligned["tilt"].astype(np.float32),
            ACTION: np.stack([aligned[c] for c in VELOCITY_NAMES], axis=1).astype(np.float32),
            "timestamp": (np.arange(n) / float(fps)).astype(np.float32),
            "frame_index": np.arange(n, dtype=np.int64),
            "episode_index": np.full(n, ep_index, dtype=np.int64),
            "index": np.arange(index, index + n, dtype=np.int64),
            "task_index": np.full(n, task_index, dtype=np.int64),
        }
        if with_labels:
            table[PHASE] = fmt.expand_boundaries(chk.annotations["phases"], n)
            table[STATE_LABEL] = fmt.expand_boundaries(chk.annotations["states"], n)
        gt_doc = None
        if gt_columns is not None:
            gt = pd.read_csv(path / fmt.GROUND_TRUTH)
            if len(gt) != n:
                raise LeRobotError(f"{path / fmt.GROUND_TRUTH}: {len(gt)} rows for {n} video frames")
            for c in gt_columns:
                numeric = pd.api.types.is_numeric_dtype(gt[c])
                table[GROUND_TRUTH + c] = gt[c].to_numpy(dtype=np.float32) if numeric else gt[c].astype(str).to_numpy()
                if c not in gt_types:
                    gt_types[c] = "float32" if numeric else "string"
            gt_json = path / fmt.GROUND_TRUTH_META
            gt_doc = gt_json.read_text() if gt_json.is_file() else None
        stats = {CAMERA: _image_stats(sums, squares, lo, hi, sampled)}
        for key, col in table.items():
            if np.asarray(col).dtype.kind in "fiub":  # LeRobot keeps no statistics of text
                stats[key] = _stats(col)
        for key, st in stats.items():
            per_feature_stats.setdefault(key, []).append(st)
        df = _arrow_table(table)
        data_tables.append(df)
        ep = {"episode_index": ep_index, "tasks": [task], "length": n,
              "data/chunk_index": data_files.chunk, "data/file_index": data_files.file,
              "dataset_from_index": index, "dataset_to_index": index + n,
              f"videos/{CAMERA}/chunk_index": video_files.chunk, f"videos/{CAMERA}/file_index": video_files.file,
              f"videos/{CAMERA}/from_timestamp": video_t, f"videos/{CAMERA}/to_timestamp": video_t + n / float(fps),
              "meta/episodes/chunk_index": 0, "meta/episodes/file_index": 0,
              META_COLUMN: json.dumps(meta, sort_keys=True),
              ANNOTATIONS_COLUMN: json.dumps(chk.annotations) if chk.annotations is not None else None,
              GROUND_TRUTH_COLUMN: gt_doc}
        for key, st in stats.items():
            for stat, v in st.items():
                ep[f"stats/{key}/{stat}"] = v
        episodes.append(ep)
        index += n
        video_t += n / float(fps)
        data_bytes += df.nbytes
        if writer.path.stat().st_size >= video_file_mb * 2 ** 20:  # the next episode opens a new file
            writer.close()
            writer, video_t = None, 0.0
            video_files.next()
        if data_bytes >= data_file_mb * 2 ** 20:
            _write_data(root, data_tables, data_files)
            data_tables, data_bytes = [], 0
            data_files.next()
    if writer is not None:
        writer.close()
    if data_tables:
        _write_data(root, data_tables, data_files)
    features = {
        CAMERA: {"dtype": "video", "shape": [height, width, 3], "names": ["height", "width", "channels"],
                 "info": {"video.height": height, "video.width": width, "video.codec": "h264",
                          "video.pix_fmt": "yuv420p", "video.is_depth_map": False, "video.fps": fps,
                          "video.channels": 3, "has_audio": False}},
        STATE: {"dtype": "float32", "shape": [1], "names": ["tilt"]},
        ACTION: {"dtype": "float32", "shape": [6], "names": list(VELOCITY_NAMES)},
    }
    if with_labels:
        features[PHASE] = {"dtype": "int64", "shape": [1], "names": ["phase"]}
        features[STATE_LABEL] = {"dtype": "int64", "shape": [1], "names": ["state"]}
    for c, dtype in gt_types.items():
        features[GROUND_TRUTH + c] = {"dtype": dtype, "shape": [1], "names": None}
    features |= {"timestamp": {"dtype": "float32", "shape": [1], "names": None},
                 **{k: {"dtype": "int64", "shape": [1], "names": None} for k in DEFAULT_FEATURES[1:]}}
    info = {"codebase_version": CODEBASE_VERSION, "robot_type": robot_type, "total_episodes": len(episodes),
            "total_frames": index, "total_tasks": len(tasks), "chunks_size": CHUNKS_SIZE,
            "data_files_size_in_mb": data_file_mb, "video_files_size_in_mb": video_file_mb, "fps": fps,
            "splits": {"train": f"0:{len(episodes)}"}, "data_path": DATA_PATH, "video_path": VIDEO_PATH,
            "features": features}
    (root / "meta").mkdir(parents=True, exist_ok=True)
    (root / INFO).write_text(json.dumps(info, indent=4) + "\n")
    (root / STATS).write_text(json.dumps({k: _aggregate(v) for k, v in per_feature_stats.items()}, indent=4) + "\n")
    pd.DataFrame({"task_index": list(tasks.values())}, index=pd.Index(list(tasks), name="task")).to_parquet(root / TASKS)
    ep_path = root / EPISODES_PATH.format(chunk_index=0, file_index=0)
    ep_path.parent.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(episodes).to_parquet(ep_path, index=False)
    return info


def _arrow_table(columns: dict):
    import pyarrow as pa

    arrays = {}
    for key, values in columns.items():
        values = np.asarray(values)
        if values.ndim == 2:
            arrays[key] = pa.FixedSizeListArray.from_arrays(pa.array(values.reshape(-1)), values.shape[1])
        else:
            arrays[key] = pa.array(values)
    return pa.table(arrays)


def _write_data(root: Path, tables, files: _Files) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    path = root / DATA_PATH.format(chunk_index=files.chunk, file_index=files.file)
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.concat_tables(tables), path)


# --- import ------------------------------------------------------------------------------------------
@dataclass
class ImportResult:
    out_dir: Path
    written: list[Path] = field(default_factory=list)
    invalid: dict = field(default_factory=dict)  # episode folder -> its problems (kept, for a person to fix)

    @property
    def ok(self) -> bool:
        return not self.invalid


def _feature_index(info: dict, spec: str, what: str) -> tuple[str, int]:
    """``feature`` or ``feature:index`` or ``feature:name`` to (feature, index)."""
    name, _, sub = spec.partition(":")
    features = info["features"]
    if name not in features:
        raise LeRobotError(f"{INFO} [features]: no feature {name!r} for the {what} "
                           f"(features: {', '.join(sorted(features))})")
    shape = features[name].get("shape") or [1]
    names = features[name].get("names")
    if isinstance(names, dict):  # older LeRobot datasets: {"motors": [...]}
        names = next(iter(names.values()), None)
    if not sub:
        if int(np.prod(shape)) != 1:
            raise LeRobotError(f"{INFO} [features.{name}]: has {int(np.prod(shape))} values; name the {what}'s "
                               f"as {name}:INDEX or {name}:NAME (names: {names})")
        return name, 0
    if sub.isdigit():
        i = int(sub)
    elif names and sub in names:
        i = names.index(sub)
    else:
        raise LeRobotError(f"{INFO} [features.{name}.names]: no {sub!r} for the {what} (names: {names})")
    if i >= int(np.prod(shape)):
        raise LeRobotError(f"{INFO} [features.{name}.shape]: index {i} for the {what} is outside {shape}")
    return name, i


def read_info(dataset_dir) -> dict:
    """meta/info.json of a LeRobot v3 dataset, checked for what an import needs."""
    path = Path(dataset_dir) / INFO
    if not path.is_file():
        raise LeRobotError(f"{path}: missing; is {dataset_dir} a LeRobot dataset folder?")
    try:
        info = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise LeRobotError(f"{path}: not valid JSON ({e})") from e
    for key in ("codebase_version", "fps", "features", "data_path"):
        if key not in info:
            raise LeRobotError(f"{path} [{key}]: missing required field")
    version = str(info["codebase_version"])
    if not version.startswith("v3."):
        raise LeRobotError(f"{path} [codebase_version]: {version} is not LeRobot's v3 format; convert it first "
                           f"(lerobot's convert_dataset_v21_to_v30)")
    return info


def import_lerobot(dataset_dir, out_dir, camera: str | None = None, tilt: str | None = None,
                   velocity: str | None = None, tilt_axis: str = "wz", meta: dict | None = None,
                   fps: float = 25.0, known_scenes=None, progress: bool = True) -> ImportResult:
    """Every episode of the LeRobot v3 dataset in ``dataset_dir`` as an episode folder under ``out_dir``,
    then validated as a recording is (``ImportResult.invalid`` names what fails, by file and field;
    such folders are written, for a person to fix, not silently dropped).

    An ehil export carries everything (meta.json, annotations, ground truth). For another dataset:
    ``camera`` (a video feature; default: the only one), ``tilt`` (``feature:index`` or
    ``feature:name``; default: a state feature whose names hold "tilt"), ``velocity`` (a 6-value
    feature in vx, vy, vz, wx, wy, wz order; default: none, the tilt rate is then the tilt's time
    derivative on ``tilt_axis`` and the rest zero) and ``meta`` (meta.json fields: scene,
    target_container, drink, operator, ...; an episode's own ``ehil.meta`` wins)."""
    dataset_dir, out_dir = Path(dataset_dir), Path(out_dir)
    info = read_info(dataset_dir)
    if not math.isclose(float(info["fps"]), fps, rel_tol=1e-3):
        raise LeRobotError(f"{dataset_dir / INFO} [fps]: {info['fps']} fps is not the pipeline's {fps:g} Hz "
                           f"(episodes are not resampled)")
    features = info["features"]
    videos = [k for k, f in features.items() if f.get("dtype") == "video"]
    if camera is None:
        if len(videos) != 1:
            raise LeRobotError(f"{dataset_dir / INFO} [features]: {len(videos)} video features {videos}; "
                               f"name the camera (--camera)")
        camera = videos[0]
    elif camera not in videos:
        raise LeRobotError(f"{dataset_dir / INFO} [features.{camera}]: not a video feature (video features: {videos})")
    if tilt is None:
        tilt = next((f"{k}:tilt" for k, f in features.items() if isinstance(f.get("names"), list)
                     and "tilt" in f["names"] and f.get("dtype") != "video"), None)
        if tilt is None:
            raise LeRobotError(f"{dataset_dir / INFO} [features]: no feature names a 'tilt'; say which holds the "
                               f"wrist's tilt (--tilt FEATURE:INDEX)")
    tilt_feature, tilt_i = _feature_index(info, tilt, "tilt")
    if velocity is None and ACTION in features and features[ACTION].get("names") == list(VELOCITY_NAMES):
        velocity = ACTION
    if velocity is not None:
        if velocity not in features or int(np.prod(features[velocity].get("shape") or [1])) != 6:
            raise LeRobotError(f"{dataset_dir / INFO} [features.{velocity}]: the velocity must be a feature of 6 "
                               f"values (vx, vy, vz, wx, wy, wz)")
    episodes = _read_table(dataset_dir, "meta/episodes", "episodes")
    for col in ("episode_index", "length", f"videos/{camera}/from_timestamp", f"videos/{camera}/to_timestamp"):
        if col not in episodes:
            raise LeRobotError(f"{dataset_dir}/meta/episodes [{col}]: missing column")
    data = _read_table(dataset_dir, "data", "data")
    for col in ("episode_index", "frame_index", "timestamp", tilt_feature, *([velocity] if velocity else [])):
        if col not in data:
            raise LeRobotError(f"{dataset_dir}/data [{col}]: missing column")
    out_dir.mkdir(parents=True, exist_ok=True)
    result = ImportResult(out_dir)
    episodes = episodes.sort_values("episode_index")
    by_file = {}
    for row in episodes.to_dict("records"):
        key = (int(row.get(f"videos/{camera}/chunk_index", 0)), int(row.get(f"videos/{camera}/file_index", 0)))
        by_file.setdefault(key, []).append(row)
    bar = tqdm(total=len(episodes), desc="importing LeRobot episodes", unit="episode", disable=not progress)
    for (chunk, file), rows in sorted(by_file.items()):
        video = dataset_dir / info.get("video_path", VIDEO_PATH).format(video_key=camera, chunk_index=chunk, file_index=file)
        if not video.is_file():
            raise LeRobotError(f"{video}: missing (episodes {[int(r['episode_index']) for r in rows]} point to it)")
        for row, frames in _split_video(video, rows, camera, float(info["fps"])):
            ep = data[data.episode_index == int(row["episode_index"])].sort_values("frame_index")
            folder = _write_episode(out_dir, row, ep, frames, info, tilt_feature, tilt_i, velocity, tilt_axis, meta,
                                    dataset_dir)
            chk = fmt.validate_episode(folder, known_scenes=known_scenes, fps=fps)
            result.written.append(folder)
            if not chk.ok:
                result.invalid[str(folder)] = [str(p) for p in chk.problems]
            bar.update()
    bar.close()
    return result


def _read_table(root: Path, folder: str, what: str) -> pd.DataFrame:
    files = sorted((root / folder).glob("chunk-*/file-*.parquet"))
    if not files:
        raise LeRobotError(f"{root / folder}: no chunk-*/file-*.parquet files (the {what} of a v3 dataset)")
    return pd.concat([pd.read_parquet(f) for f in files], ignore_index=True)


def _split_video(video: Path, rows: list[dict], camera: str, fps: float):
    """(episode row, its frames) for the episodes sharing one video file, in one decoding pass.
    A frame belongs to the episode whose [from, to) holds its time (on the file's frame grid)."""
    rows = sorted(rows, key=lambda r: float(r[f"videos/{camera}/from_timestamp"]))
    spans = [(round(float(r[f"videos/{camera}/from_timestamp"]) * fps),
              round(float(r[f"videos/{camera}/to_timestamp"]) * fps)) for r in rows]
    i, frames = 0, []
    for t, rgb in iter_video(video):
        slot = round(t * fps)
        while i < len(rows) and slot >= spans[i][1]:
            yield rows[i], _checked(frames, rows[i], video, spans[i], fps)
            i, frames = i + 1, []
        if i == len(rows):
            break
        if slot >= spans[i][0]:
            frames.append(rgb)
    while i < len(rows):
        yield rows[i], _checked(frames, rows[i], video, spans[i], fps)
        i, frames = i + 1, []


def _checked(frames, row, video, span, fps):
    if len(frames) != int(row["length"]):
        raise LeRobotError(f"{video}: episode {int(row['episode_index'])} has {int(row['length'])} frames in its "
                           f"data but {len(frames)} in the video between {span[0] / fps:.3f} s and {span[1] / fps:.3f} s")
    return frames


def _cell(v):
    return np.asarray(v, dtype=float).reshape(-1)


def _write_episode(out_dir: Path, row: dict, ep: pd.DataFrame, frames, info: dict, tilt_feature: str, tilt_i: int,
                   velocity: str | None, tilt_axis: str, meta_defaults: dict | None, dataset_dir: Path) -> Path:
    n = len(frames)
    if len(ep) != n:
        raise LeRobotError(f"{dataset_dir}/data: episode {int(row['episode_index'])} has {len(ep)} rows for "
                           f"{n} video frames")
    own = row.get(META_COLUMN)
    meta = json.loads(own) if isinstance(own, str) else {}
    if not meta:
        meta = {"format_version": fmt.FORMAT_VERSION, "source": "teleop", "operator": "unknown",
                "notes": f"imported from the LeRobot dataset {dataset_dir.name}, episode {int(row['episode_index'])}",
                **(meta_defaults or {})}
        meta.setdefault("episode_id", f"{dataset_dir.name}_{int(row['episode_index']):06d}")
        meta["tilt_axis"] = tilt_axis
    h, w = frames[0].shape[:2]
    meta.update({"fps": info["fps"], "resolution": [int(w), int(h)]})
    meta.setdefault("video_start_time", 0.0)  # an export keeps its rig clock: timestamps count from it
    episode_id = meta.get("episode_id")
    why = fmt.episode_id_problem(episode_id) if isinstance(episode_id, str) else f"{episode_id!r} is not text"
    if why:  # it becomes the episode's folder: "../x" would write outside out_dir
        where = f"{META_COLUMN}.episode_id" if own else "episode_id (from meta_defaults)"
        raise LeRobotError(f"{dataset_dir}/meta/episodes: episode {int(row['episode_index'])}, {where}: {why}")
    folder = out_dir / episode_id
    if folder.exists():
        raise LeRobotError(f"{folder}: already exists; an import does not overwrite an episode")
    tmp = folder.with_name(folder.name + ".partial")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    try:
        with VideoWriter(tmp / fmt.VIDEO, float(info["fps"]), **IMPORT_VIDEO) as wr:
            for f in frames:
                wr.write(f)
        t = ep["timestamp"].to_numpy(dtype=float)
        t0 = float(meta["video_start_time"])
        tilt = np.stack([_cell(v) for v in ep[tilt_feature]])[:, tilt_i]
        if velocity is not None:
            vel = np.stack([_cell(v) for v in ep[velocity]])
        else:  # no velocity recorded: the tilt rate from the tilt, on the tilt axis
            vel = np.zeros((n, 6))
            axis = fmt.KINEMATICS_COLUMNS.index(meta["tilt_axis"].lstrip("-")) - 1
            vel[:, axis] = (-1.0 if meta["tilt_axis"].startswith("-") else 1.0) * np.gradient(tilt, t)
        fmt.write_kinematics(tmp, np.column_stack([t0 + t, vel, tilt]))
        fmt.write_meta(tmp, meta)
        ann = row.get(ANNOTATIONS_COLUMN)
        if isinstance(ann, str):
            doc = json.loads(ann)
            fmt.write_annotations(tmp, doc["n_states"], doc["phases"], doc["states"], doc.get("success"))
        gt_cols = [c for c in ep.columns if c.startswith(GROUND_TRUTH)]
        if gt_cols:
            gt = pd.DataFrame({"frame": np.arange(n)})
            for c in gt_cols:
                text = info["features"].get(c, {}).get("dtype") == "string"
                gt[c[len(GROUND_TRUTH):]] = ep[c].to_numpy() if text else np.stack([_cell(v) for v in ep[c]])[:, 0]
            gt.to_csv(tmp / fmt.GROUND_TRUTH, index=False, float_format="%.5f")
        gt_doc = row.get(GROUND_TRUTH_COLUMN)
        if isinstance(gt_doc, str):
            (tmp / fmt.GROUND_TRUTH_META).write_text(gt_doc)
        tmp.rename(folder)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return folder


# --- command line ----------------------------------------------------------------------------------
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="LeRobot v3 datasets to and from the episode format.")
    sub = ap.add_subparsers(dest="command", required=True)
    ex = sub.add_parser("export", help="episode folders -> a LeRobot v3 dataset")
    ex.add_argument("episodes", type=Path)
    ex.add_argument("out", type=Path, help="a new folder")
    ex.add_argument("--robot-type", default=None)
    im = sub.add_parser("import", help="a LeRobot v3 dataset -> episode folders (then validated)")
    im.add_argument("dataset", type=Path)
    im.add_argument("out", type=Path)
    im.add_argument("--camera", default=None, help="the video feature (default: the only one)")
    im.add_argument("--tilt", default=None, help="FEATURE:INDEX or FEATURE:NAME holding the wrist's tilt (rad)")
    im.add_argument("--velocity", default=None, help="a 6-value feature: vx, vy, vz, wx, wy, wz")
    im.add_argument("--tilt-axis", default="wz", help="the angular-velocity column of the tilt rate, with its sign")
    im.add_argument("--meta", type=Path, default=None, help="YAML with the meta.json fields the dataset lacks")
    args = ap.parse_args(argv)
    try:
        if args.command == "export":
            info = export_lerobot(args.episodes, args.out, robot_type=args.robot_type)
            print(f"{args.out}: {info['total_episodes']} episodes, {info['total_frames']} frames (LeRobot {CODEBASE_VERSION})")
            return 0
        meta = yaml.safe_load(args.meta.read_text()) if args.meta else None
        res = import_lerobot(args.dataset, args.out, camera=args.camera, tilt=args.tilt, velocity=args.velocity,
                             tilt_axis=args.tilt_axis, meta=meta)
    except LeRobotError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    for folder, problems in res.invalid.items():
        for p in problems:
            print(f"{folder}: {p}")
    print(f"{len(res.written) - len(res.invalid)} of {len(res.written)} imported episodes are valid ({args.out})")
    return 0 if res.ok else 1


if __name__ == "__main__":
    sys.exit(main())
