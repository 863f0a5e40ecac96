"""Look at labelled episodes: a contact sheet or an annotated video (frame, phase,
state, omega, fill), and label timelines, so a person can check labels by eye.

    python -m ehil.data.inspect scene03_trial01 --out sheet.png
    python -m ehil.data.inspect scene03_trial01 --out pour.mp4
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from ehil.data.ingest import GT_PREFIX, load_frames
from ehil.plotting import pyplot, save_figure
from ehil.vocabulary import PHASE_COLORS, PHASE_NAMES
from ehil.vocabulary.video import write_video


def episode_view(dataset_dir, labels_dir, episode_id: str):
    """Frames (memory-mapped) and the per-frame table (labels joined with the index) of one episode."""
    dataset_dir, labels_dir = Path(dataset_dir), Path(labels_dir)
    labels = pd.read_parquet(labels_dir / "labels.parquet")
    ep = labels[labels.episode_id == episode_id].sort_values("frame")
    if ep.empty:
        known = ", ".join(sorted(labels.episode_id.unique())[:8])
        raise KeyError(f"episode {episode_id!r} is not in {labels_dir / 'labels.parquet'} (e.g. {known})")
    index = pd.read_parquet(dataset_dir / "index.parquet")
    cols = [c for c in ("sample", GT_PREFIX + "target_ml") if c in index]
    ep = ep.merge(index[cols], on="sample", how="left")
    return load_frames(dataset_dir), ep


def annotate(frame_rgb: np.ndarray, row, capacity_ml: float | None, scale: int) -> np.ndarray:
    """The frame enlarged, with a caption band: frame, phase, state, omega and fill."""
    import cv2

    h, w = frame_rgb.shape[:2]
    img = cv2.resize(np.ascontiguousarray(frame_rgb), (w * scale, h * scale), interpolation=cv2.INTER_NEAREST)
    band = np.full((34, w * scale, 3), 255, np.uint8)
    c = int(row.phase)
    cv2.rectangle(band, (0, 0), (8, 33), PHASE_COLORS[c], -1)
    fill = ""
    if capacity_ml and GT_PREFIX + "target_ml" in row and not math.isnan(row[GT_PREFIX + "target_ml"]):
        fill = f" fill {100 * row[GT_PREFIX + 'target_ml'] / capacity_ml:.0f}%"
    line1 = f"#{int(row.frame)} c={c} {PHASE_NAMES[c]}"
    line2 = f"s={int(row.state)} w={math.degrees(row.omega):+.1f}deg/s{fill}"
    for i, text in enumerate((line1, line2)):
        cv2.putText(band, text, (12, 14 + 15 * i), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1, cv2.LINE_AA)
    return np.concatenate([img, band], axis=0)


def contact_sheet(dataset_dir, labels_dir, episode_id: str, out, n: int = 12, cols: int = 4, scale: int | None = None) -> Path:
    import cv2

    frames, ep = episode_view(dataset_dir, labels_dir, episode_id)
    capacity = _capacity(dataset_dir, episode_id)
    scale = scale or max(1, 240 // frames.shape[1])
    # Always show the first frame of every phase, then fill with evenly spaced frames.
    picks = set(ep.groupby("phase").frame.min().astype(int))
    picks |= set(np.linspace(0, len(ep) - 1, n).astype(int))
    picks = sorted(picks)[: max(n, len(set(ep.phase)))]
    tiles = [annotate(frames[int(ep.iloc[i]["sample"])], ep.iloc[i], capacity, scale) for i in picks]
    while len(tiles) % cols:
        tiles.append(np.full_like(tiles[0], 255))
    rows = [np.concatenate(tiles[i:i + cols], axis=1) for i in range(0, len(tiles), cols)]
    sheet = np.concatenate(rows, axis=0)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(out), cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR))
    return out


def annotated_video(dataset_dir, labels_dir, episode_id: str, out, scale: int | None = None, fps: int = 25) -> Path:
    """The episode, frame by frame with its labels, as H.264 (it plays in a browser)."""
    frames, ep = episode_view(dataset_dir, labels_dir, episode_id)
    capacity = _capacity(dataset_dir, episode_id)
    scale = scale or max(1, 240 // frames.shape[1])
    return write_video(out, (annotate(frames[int(row["sample"])], row, capacity, scale) for _, row in ep.iterrows()), fps)


def _capacity(dataset_dir, episode_id: str) -> float | None:
    import json

    for rec in json.loads((Path(dataset_dir) / "episodes.json").read_text()):
        if rec["episode_id"] == episode_id:
            return rec["capacity_ml"]
    return None


def plot_label_timelines(dataset_dir, labels: pd.DataFrame, episodes: pd.DataFrame, out, n: int = 4) -> Path:
    """Phase, state, tilt, omega and fill over time for a few episodes (one figure, PNG)."""
    plt = pyplot()

    index = pd.read_parquet(Path(dataset_dir) / "index.parquet")
    chosen = []
    for split in ("train", "test", "heldout", "rejected"):
        chosen += list(episodes[episodes.split == split].episode_id[:1])
    chosen += [e for e in episodes.episode_id if e not in chosen][: max(0, n - len(chosen))]
    chosen = [e for e in chosen if (labels.episode_id == e).any()][:n]
    fig, axes = plt.subplots(len(chosen), 1, figsize=(9, 2.4 * max(len(chosen), 1)), squeeze=False)
    for ax, eid in zip(axes[:, 0], chosen):
        ep = labels[labels.episode_id == eid].merge(index, on=["sample"], suffixes=("", "_idx"))
        info = episodes.set_index("episode_id").loc[eid]
        ax.step(ep.t, ep.phase, where="post", label="phase c", color="tab:blue")
        ax.step(ep.t, ep.state, where="post", label="state s", color="tab:orange")
        ax.set_ylabel("label")
        ax2 = ax.twinx()
        ax2.plot(ep.t, np.degrees(ep.tilt), color="grey", lw=1, label="tilt (deg)")
        ax2.plot(ep.t, np.degrees(ep.omega), color="tab:green", lw=1, label="omega (deg/s)")
        if GT_PREFIX + "target_ml" in ep:
            ax2.plot(ep.t, 100 * ep[GT_PREFIX + "target_ml"] / info.capacity_ml, color="tab:red", lw=1, label="fill (%)")
        reason = f" - {info.reason}" if info.reason else ""
        ax.set_title(f"{eid} ({info.split}){reason}", fontsize=9)
        ax.set_xlabel("t (s)")
        if ax is axes[0, 0]:
            ax.legend(loc="upper left", fontsize=7)
            ax2.legend(loc="lower right", fontsize=7)
    return save_figure(fig, out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Render a labelled episode as a contact sheet (.png) or an annotated video (.mp4).")
    ap.add_argument("episode_id")
    ap.add_argument("--out", required=True, help="sheet.png for a contact sheet, pour.mp4 for an annotated video")
    ap.add_argument("--dataset", default="data/dataset")
    ap.add_argument("--labels", default="data/labelled")
    ap.add_argument("--frames", type=int, default=12, help="frames on the contact sheet")
    args = ap.parse_args(argv)
    try:
        if args.out.endswith(".mp4"):
            path = annotated_video(args.dataset, args.labels, args.episode_id, args.out)
        else:
            path = contact_sheet(args.dataset, args.labels, args.episode_id, args.out, n=args.frames)
    except (KeyError, FileNotFoundError) as e:
        print(f"inspect: {e}", file=sys.stderr)
        return 2
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
