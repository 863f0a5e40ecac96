"""Offline evaluation (the paper's Table III): train and test accuracy of F1 and F2,
MSE of F3 and BC, per-scene breakdown and confusion matrices. Test = the label
stage's held-out episodes of the training scenes (split by episode, never by frame)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import torch

from ehil.data.ingest import load_frames
from ehil.data.label import PHASE_NAMES
from ehil.models import io
from ehil.plotting import pyplot, save_figure
from ehil.training.data import add_tilt_ahead, to_tensor


@torch.no_grad()
def predict(net, frames, samples, batch: int = 512, fn=None) -> np.ndarray:
    """Run ``net`` (or ``fn(x)``) over the given frame rows, in batches; returns a numpy array."""
    fn = fn or net
    net.eval()
    out = []
    order = np.argsort(samples)
    sorted_samples = np.asarray(samples)[order]
    for i in range(0, len(sorted_samples), batch):
        out.append(fn(to_tensor(frames[sorted_samples[i:i + batch]])).numpy())
    res = np.concatenate(out) if out else np.empty((0,))
    unsorted = np.empty_like(res)
    unsorted[order] = res
    return unsorted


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


def evaluate_offline(dataset_dir, labels_dir, models_dir, plots_dir, methods=("ehil", "bc"), train_stride: int = 1) -> dict:
    """Table III for the given methods: ``ehil`` needs models/phase, state and action; ``bc`` models/bc.
    Test accuracy is over every test frame; train accuracy over the frames trained on (every
    ``train_stride``-th), which also keeps this stage short on a large demonstration set."""
    dataset_dir, labels_dir, models_dir, plots_dir = map(Path, (dataset_dir, labels_dir, models_dir, plots_dir))
    frames = load_frames(dataset_dir)
    labels = pd.read_parquet(labels_dir / "labels.parquet")
    if "bc" in methods:
        bc_net, bdoc = io.load(models_dir / "bc" / "model.pt")
        # BC's target, the tilt some frames ahead, is looked up on every frame, before subsampling.
        labels["tilt_target"] = add_tilt_ahead(labels, int(bdoc.get("horizon_frames", 0))).tilt_ahead
    trained = (labels.split == "train") & (labels.frame % max(1, int(train_stride)) == 0)
    labels = labels[trained | (labels.split == "test")].reset_index(drop=True)
    samples = labels["sample"].to_numpy()
    action_phases = [1, 2]
    n_states = None
    if "ehil" in methods:
        phase_net, _ = io.load(models_dir / "phase" / "model.pt")
        state_net, doc = io.load(models_dir / "state" / "model.pt")
        action_net, adoc = io.load(models_dir / "action" / "model.pt")
        n_states = int(doc["n_states"])
        labels["phase_pred"] = predict(phase_net, frames, samples).argmax(1)
        feats = predict(state_net, frames, samples, fn=state_net.embed)  # f(.) once: F2's head and F3 both read it
        with torch.no_grad():
            labels["state_pred"] = state_net.out(state_net.fc(torch.from_numpy(feats))).argmax(1).numpy()
            labels["omega_pred"] = action_net(torch.from_numpy(feats)).numpy() * float(adoc["output_scale"])
        action_phases = list(adoc.get("action_phases", action_phases))
    if "bc" in methods:
        labels["tilt_pred"] = predict(bc_net, frames, samples) * float(bdoc["output_scale"])

    metrics: dict = {"frames": {s: int((labels.split == s).sum()) for s in ("train", "test")}}
    table = {}
    for split in ("train", "test"):
        d = labels[labels.split == split]
        act = d[d.phase.isin(action_phases)]
        row = {}
        if "ehil" in methods:
            row.update({"hierarchy1_accuracy": float((d.phase_pred == d.phase).mean()),
                        "hierarchy2_accuracy": float((d.state_pred == d.state).mean()),
                        "hierarchy3_mse": float(((act.omega_pred - act.omega) ** 2).mean()),
                        # The spread the MSE is to be read against: predicting the mean scores the variance.
                        "omega_variance": float(act.omega.var(ddof=0))})
        if "bc" in methods:
            row.update({"bc_mse": float(((d.tilt_pred - d.tilt_target) ** 2).mean()),
                        "theta_variance": float(d.tilt_target.var(ddof=0))})
        table[split] = row
    metrics["table3"] = table
    test = labels[labels.split == "test"]

    def scene_row(g):
        r = {"frames": len(g)}
        if "ehil" in methods:
            r.update({"phase_accuracy": (g.phase_pred == g.phase).mean(), "state_accuracy": (g.state_pred == g.state).mean(),
                      "omega_mse": ((g.omega_pred - g.omega) ** 2)[g.phase.isin(action_phases)].mean()})
        if "bc" in methods:
            r["bc_mse"] = ((g.tilt_pred - g.tilt_target) ** 2).mean()
        return pd.Series(r)

    per_scene = test.groupby("scene").apply(scene_row, include_groups=False).reset_index()
    metrics["per_scene_test"] = {int(r.scene): {k: float(r[k]) for k in per_scene.columns if k != "scene"}
                                 for _, r in per_scene.iterrows()}
    plots_dir.mkdir(parents=True, exist_ok=True)
    per_scene.to_csv(plots_dir / "offline_per_scene.csv", index=False)
    labels.to_parquet(plots_dir / "offline_predictions.parquet", index=False)
    if "ehil" in methods:
        # Adjacent-state errors are the paper's explanation for F2's; say how many are.
        wrong = test[test.state_pred != test.state]
        metrics["state_test_errors_adjacent_fraction"] = float(((wrong.state_pred - wrong.state).abs() == 1).mean()) if len(wrong) else 0.0
        for kind, names in (("phase", list(PHASE_NAMES)), ("state", [str(s) for s in range(n_states + 2)])):
            test[[kind, f"{kind}_pred"]].rename(columns={kind: "actual", f"{kind}_pred": "predicted"}).to_csv(
                plots_dir / f"confusion_{kind}.csv", index=False)
            plot_confusion(confusion(test[kind], test[f"{kind}_pred"], len(names)), names,
                           f"{'F1 phases' if kind == 'phase' else 'F2 states'} (test)", plots_dir / f"confusion_{kind}.png")
    return metrics
