"""Offline evaluation (the paper's Table III): train and test accuracy of F1 and F2,
MSE of F3 and BC, per-scene breakdown and confusion matrices. Test = the label
stage's held-out episodes of the training scenes (split by episode, never by frame)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

from ehil.data.ingest import check_aligned, load_frames
from ehil.plotting import pyplot, save_figure
from ehil.policy.methods import get_method, networks_of
from ehil.vocabulary import model_path, on_stride


def confusion(actual, predicted, n: int) -> np.ndarray:
    m = np.zeros((n, n), dtype=np.int64)
    np.add.at(m, (np.asarray(actual), np.asarray(predicted)), 1)
    return m


def plot_confusion(m: np.ndarray, labels, title: str, out: Path) -> Path:
    plt = pyplot()

    norm = m / np.maximum(m.sum(1, keepdims=True), 1)
    fig, ax = plt.subplots(figsize=(0.55 * len(labels) + 2.5, 0.5 * len(labels) + 2))
    ax.imshow(norm, cmap="Blues", vmin=0, vmax=1)
    for i in range(len(labels)):
        for j in range(len(labels)):
            if m[i, j]:
                ax.text(j, i, str(m[i, j]), ha="center", va="center", fontsize=7,
                        color="white" if norm[i, j] > 0.5 else "black")
    ax.set_xticks(range(len(labels)), labels, rotation=45, ha="right", fontsize=7)
    ax.set_yticks(range(len(labels)), labels, fontsize=7)
    ax.set_xlabel("predicted")
    ax.set_ylabel("actual")
    ax.set_title(title, fontsize=9)
    return save_figure(fig, out)


def load_networks_once(methods, models_dir) -> dict:
    """Method name -> its networks (``Method.load_networks``'s kind -> (network, document)), each
    network read once however many methods share it (every EHIL variant runs the paper's F1, F2, F3)."""
    from ehil.models import io

    loaded = {kind: io.load(model_path(models_dir, kind)) for kind in networks_of(methods)}
    return {m.name: {kind: loaded[kind] for kind in m.networks} for m in methods}


def distinct_predictions(methods) -> list:
    """The methods whose ``predict_offline`` to run, one for each distinct set of columns, in order.
    It reads only a method's networks and views, so two methods of the same ``predict_offline`` on
    the same networks and views predict the same columns: the fill variants of one fill network
    share that network's ``<network>_pred``."""
    first: dict = {}
    for m in map(get_method, methods):
        first.setdefault((type(m).predict_offline, m.networks, tuple(sorted(m.views.items()))), m)
    return list(first.values())


def evaluate_offline(dataset_dir, labels_dir, models_dir, plots_dir, methods=("ehil", "bc"), train_stride: int = 1,
                     views: dict | None = None, progress: bool = True) -> dict:
    """Table III for the given methods (their networks under ``models_dir``). Test accuracy is
    over every test frame; train accuracy over the frames trained on (every ``train_stride``-th),
    which also keeps this stage short on a large demonstration set. ``views``: view name -> the
    dataset of that view (ingested from the same episodes), for methods whose networks read one."""
    dataset_dir, labels_dir, models_dir, plots_dir = map(Path, (dataset_dir, labels_dir, models_dir, plots_dir))
    methods = [get_method(m) for m in methods]
    frames = {"frame": load_frames(dataset_dir), **{name: load_frames(d) for name, d in (views or {}).items()}}
    for d in (views or {}).values():
        check_aligned(dataset_dir, Path(d))
    labels = pd.read_parquet(labels_dir / "labels.parquet")
    nets = load_networks_once(methods, models_dir)
    for m in methods:
        labels = m.prepare_labels(labels, nets[m.name], dataset_dir)
    trained = (labels.split == "train") & on_stride(labels.frame, train_stride)
    labels = labels[trained | (labels.split == "test")].reset_index(drop=True)
    samples = labels["sample"].to_numpy()
    # One pass of each network over the frames: the 13 registered methods run 8 networks that read
    # frames, and ran 14 passes over them when each method predicted its own columns.
    for m in tqdm(distinct_predictions(methods), desc="offline predictions", unit="network set", disable=not progress):
        for column, values in m.predict_offline(nets[m.name], frames, samples).items():
            labels[column] = values

    metrics: dict = {"frames": {s: int((labels.split == s).sum()) for s in ("train", "test")}}
    rows = {split: {m.name: m.table3(labels[labels.split == split], nets[m.name]) for m in methods}
            for split in ("train", "test")}
    metrics["table3"] = {split: {k: v for row in by_method.values() for k, v in row.items()}
                         for split, by_method in rows.items()}
    # Which of Table III's figures are each method's networks' (a bundle's manifest carries its own methods').
    metrics["table3_keys"] = {name: sorted(row) for name, row in rows["test"].items()}
    test = labels[labels.split == "test"]

    def scene_row(g):
        return pd.Series({"frames": len(g), **{k: v for m in methods for k, v in m.per_scene(g, nets[m.name]).items()}})

    per_scene = test.groupby("scene").apply(scene_row, include_groups=False).reset_index()
    metrics["per_scene_test"] = {int(r.scene): {k: float(r[k]) for k in per_scene.columns if k != "scene"}
                                 for _, r in per_scene.iterrows()}
    plots_dir.mkdir(parents=True, exist_ok=True)
    per_scene.to_csv(plots_dir / "offline_per_scene.csv", index=False)
    labels.to_parquet(plots_dir / "offline_predictions.parquet", index=False)
    for m in methods:
        for kind in m.ordinal:
            # Errors to a neighbouring class are the paper's explanation for F2's; say how many are.
            label = m.label_columns.get(kind, kind)
            wrong = test[test[f"{kind}_pred"] != test[label]]
            metrics[f"{kind}_test_errors_adjacent_fraction"] = (
                float(((wrong[f"{kind}_pred"] - wrong[label]).abs() == 1).mean()) if len(wrong) else 0.0)
        for kind, title in m.classifiers.items():
            label = m.label_columns.get(kind, kind)
            names = m.class_names(kind, nets[m.name])
            test[[label, f"{kind}_pred"]].rename(columns={label: "actual", f"{kind}_pred": "predicted"}).to_csv(
                plots_dir / f"confusion_{kind}.csv", index=False)
            plot_confusion(confusion(test[label], test[f"{kind}_pred"], len(names)), names, f"{title} (test)",
                           plots_dir / f"confusion_{kind}.png")
    return metrics
