"""Tuning lambda (paper Section III-A, Fig. 8): replay demonstrations not trained on through F1
and F2 with B(.) for each lambda on a grid, and count what goes wrong against the labels.

Per lambda, over the replayed episodes:
- accuracy: frames where B(.)'s phase and state agree with the labels (the selection score);
- premature transitions: B(.) entering a state before the labels do. B(.) never goes back, so
  this is the form the paper's "fluctuation" takes: a noisy lead it accepts cannot be undone;
- skipped states: states the labels visit and B(.) never does;
- lag: how long after the labels B(.) enters a state (seconds; negative when early).
Small lambda accepts noise (premature transitions), large lambda lags and skips states.

The choice is written beside the networks it was made for (``<models_dir>/lambda.json``, a
DVC output of stage tune_lambda); the closed-loop evaluation, the export and the sweep read
it from there (``read_tuned_lambda``), and the runtime takes it from the bundle's manifest.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from ehil.data.ingest import load_frames
from ehil.models import io
from ehil.models.inference import predict
from ehil.plotting import pyplot, save_figure
from ehil.policy.constraints import SafetyLimits, limits_from_labels
from ehil.policy.controller import EhilController
from ehil.vocabulary import lambda_path, model_path


def replay_probabilities(dataset_dir, labels_dir, models_dir, splits) -> pd.DataFrame:
    """Labels of the replayed episodes with F1's and F2's probabilities per frame."""
    labels = pd.read_parquet(Path(labels_dir) / "labels.parquet")
    labels = labels[labels.split.isin(list(splits))].sort_values(["episode_id", "frame"]).reset_index(drop=True)
    if labels.empty:
        raise ValueError(f"{Path(labels_dir) / 'labels.parquet'}: no episodes in splits {list(splits)} to replay")
    frames = load_frames(dataset_dir)
    samples = labels["sample"].to_numpy()
    phase_net, _ = io.load(model_path(models_dir, "phase"))
    state_net, _ = io.load(model_path(models_dir, "state"))
    p_phase = torch.softmax(torch.from_numpy(predict(phase_net, frames, samples)), 1).numpy()
    p_state = torch.softmax(torch.from_numpy(predict(state_net, frames, samples)), 1).numpy()
    labels["p_phase"] = list(p_phase)
    labels["p_state"] = list(p_state)
    return labels


def replay_episode(ep: pd.DataFrame, limits: SafetyLimits, lam: float) -> tuple[np.ndarray, np.ndarray]:
    """B(.)'s phases and states over one recorded episode (the controller's own code path)."""
    ctl = EhilController(limits, lam)
    phases, states = [], []
    for pp, ps in zip(ep.p_phase, ep.p_state):
        d = ctl.decide(pp, ps, 0.0)
        phases.append(d.phase)
        states.append(d.state)
    return np.array(phases), np.array(states)


def transition_stats(label_states: np.ndarray, states: np.ndarray, fps: int = 25) -> dict:
    visited_label = list(dict.fromkeys(int(s) for s in label_states))
    visited = set(int(s) for s in states)
    premature = 0
    for f in np.flatnonzero(np.diff(states) > 0) + 1:
        if states[f] > label_states[f]:
            premature += 1
    lags = []
    for j in visited_label[1:]:
        f_label = int(np.argmax(label_states >= j))
        reached = np.flatnonzero(states >= j)
        if len(reached) and j in visited:
            lags.append((int(reached[0]) - f_label) / fps)
    return {"premature": premature, "skipped": len([s for s in visited_label if s not in visited]),
            "lag_s": float(np.mean(lags)) if lags else float("nan")}


def tune_lambda(replayed: pd.DataFrame, limits: SafetyLimits, grid) -> tuple[dict, pd.DataFrame]:
    """The grid's metrics per lambda and per episode; the chosen lambda (highest accuracy, ties:
    the smaller lambda, which reacts sooner), and whether a per-scene choice would help."""
    rows = []
    for lam in grid:
        for eid, ep in replayed.groupby("episode_id", sort=False):
            phases, states = replay_episode(ep, limits, float(lam))
            st = transition_stats(ep.state.to_numpy(), states)
            rows.append({"lambda": float(lam), "episode_id": eid, "scene": int(ep.scene.iloc[0]),
                         "frames": len(ep), "phase_accuracy": float((phases == ep.phase.to_numpy()).mean()),
                         "state_accuracy": float((states == ep.state.to_numpy()).mean()), **st})
    per_episode = pd.DataFrame(rows)
    per_episode["accuracy"] = 0.5 * (per_episode.phase_accuracy + per_episode.state_accuracy)
    agg = per_episode.groupby("lambda").agg(
        accuracy=("accuracy", "mean"), phase_accuracy=("phase_accuracy", "mean"),
        state_accuracy=("state_accuracy", "mean"), premature_per_episode=("premature", "mean"),
        skipped_per_episode=("skipped", "mean"), lag_s=("lag_s", "mean")).reset_index()
    best = agg.sort_values(["accuracy", "lambda"], ascending=[False, True]).iloc[0]
    chosen = float(best["lambda"])
    by_scene = per_episode.groupby(["scene", "lambda"]).accuracy.mean().reset_index()
    scene_best = by_scene.sort_values(["accuracy", "lambda"], ascending=[False, True]).groupby("scene").head(1)
    global_by_scene = by_scene[by_scene["lambda"] == chosen].set_index("scene").accuracy
    gain = float((scene_best.set_index("scene").accuracy - global_by_scene).mean())
    result = {
        "lambda": chosen,
        "episodes": int(per_episode.episode_id.nunique()),
        "grid": {f"{r['lambda']:g}": {k: float(r[k]) for k in agg.columns if k != "lambda"} for _, r in agg.iterrows()},
        "per_scene_lambda": {str(int(sc)): float(lam) for sc, lam in zip(scene_best.scene, scene_best["lambda"])},
        "per_scene_accuracy_gain": gain,
        "per_scene_helps": bool(gain > 0.005),
    }
    return result, per_episode


def plot_traces(replayed: pd.DataFrame, limits: SafetyLimits, grid, episodes, out: Path) -> Path:
    """The paper's Fig. 8: F2's raw argmax, the labels, and B(.)'s state for each lambda."""
    plt = pyplot()

    episodes = list(episodes)
    fig, axes = plt.subplots(len(episodes), 1, figsize=(10, 2.8 * len(episodes)), squeeze=False)
    cmap = plt.get_cmap("viridis")
    for ax, eid in zip(axes[:, 0], episodes):
        ep = replayed[replayed.episode_id == eid]
        t = ep.t.to_numpy()
        ax.plot(t, np.stack(ep.p_state.to_numpy()).argmax(1), ".", color="lightgrey", ms=3, label="F2 argmax")
        ax.step(t, ep.state, where="post", color="black", lw=2, label="label")
        for i, lam in enumerate(grid):
            _, states = replay_episode(ep, limits, float(lam))
            ax.step(t, states + 0.04 * (i - len(grid) / 2), where="post", color=cmap(i / max(len(grid) - 1, 1)),
                    lw=1, label=f"lambda {lam:g}")
        ax.set_title(f"{eid} (scene {int(ep.scene.iloc[0])})", fontsize=9)
        ax.set_ylabel("state s")
        ax.legend(fontsize=6, ncol=6, loc="lower right")
    axes[-1, 0].set_xlabel("t (s)")
    return save_figure(fig, out)


def write_tuned_lambda(models_dir, result: dict) -> Path:
    """``<models_dir>/lambda.json``: the chosen lambda and what it was chosen on."""
    path = lambda_path(models_dir)
    doc = {"lambda": result["lambda"], "chosen_by": "tune_lambda: the highest agreement of B(.) with the labels "
                                                    "on replayed demonstrations (ties: the smaller lambda)",
           "episodes": result["episodes"], "grid": sorted(float(k) for k in result["grid"])}
    path.write_text(json.dumps(doc, indent=2) + "\n")
    return path


def read_tuned_lambda(models_dir) -> float:
    """The lambda tune_lambda chose for the networks of ``models_dir``."""
    path = lambda_path(models_dir)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no tuned lambda for these networks (run stage tune_lambda: dvc repro tune_lambda)")
    try:
        lam = json.loads(path.read_text())["lambda"]
    except (json.JSONDecodeError, KeyError, TypeError) as e:
        raise ValueError(f"{path}: field 'lambda' unreadable ({e})") from None
    if not isinstance(lam, (int, float)) or not 0.0 <= float(lam) < 1.0:
        raise ValueError(f"{path}: field 'lambda' is {lam!r}, expected a number in [0, 1)")
    return float(lam)


def tune_and_write(cfg, models_dir) -> tuple[dict, pd.DataFrame, pd.DataFrame, SafetyLimits]:
    """Stage tune_lambda's work for the networks of ``models_dir`` (the pipeline's, or a sweep
    job's): replay, choose, write ``lambda.json``. Returns the result, the per-episode table,
    the replayed frames and the limits."""
    tune = cfg.deploy.tune
    labels_dir, dataset_dir = Path(cfg.data.label.out_dir), Path(cfg.data.ingest.out_dir)
    limits = limits_from_labels(labels_dir, cfg.deploy.alpha_quantile)
    replayed = replay_probabilities(dataset_dir, labels_dir, models_dir, list(tune.splits))
    result, per_episode = tune_lambda(replayed, limits, [float(v) for v in tune.grid])
    write_tuned_lambda(models_dir, result)
    return result, per_episode, replayed, limits
