"""Ingest: a folder of episodes in, one consolidated dataset out.

Each episode is validated, its video decoded (cropped to a view's box, when one is
given: ``ehil.vocabulary.crop_view``) and resized to the training resolution, and its
kinematics aligned to the video frames by timestamp. Bad
episodes are quarantined with a reason naming the file and what is wrong; the
good ones are written as

    <out_dir>/frames.npy        uint8 (n_frames, height, width, 3), RGB, memory-mappable
    <out_dir>/index.parquet     one row per frame: episode, frame, t, kinematics, omega, ground truth
    <out_dir>/episodes.json     one entry per ingested episode (metadata, annotations, offsets)
    <out_dir>/quarantine.json   one entry per rejected episode, with its problems
    <out_dir>/report.md         the same, for people

Nothing under the input folder is modified.
"""

from __future__ import annotations

import ctypes
import errno
import json
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

from ehil.parallel import run_parallel
from ehil.vocabulary import crop_view
from ehil.vocabulary import episode_format as fmt
from ehil.vocabulary.scenes import scene_ids

GT_PREFIX = "gt_"


class IngestError(RuntimeError):
    pass


@dataclass
class IngestResult:
    out_dir: Path
    ingested: list[dict]
    quarantined: list[dict]
    frames: int

    @property
    def metrics(self) -> dict:
        reasons: dict[str, int] = {}
        for q in self.quarantined:
            for p in q["problems"]:
                reasons[p["file"]] = reasons.get(p["file"], 0) + 1
        return {
            "episodes_found": len(self.ingested) + len(self.quarantined),
            "episodes_ingested": len(self.ingested),
            "episodes_quarantined": len(self.quarantined),
            "frames": self.frames,
            "quarantine_by_file": reasons,
        }


def _relative(path, root) -> str:
    """An episode's folder as the quarantine and the report name it: relative to the input, printable."""
    path = Path(path)
    return fmt.shown(path.relative_to(root) if path.is_relative_to(root) else path)


def _load_episode(args):
    """Validate, decode and align one episode (runs in a worker process)."""
    import cv2

    cv2.setNumThreads(1)
    path, input_root, resolution, fps, known_scenes, box = args
    chk = fmt.validate_episode(path, known_scenes=known_scenes, fps=fps, decode=False, root=input_root)
    rel = _relative(path, input_root)
    if not chk.ok:
        return False, {"episode": rel, "problems": [p.__dict__ for p in chk.problems]}
    meta = chk.meta
    w, h = resolution
    cap = cv2.VideoCapture(str(Path(path) / fmt.VIDEO))
    frames = []
    try:
        while True:
            ok, img = cap.read()
            if not ok:
                break
            if box is not None:
                img = crop_view(img, box)
            img = cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)
            frames.append(cv2.cvtColor(img, cv2.COLOR_BGR2RGB))
    finally:
        cap.release()
    problems = []
    if not frames:
        problems.append(fmt.Problem(fmt.VIDEO, "-", "no decodable frames"))
    elif chk.video_frames and len(frames) < chk.video_frames:
        problems.append(fmt.Problem(fmt.VIDEO, "frames", f"truncated: {len(frames)} decodable frames of {chk.video_frames} in the header"))
    if not problems:
        chk.video_frames = len(frames)
        fmt.check_lengths(chk)  # with the decoded count: catches kinematics longer or shorter than the video
        problems = chk.problems
    table = None
    truth = None
    if not problems:
        n = len(frames)
        t0 = float(meta["video_start_time"])
        t = t0 + np.arange(n) / float(meta["fps"])
        kin = chk.kinematics
        ts = kin["timestamp"].to_numpy()
        table = pd.DataFrame({"frame": np.arange(n), "t": t - t0})
        for col in fmt.KINEMATICS_COLUMNS[1:]:
            table[col] = np.interp(t, ts, kin[col].to_numpy())
        table["omega"] = fmt.tilt_rate(table, meta["tilt_axis"])
        if chk.ground_truth is not None:
            for col in chk.ground_truth.columns:
                if col != "frame":
                    table[GT_PREFIX + col] = chk.ground_truth[col].to_numpy()
        truth = chk.truth
    if problems:
        return False, {"episode": rel, "problems": [p.__dict__ for p in problems]}
    record = {
        "episode_id": meta["episode_id"],
        "path": rel,
        "scene": int(meta["scene"]),
        "source": meta["source"],
        "operator": meta["operator"],
        "capacity_ml": float(meta["target_container"]["capacity_ml"]),
        "n_frames": len(frames),
        "meta": meta,
        "annotations": chk.annotations,
        "ground_truth": truth,
    }
    return True, (record, np.stack(frames), table)


def ingest(input_dir, out_dir, resolution=(128, 96), fps: float = 25.0, min_good_episodes: int = 1,
           workers: int = 2, known_scenes=None, progress: bool = True, box=None, job=_load_episode) -> IngestResult:
    """Validate and decode every episode under ``input_dir`` into ``out_dir`` (see the module's doc).
    ``box``: a view's crop (x0, y0, x1, y1, fractions of the frame) taken before the resize;
    None: the whole frame. An episode whose worker process dies twice fails the stage naming it
    (``ehil.parallel.run_parallel``); ``job``: what a worker runs for an episode (tests pass one
    that dies)."""
    input_dir, out_dir = Path(input_dir), Path(out_dir)
    if not input_dir.is_dir():
        raise IngestError(f"{input_dir}: input folder does not exist")
    inp = input_dir.resolve()
    final = out_dir
    scratch, previous = _scratch(final), _previous(final)
    for what in (final, scratch, previous):  # before anything is deleted
        o = what.resolve()
        if inp == o or inp in o.parents or o in inp.parents:
            raise IngestError(f"out_dir {out_dir} overlaps the input folder {input_dir} (ingest writes {what}): "
                              f"ingest replaces its out_dir and clears its scratch folders, which would delete "
                              f"recordings; choose a folder outside the input")
    if previous.is_dir() and not final.exists():  # a swap cut short: the last good dataset, put back
        previous.rename(final)
    paths = fmt.find_episodes(input_dir)
    if not paths:
        raise IngestError(f"{input_dir}: no episode folders (folders with {fmt.META} or {fmt.VIDEO}, or any folder) found")
    if known_scenes is None:
        known_scenes = scene_ids()
    # Written beside out_dir and swapped in when complete: a failure (a full disk, an unwritable
    # folder, a crash) leaves the last good dataset as it was and nothing that looks complete.
    if scratch.exists():
        shutil.rmtree(scratch)
    try:
        ingested, quarantined, offset = _write_dataset(scratch, paths, input_dir, resolution, fps, known_scenes,
                                                       workers, progress, box, job)
        swap_in(scratch, final)
    except OSError as e:
        shutil.rmtree(scratch, ignore_errors=True)
        raise IngestError(f"writing the dataset failed: {e.strerror or e}"
                          f"{f' ({e.filename})' if e.filename else ''}; {final} is as it was") from e
    except BaseException:  # an episode that failed by name, a Ctrl-C: the scratch folder goes, the dataset stays
        shutil.rmtree(scratch, ignore_errors=True)
        raise
    result = IngestResult(final, ingested, quarantined, offset)
    if len(ingested) < min_good_episodes:
        raise IngestError(f"only {len(ingested)} of {len(paths)} episodes under {input_dir} passed validation "
                          f"(at least {min_good_episodes} needed); see {final / 'report.md'}")
    return result


def _write_dataset(out_dir: Path, paths, input_dir: Path, resolution, fps, known_scenes, workers: int,
                   progress: bool, box, job):
    """Validate, decode and write every episode into ``out_dir``; returns the ingested records,
    the quarantined ones and the number of frames."""
    out_dir.mkdir(parents=True)
    resolution = tuple(int(v) for v in resolution)
    box = None if box is None else tuple(float(v) for v in box)
    jobs = [(p, input_dir, resolution, fps, list(known_scenes), box) for p in paths]
    ingested, quarantined, tables = [], [], []
    seen_ids: set[str] = set()
    raw_path = out_dir / "frames.raw"
    offset = 0
    bar = tqdm(total=len(jobs), desc="ingesting episodes", unit="episode", disable=not progress)
    with open(raw_path, "wb") as raw:
        def consume(result):
            nonlocal offset
            ok, payload = result
            if ok:
                record, frames, table = payload
                if record["episode_id"] in seen_ids:
                    quarantined.append({"episode": record["path"], "problems": [fmt.Problem(
                        fmt.META, "episode_id", f"duplicate episode_id {record['episode_id']!r}").__dict__]})
                    return
                seen_ids.add(record["episode_id"])
                record["first_sample"] = offset
                table.insert(0, "episode_id", record["episode_id"])
                table.insert(1, "scene", record["scene"])
                table.insert(0, "sample", np.arange(offset, offset + len(table)))
                raw.write(np.ascontiguousarray(frames).tobytes())
                offset += len(frames)
                ingested.append(record)
                tables.append(table)
            else:
                quarantined.append(payload)
            bar.update()

        for _, result in run_parallel(job, jobs, workers, lambda j: f"episode {_relative(j[0], j[1])}",
                                      error=IngestError, ordered=True, say=bar.write):
            consume(result)
    bar.close()
    _write_frames(out_dir / "frames.npy", raw_path, (offset, resolution[1], resolution[0], 3))
    index = pd.concat(tables, ignore_index=True) if tables else pd.DataFrame()
    index.to_parquet(out_dir / "index.parquet", index=False)
    (out_dir / "episodes.json").write_text(json.dumps(ingested, indent=1, default=float) + "\n")
    (out_dir / "quarantine.json").write_text(json.dumps(quarantined, indent=1) + "\n")
    (out_dir / "report.md").write_text(render_report(IngestResult(out_dir, ingested, quarantined, offset), input_dir,
                                                     resolution, box))
    return ingested, quarantined, offset


def _scratch(final: Path) -> Path:
    return final.with_name(final.name + ".partial")


def _previous(final: Path) -> Path:
    return final.with_name(final.name + ".previous")


def _exchange(a: Path, b: Path) -> bool:
    """Swap two folders in one step (Linux's renameat2 with RENAME_EXCHANGE); False where the
    system or the file system has no such call."""
    try:
        renameat2 = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return False
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    at_fdcwd, rename_exchange = -100, 2
    if renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP, errno.EXDEV):
        return False
    raise OSError(err, os.strerror(err), str(b))


def swap_in(new: Path, final: Path) -> None:
    """Put the finished folder ``new`` at ``final``, the old one going: at every moment ``final``
    is the old folder or the new one, never missing and never half of each. Where the file system
    cannot swap in one step, the old folder waits at ``<final>.previous`` until the new is in place
    (and ``ingest`` puts it back if the swap was cut short there)."""
    if not final.exists():
        new.rename(final)
        return
    if _exchange(new, final):
        shutil.rmtree(new)  # now the old dataset
        return
    previous = _previous(final)
    if previous.exists():
        shutil.rmtree(previous)
    final.rename(previous)
    new.rename(final)
    shutil.rmtree(previous)


def _write_frames(npy_path: Path, raw_path: Path, shape) -> None:
    """Put the .npy header in front of the raw frame bytes (the count is known only at the end)."""
    with open(npy_path, "wb") as out:
        np.lib.format.write_array_header_2_0(out, {"descr": "|u1", "fortran_order": False, "shape": tuple(shape)})
        with open(raw_path, "rb") as raw:
            shutil.copyfileobj(raw, out, 1 << 24)
    raw_path.unlink()


def render_report(result: IngestResult, input_dir: Path, resolution, box=None) -> str:
    lines = ["# Ingest report", "", f"- input: `{input_dir}`", f"- resolution: {resolution[0]}x{resolution[1]}",
             *([f"- view: the box {list(box)} of each frame (x0, y0, x1, y1, fractions)"] if box is not None else []),
             f"- episodes ingested: {len(result.ingested)}", f"- episodes quarantined: {len(result.quarantined)}",
             f"- frames: {result.frames}", ""]
    if result.quarantined:
        lines += ["## Quarantined", "", "| episode | file | field | problem |", "|---|---|---|---|"]
        for q in result.quarantined:
            for p in q["problems"]:
                lines.append(f"| {q['episode']} | {p['file']} | {p['field']} | {p['message']} |")
        lines.append("")
    lines += ["## Ingested", "", "| episode | scene | source | operator | frames | annotations |", "|---|---|---|---|---|---|"]
    for r in result.ingested:
        lines.append(f"| {r['episode_id']} | {r['scene']} | {r['source']} | {r['operator']} | {r['n_frames']} | "
                     f"{'yes' if r['annotations'] else 'no'} |")
    return "\n".join(lines) + "\n"


def check_aligned(dataset_dir, view_dir) -> None:
    """A view's dataset holds the same frames, in the same order, as the whole frames' (the labels
    index both by ``sample``); a view ingested from other episodes fails here, by name."""
    dataset_dir, view_dir = Path(dataset_dir), Path(view_dir)
    cols = ["sample", "episode_id", "frame"]
    a = pd.read_parquet(dataset_dir / "index.parquet", columns=cols)
    b = pd.read_parquet(view_dir / "index.parquet", columns=cols)
    if len(a) != len(b) or not a.equals(b):
        raise ValueError(f"{view_dir / 'index.parquet'}: its frames (episode_id, frame) are not those of "
                         f"{dataset_dir / 'index.parquet'} ({len(b)} rows against {len(a)}): ingest both from "
                         f"the same episodes (dvc repro ingest_target_view)")


def load_frames(dataset_dir) -> np.ndarray:
    """The dataset's frames, memory-mapped read-only."""
    return np.load(Path(dataset_dir) / "frames.npy", mmap_mode="r")
