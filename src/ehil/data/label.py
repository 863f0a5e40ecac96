"""Labels: the pouring phase c and state s of every frame, the episode split, and
the demonstration statistics the deployment needs (paper Sections II-C, II-D).

Phases (c): 0 approaching (tilting, no drink out yet), 1 pouring (drink flowing,
still tilting), 2 slowing down (retreating while drink still flows), 3 leaving
(no more drink flowing in, returning to rest).
States (s): 0 while approaching, 1..N-1 while pouring (how full the target is,
in steps of k = V_all / N, V_all the target's capacity), N while slowing down,
N+1 while leaving.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ehil.data.ingest import GT_PREFIX
from ehil.vocabulary import PHASE_NAMES
from ehil.vocabulary import episode_format as fmt

RETREAT_OMEGA = math.radians(0.5)  # rad/s; a slower backward drift is motor noise, not a retreat


class LabelError(ValueError):
    pass


def phases_from_truth(outflow, inflow, in_flight, omega, flow_threshold: float = 0.5,
                      expert_retreat: int | None = None) -> np.ndarray:
    """Phase per frame from the world's ground truth and the commanded tilt rate.

    ``expert_retreat``: a frame at which the demonstrator would have begun to slow down, for frames
    the robot poured itself (DAgger's relabelling): slowing down then begins at the earlier of it and
    the robot's own retreat. A demonstration's operator is the expert, so its labels take none."""
    outflow, inflow, in_flight, omega = (np.asarray(a, dtype=float) for a in (outflow, inflow, in_flight, omega))
    n = len(outflow)
    out = np.flatnonzero(outflow > flow_threshold)
    if not len(out):
        raise LabelError("drink never came out of the source")
    first_out = int(out[0])
    back = list(np.flatnonzero((np.arange(n) >= first_out) & (omega < -RETREAT_OMEGA))[:1])
    if expert_retreat is not None and first_out <= int(expert_retreat) < n:
        back.append(int(expert_retreat))
    if not back:
        raise LabelError("the robot never retreated after the drink came out")
    retreat = int(min(back))
    quiet = (outflow <= flow_threshold) & (inflow <= flow_threshold) & (in_flight < 0.1)
    quiet_after = np.flip(np.logical_and.accumulate(np.flip(quiet)))  # quiet from here to the end
    ends = np.flatnonzero(quiet_after & (np.arange(n) > retreat))
    flow_end = int(ends[0]) if len(ends) else n
    phase = np.zeros(n, dtype=np.int64)
    phase[first_out:retreat] = 1
    phase[retreat:flow_end] = 2
    phase[flow_end:] = 3
    return phase


def states_from_phases(phase, target_ml, capacity_ml: float, n_states: int) -> np.ndarray:
    """State per frame: s = 0 approaching, floor(V/k) + 1 (within 1..N-1) pouring, N slowing down, N+1 leaving."""
    phase = np.asarray(phase)
    k = capacity_ml / n_states
    pouring = np.clip(np.floor(np.asarray(target_ml, dtype=float) / k).astype(np.int64) + 1, 1, n_states - 1)
    return np.select([phase == 0, phase == 1, phase == 2], [0, pouring, n_states], n_states + 1).astype(np.int64)


def fill_fractions(dataset_dir) -> pd.Series:
    """The target's fill V / V_all of every frame of an ingested dataset, by sample: the recording's
    target volume (``gt_target_ml``, a scale under the target in a real rig) over the target's
    capacity (``episodes.json``). What the fill network of method ehil_fill_stop learns."""
    dataset_dir = Path(dataset_dir)
    column = GT_PREFIX + "target_ml"
    index = pd.read_parquet(dataset_dir / "index.parquet")
    if column not in index:
        raise LabelError(f"{dataset_dir / 'index.parquet'}: no column {column!r} (the target's volume, from a scale "
                         f"under it): the fill network has nothing to learn from")
    episodes = json.loads((dataset_dir / "episodes.json").read_text())
    capacity = {e["episode_id"]: float(e["capacity_ml"]) for e in episodes}
    missing = sorted(set(index.episode_id) - set(capacity))
    if missing:
        raise LabelError(f"{dataset_dir / 'episodes.json'}: no capacity_ml for episodes {missing[:5]}")
    fill = index[column].to_numpy(float) / index.episode_id.map(capacity).to_numpy(float)
    if not np.isfinite(fill).all():
        bad = index.episode_id[~np.isfinite(fill)].iloc[0]
        raise LabelError(f"{dataset_dir / 'index.parquet'}: {column} is not a number in episode {bad}")
    return pd.Series(fill.astype(np.float32), index=index["sample"].to_numpy(), name="fill")


def retreat_fill(labels: pd.DataFrame, fill: pd.Series) -> dict:
    """Where the demonstrators began to slow down: the target's fill at each episode's first frame of
    phase 2 (median over episodes) and how much more arrived after it (the drink in flight and the
    stream's tail: the final fill minus that, median)."""
    at, extra = [], []
    for _, g in labels.sort_values(["episode_id", "frame"]).groupby("episode_id"):
        slowing = g[g.phase == 2]
        if len(slowing):
            f0 = float(fill[int(slowing["sample"].iloc[0])])
            at.append(f0)
            extra.append(float(fill[int(g["sample"].iloc[-1])]) - f0)
    if not at:
        raise LabelError("no demonstration has a slowing-down phase: the fill at which operators slow down is unknown")
    return {"retreat_fill": float(np.median(at)), "overshoot": float(np.median(extra)), "episodes": len(at)}


def qa_violations(phase, state, n_states: int) -> list[str]:
    """What is wrong with a label sequence: going backwards, skipping a phase, state and phase disagreeing."""
    phase, state = np.asarray(phase), np.asarray(state)
    problems = []
    for name, seq in (("phase", phase), ("state", state)):
        back = np.flatnonzero(np.diff(seq) < 0)
        if len(back):
            f = int(back[0]) + 1
            problems.append(f"{name} goes backwards at frame {f} ({int(seq[f - 1])} -> {int(seq[f])})")
    present = sorted(set(int(c) for c in phase))
    if present != [0, 1, 2, 3]:
        missing = sorted({0, 1, 2, 3} - set(present))
        problems.append(f"phases {missing} ({', '.join(PHASE_NAMES[m] for m in missing)}) never occur")
    jumps = np.flatnonzero(np.diff(phase) > 1)
    if len(jumps):
        f = int(jumps[0]) + 1
        problems.append(f"phase skips from {int(phase[f - 1])} to {int(phase[f])} at frame {f}")
    expect = {0: (0, 0), 1: (1, n_states - 1), 2: (n_states, n_states), 3: (n_states + 1, n_states + 1)}
    for c, (lo, hi) in expect.items():
        bad = np.flatnonzero((phase == c) & ((state < lo) | (state > hi)))
        if len(bad):
            f = int(bad[0])
            problems.append(f"state {int(state[f])} at frame {f} does not belong to phase {c} (expected {lo}..{hi})")
    return problems


def judge_from_truth(table: pd.DataFrame, capacity_ml: float, truth: dict | None, tol_ml: float,
                     success_fill: float, n_states: int) -> tuple[bool, str]:
    """Success of a recorded demonstration by the paper's rule: no spill and at least 90 % full
    (or, for a goal volume, within k = V_all / N of the goal)."""
    spilled = float(table[GT_PREFIX + "spilled_ml"].iloc[-1])
    final = float(table[GT_PREFIX + "target_ml"].iloc[-1])
    goal = ((truth or {}).get("options") or {}).get("goal_ml")
    if spilled >= tol_ml:
        causes = {c: float(table[f"{GT_PREFIX}spilled_{c}_ml"].iloc[-1]) for c in ("miss", "overflow", "dribble", "surge")
                  if f"{GT_PREFIX}spilled_{c}_ml" in table}
        worst = max(causes, key=causes.get) if causes else "unknown"
        return False, f"spilled {spilled:.1f} ml (mostly {worst})"
    if goal is not None:
        if abs(final - goal) > capacity_ml / n_states:
            return False, f"poured {final:.0f} ml for a goal of {goal:.0f} ml"
        return True, ""
    if final < success_fill * capacity_ml:
        return False, f"underfilled: {100 * final / capacity_ml:.0f} % of {capacity_ml:.0f} ml"
    return True, ""


def assign_split(episodes: pd.DataFrame, train_scenes, test_fraction: float, seed: int) -> pd.Series:
    """By episode, never by frame: test_fraction of the eligible episodes of the train scenes go to
    'test', spread over the scenes; other scenes are 'heldout'; ineligible ones 'rejected'."""
    rng = np.random.default_rng(seed)
    split = pd.Series("rejected", index=episodes.index, dtype=object)
    eligible = episodes.eligible & episodes.scene.isin(list(train_scenes))
    split[episodes.eligible & ~episodes.scene.isin(list(train_scenes))] = "heldout"
    pool = episodes[eligible]
    n_test = int(round(test_fraction * len(pool)))
    groups = {s: list(rng.permutation(g.index.to_numpy())) for s, g in pool.groupby("scene")}
    quota = {s: test_fraction * len(g) for s, g in groups.items()}
    take = {s: int(math.floor(q)) for s, q in quota.items()}
    # Largest remainder, ties at random: the test set spreads over as many scenes as it can.
    rest = sorted(groups, key=lambda s: (quota[s] - take[s], rng.random()), reverse=True)
    for s in rest[: max(0, n_test - sum(take.values()))]:
        take[s] += 1
    for s, idx in groups.items():
        k = min(take[s], len(idx) - 1) if len(idx) > 1 else 0  # keep at least one episode of a scene in train
        split[idx[:k]] = "test"
        split[idx[k:]] = "train"
    return split


def _slope(t, y) -> float:
    if len(t) < 2 or np.ptp(t) == 0:
        return float("nan")
    return float(np.polyfit(t, y, 1)[0])


def deployment_statistics(labels: pd.DataFrame, n_states: int, quantile: float) -> dict:
    """omega bounds per state, theta bounds per phase, and the approaching and leaving velocities
    by linear regression of the tilt over time (paper Section II-D), from training episodes."""
    def bounds(x):
        x = np.asarray(x, dtype=float)
        if not len(x):
            return None
        return [float(np.quantile(x, quantile)), float(np.quantile(x, 1.0 - quantile))]

    omega = {int(s): bounds(g.omega) for s, g in labels.groupby("state")}
    theta = {int(c): bounds(g.tilt) for c, g in labels.groupby("phase")}
    approach, leave = [], []
    for _, ep in labels.groupby("episode_id"):
        a = ep[ep.phase == 0]
        approach.append(_slope(a.t.to_numpy(), a.tilt.to_numpy()))
        lv = ep[(ep.phase == 3) & (ep.tilt > math.radians(1.0))]
        leave.append(_slope(lv.t.to_numpy(), lv.tilt.to_numpy()))
    approach = [v for v in approach if math.isfinite(v)]
    leave = [v for v in leave if math.isfinite(v)]
    return {
        "n_states": n_states,
        "bounds_quantile": quantile,
        "omega_bounds_per_state": {str(s): omega.get(s) for s in range(n_states + 2)},
        "theta_bounds_per_phase": {str(c): theta.get(c) for c in range(4)},
        "omega_approach": float(np.mean(approach)) if approach else None,
        "omega_leave": float(np.mean(leave)) if leave else None,
        "episodes": int(labels.episode_id.nunique()),
        "units": {"omega": "rad/s", "theta": "rad"},
    }


@dataclass
class LabelResult:
    labels: pd.DataFrame
    episodes: pd.DataFrame
    stats: dict
    metrics: dict


def label_dataset(dataset_dir, out_dir, n_states: int = 8, train_scenes=range(1, 21), test_fraction: float = 0.2,
                  spill_tolerance_ml: float = 1.0, success_fill: float = 0.9, flow_threshold_ml_s: float = 0.5,
                  bounds_quantile: float = 0.0, seed: int = 0) -> LabelResult:
    dataset_dir, out_dir = Path(dataset_dir), Path(out_dir)
    index = pd.read_parquet(dataset_dir / "index.parquet")
    records = json.loads((dataset_dir / "episodes.json").read_text())
    if not records:
        raise LabelError(f"{dataset_dir}: the dataset holds no episodes")
    rows, parts = [], []
    by_episode = dict(tuple(index.groupby("episode_id", sort=False)))
    for rec in records:
        eid = rec["episode_id"]
        table = by_episode[eid].sort_values("frame")
        row = {"episode_id": eid, "scene": rec["scene"], "source": rec["source"], "n_frames": len(table),
               "capacity_ml": rec["capacity_ml"], "label_source": "", "success": None, "reason": "", "qa": ""}
        phase = state = None
        ann = rec.get("annotations")
        has_truth = GT_PREFIX + "outflow_ml_s" in table and table[GT_PREFIX + "outflow_ml_s"].notna().all()
        try:
            if ann is not None:
                if ann["n_states"] != n_states:
                    raise LabelError(f"annotated with N={ann['n_states']} but the pipeline labels N={n_states}")
                phase = fmt.expand_boundaries({int(k): v for k, v in ann["phases"].items()}, len(table))
                state = fmt.expand_boundaries({int(k): v for k, v in ann["states"].items()}, len(table))
                row["label_source"] = "annotations"
            elif has_truth:
                phase = phases_from_truth(table[GT_PREFIX + "outflow_ml_s"], table[GT_PREFIX + "inflow_ml_s"],
                                          table[GT_PREFIX + "in_flight_ml"], table["omega"], flow_threshold_ml_s)
                state = states_from_phases(phase, table[GT_PREFIX + "target_ml"], rec["capacity_ml"], n_states)
                row["label_source"] = "ground_truth"
            else:
                raise LabelError("no labels: neither annotations.yaml nor the world's ground truth")
        except LabelError as e:
            row["reason"] = f"unlabelled: {e}"
        if has_truth:
            row["success"], why = judge_from_truth(table, rec["capacity_ml"], rec.get("ground_truth"),
                                                   spill_tolerance_ml, success_fill, n_states)
        else:
            verdict = (ann or {}).get("success", rec["meta"].get("success"))
            row["success"], why = verdict, "" if verdict is not False else "marked unsuccessful by the operator"
        if row["success"] is False and not row["reason"]:
            row["reason"] = f"unsuccessful demonstration: {why}"
        if phase is not None:
            problems = qa_violations(phase, state, n_states)
            row["qa"] = "; ".join(problems)
            if problems and not row["reason"]:
                row["reason"] = f"label QA: {problems[0]}"
            part = table[["sample", "episode_id", "scene", "frame", "t", "omega", "tilt"]].copy()
            part["phase"], part["state"] = phase, state
            parts.append(part)
        rows.append(row)
    episodes = pd.DataFrame(rows)
    # Unknown success (a real recording with no verdict) is kept, and said so in the table.
    episodes["eligible"] = (episodes.reason == "") & (episodes.success.fillna(True).astype(bool))
    episodes.loc[episodes.success.isna() & episodes.eligible, "qa"] += " success unverified"
    episodes["split"] = assign_split(episodes, train_scenes, test_fraction, seed)
    labels = pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(
        columns=["sample", "episode_id", "scene", "frame", "t", "omega", "tilt", "phase", "state"])
    labels = labels.merge(episodes[["episode_id", "split"]], on="episode_id", how="left")
    train = labels[labels.split == "train"]
    if train.empty:
        raise LabelError("no episode is left for training (see the episodes table for the reasons)")
    stats = deployment_statistics(train, n_states, bounds_quantile)
    metrics = label_metrics(episodes, labels, n_states)
    out_dir.mkdir(parents=True, exist_ok=True)
    labels.to_parquet(out_dir / "labels.parquet", index=False)
    episodes.drop(columns=["eligible"]).to_csv(out_dir / "episodes.csv", index=False)
    (out_dir / "deploy_stats.json").write_text(json.dumps(stats, indent=2) + "\n")
    demonstrators = out_dir / "demonstrators.json"
    demonstrators.unlink(missing_ok=True)
    try:  # the target's volume (a scale under it): where the operators slowed down, the fill-paced presets' stop
        found = retreat_fill(train, fill_fractions(dataset_dir))
    except LabelError as e:  # recordings without a scale: no fill-paced method can be shipped from them
        print(f"no {demonstrators.name}: {e}")
    else:
        doc = {**found, "split": "train", "what": "the target's fill V / V_all at each training demonstration's "
               "first frame of slowing down (median), and what arrived after it (median)"}
        demonstrators.write_text(json.dumps(doc, indent=2) + "\n")
    return LabelResult(labels, episodes, stats, metrics)


def label_metrics(episodes: pd.DataFrame, labels: pd.DataFrame, n_states: int) -> dict:
    used = labels[labels.split.isin(["train", "test"])]
    rejected = episodes[episodes.split == "rejected"]
    reasons = rejected.reason.str.split(":").str[0].value_counts()
    return {
        "episodes": int(len(episodes)),
        "episodes_by_split": {k: int(v) for k, v in episodes.split.value_counts().items()},
        "frames_by_split": {k: int(v) for k, v in labels.split.value_counts().items()},
        "rejected_by_reason": {k: int(v) for k, v in reasons.items()},
        "qa_violations": int((episodes.qa.str.contains("backwards|never occur|skips|does not belong")).sum()),
        "phase_counts": {str(c): int((used.phase == c).sum()) for c in range(4)},
        "state_counts": {str(s): int((used.state == s).sum()) for s in range(n_states + 2)},
    }


def add_tilt_ahead(labels: pd.DataFrame, horizon_frames: int) -> pd.DataFrame:
    """BC's target: the tilt ``horizon_frames`` later in the same episode (the last tilt at the end).
    The tilt now is plain to see in the frame; where the operator takes the cup next is the action."""
    labels = labels.copy()
    labels["tilt_ahead"] = tilts_later(labels, [int(horizon_frames)])[int(horizon_frames)]
    return labels


def tilts_later(labels: pd.DataFrame, steps) -> dict[int, pd.Series]:
    """For each j of ``steps``, each frame's tilt j frames later in the same episode (past the
    episode's end, its last tilt): one sort and one grouping for every j."""
    g = labels.sort_values("frame").groupby("episode_id").tilt
    last = g.transform(lambda s: s.iloc[-1])
    return {int(j): g.shift(-int(j)).fillna(last) for j in steps}


def chunk_columns(chunk: int) -> list[str]:
    """The columns ``add_tilt_chunk`` adds: tilt_ahead_1 .. tilt_ahead_<chunk>."""
    return [f"tilt_ahead_{j}" for j in range(1, int(chunk) + 1)]


def add_tilt_chunk(labels: pd.DataFrame, chunk: int) -> pd.DataFrame:
    """The ACT-style baseline's target: the tilts of the next ``chunk`` frames of the same episode
    (tilt_ahead_j, j frames later; past the episode's end its last tilt: the cup is put down)."""
    if int(chunk) < 1:
        raise ValueError(f"chunk {chunk}: at least one step ahead")
    later = tilts_later(labels, range(1, int(chunk) + 1))
    return labels.assign(**{col: later[j] for j, col in enumerate(chunk_columns(chunk), start=1)})
