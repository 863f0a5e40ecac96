"""Where closed-loop pours fail: a ladder of controllers on the success suite's own trials.

Each rung changes one thing on the same trials (same scenes, same world seeds):

=====================  ===========================================================
``operator``           the simulated teleoperator (the demonstrator's own rate)
``oracle_both``        EHIL with the true phase and the true state, F3 on the frames
``oracle_state``       EHIL with F1's phase and the true state
``oracle_phase``       EHIL with the true phase and F2's state
``ehil``               EHIL as the paper defines it (from ``evaluate_online``)
``bc``                 the behaviour-cloning baseline (from ``evaluate_online``)
(a variant)            each other method ``evaluate_online`` ran, e.g. ``ehil_target_view``
=====================  ===========================================================

The oracle rungs are diagnostics: they read the world's ground truth while the robot pours,
which no real controller can. They are not methods of the registry, so no bundle can hold
them, and every record they leave says ``diagnostic: True``.

The true phase is what the labels would say, decided causally: approaching until drink leaves
the lip, pouring until the drink in the target and in the air reaches the fill at which the
demonstrators began to slow down (the median over the training pours, from the labels),
slowing down until the stream has ended, then leaving. The true state is the label's:
floor(V / k) + 1 within 1..N-1 while pouring, N slowing down, N + 1 leaving.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from ehil.evaluation import online
from ehil.policy.methods import get_method
from ehil.rollout.trial import Trial, run_trial
from ehil.sim.geometry import ML
from ehil.sim.record import plan_demonstrations, run_teleop
from ehil.sim.world import PhysicsConfig, PouringWorld

RUNGS = ("operator", "oracle_both", "oracle_state", "oracle_phase", "ehil", "bc")
ORACLE_RUNGS = {"oracle_both": (True, True), "oracle_state": (False, True), "oracle_phase": (True, False)}
SUITE = "diagnose"
FLOW_THRESHOLD_ML_S = 0.5  # the labels' flow threshold (ehil.data.label.phases_from_truth)
QUIET_IN_FLIGHT_ML = 0.1


def next_true_phase(phase: int, outflow_ml_s: float, inflow_ml_s: float, in_flight_ml: float,
                    committed_fraction: float, slow_fill: float) -> int:
    """The true phase after ``phase`` given this step's ground truth (monotone, as the labels)."""
    if phase == 0 and outflow_ml_s > FLOW_THRESHOLD_ML_S:
        phase = 1
    if phase == 1 and committed_fraction >= slow_fill:
        phase = 2
    if phase == 2 and outflow_ml_s <= FLOW_THRESHOLD_ML_S and inflow_ml_s <= FLOW_THRESHOLD_ML_S \
            and in_flight_ml < QUIET_IN_FLIGHT_ML:
        phase = 3
    return phase


def true_state(phase: int, target_ml: float, capacity_ml: float, n_states: int) -> int:
    if phase == 0:
        return 0
    if phase == 2:
        return n_states
    if phase == 3:
        return n_states + 1
    return int(min(max(math.floor(target_ml / (capacity_ml / n_states)) + 1, 1), n_states - 1))


def true_phases(trace: pd.DataFrame, capacity_ml: float, slow_fill: float) -> np.ndarray:
    """The true phase along a recorded trial (its trace's ground-truth columns)."""
    phase, out = 0, []
    for r in trace.itertuples():
        phase = next_true_phase(phase, r.true_outflow_ml_s, r.true_inflow_ml_s, r.true_in_flight_ml,
                                (r.true_target_ml + r.true_in_flight_ml) / capacity_ml, slow_fill)
        out.append(phase)
    return np.array(out, dtype=np.int64)


class TruePerception:
    """Replaces F1's and/or F2's probabilities with the true phase or state, one-hot.
    DIAGNOSTIC ONLY: it reads the world's ground truth."""

    def __init__(self, phase: bool, state: bool, n_states: int, slow_fill: float):
        self.use_phase, self.use_state = phase, state
        self.n, self.slow_fill = n_states, slow_fill
        self.phase = 0

    def __call__(self, world: PouringWorld, outputs: dict) -> dict:
        t = world.truth()
        cap = world.target.capacity / ML
        self.phase = next_true_phase(self.phase, t.outflow_ml_s, t.inflow_ml_s, t.in_flight_ml,
                                     (t.target_ml + t.in_flight_ml) / cap, self.slow_fill)
        out = dict(outputs)
        if self.use_phase:
            out["phase_probs"] = np.eye(4)[self.phase]
        if self.use_state:
            out["state_probs"] = np.eye(self.n + 2)[true_state(self.phase, t.target_ml, cap, self.n)]
        return out


def slowing_fill(labels: pd.DataFrame, index: pd.DataFrame, episodes: list[dict]) -> float:
    """Median over the training pours of (drink in the target + in the air) / capacity at the first
    'slowing down' frame: where the demonstrators began to slow down."""
    cap = {e["episode_id"]: float(e["capacity_ml"]) for e in episodes}
    d = labels[["sample", "episode_id", "phase", "split"]].merge(
        index[["sample", "gt_target_ml", "gt_in_flight_ml"]], on="sample")
    first = d[(d.split == "train") & (d.phase == 2)].sort_values("sample").groupby("episode_id").first()
    if not len(first):
        raise ValueError("the labels hold no training pour with a 'slowing down' phase")
    fill = (first.gt_target_ml + first.gt_in_flight_ml) / first.index.map(cap)
    return float(np.median(fill))


def plan_ladder(ev, n_states: int, rungs=("operator", *ORACLE_RUNGS)) -> list[Trial]:
    """The success suite's trials, once per rung run here (EHIL and BC come from evaluate_online)."""
    base = online.plan_trials(ev, n_states, suites=("success",), methods=("ehil",))
    return [Trial(f"{SUITE}:{rung}", t.case, t.scene, t.seed, "ehil" if rung != "operator" else "operator")
            for rung in rungs for t in base]


def _run_rung(args):
    """One ladder trial in a worker of ``online.run_trials``."""
    trial, _ = args
    rung = trial.suite.split(":", 1)[1]
    w = online._WORKER
    use_phase, use_state = ORACLE_RUNGS[rung]
    rt = w["runtimes"]["ehil"]
    perception = TruePerception(use_phase, use_state, rt.limits.n_states, w["extra"]["slow_fill"])
    res = run_trial(rt, trial, w["physics"], w["resolution"], perception=perception)
    res.record.update(rung=rung, diagnostic=True)
    return res.record, res.trace


def run_operator(trials: list[Trial], seed: int, operators: int, physics: PhysicsConfig) -> pd.DataFrame:
    """The simulated teleoperator on each trial's scene and world seed (physics only: it needs no frames)."""
    rows = []
    for t in trials:
        # The demonstration plan's operator for trial index (seed mod operators) of this scene, on this world seed.
        spec = plan_demonstrations(seed, [t.scene], 1 + t.seed % operators, [], 0, operators)[-1]
        spec = replace(spec, episode_id=t.trial_id, seed=t.seed)
        world = PouringWorld(physics, render=False)
        for _ in run_teleop(world, spec):
            pass
        out = world.outcome()
        rows.append({"trial_id": t.trial_id, "suite": t.suite, "case": t.case, "scene": t.scene, "seed": t.seed,
                     "method": "operator", "rung": "operator", "diagnostic": False, "success": out["success"],
                     "final_ml": out["final_ml"], "capacity_ml": out["capacity_ml"],
                     "fill_fraction": out["fill_fraction"], "spilled_ml": out["spilled_ml"],
                     "failure_causes": ",".join(out["failure_causes"])})
    return pd.DataFrame(rows)


def slowing_delays(records: pd.DataFrame, traces: pd.DataFrame, slow_fill: float, n_states: int) -> pd.DataFrame:
    """Per trial: when the controller began to slow down and when the true phase did (s), and the
    true fill when the controller did. The controller slows down in state N (Algorithm 2: F1's
    'slowing down' sets s = N, and so does F2 reaching s_goal), whichever network saw it first."""
    rows = []
    for r in records.itertuples():
        tr = traces[traces.trial_id == r.trial_id]
        if not len(tr):
            continue
        truth = true_phases(tr, r.capacity_ml, slow_fill)
        t_true = tr.t.to_numpy()[truth >= 2]
        slowing = (tr.state >= n_states).to_numpy()
        t_ctrl = tr.t[slowing].to_numpy()
        fill = tr.true_target_ml[slowing].to_numpy()
        rows.append({"trial_id": r.trial_id, "method": r.method, "scene": r.scene, "t_true_s": t_true[0] if len(t_true) else np.nan,
                     "t_controller_s": t_ctrl[0] if len(t_ctrl) else np.nan,
                     "fill_at_controller_slow": fill[0] / r.capacity_ml if len(fill) else np.nan})
    d = pd.DataFrame(rows)
    if len(d):
        d["delay_s"] = d.t_controller_s - d.t_true_s
    return d


def fill_reading_errors(records: pd.DataFrame, traces: pd.DataFrame, top: float = 0.8) -> dict:
    """The fill network's closed-loop error, per method that reads one (``fill_reading`` in its
    traces, e.g. ehil_fill_stop): on the steps while pouring (the phase its stop rule acts in) with
    the target truly at least ``top`` full, the reading less the true V / V_all in points of the
    capacity (bias: mean; mae: mean absolute), per scene and over seen and unseen scenes.
    Diagnostic: it reads the world's ground truth after the pour, never while it runs."""
    if "fill_reading" not in traces or not len(traces):
        return {}
    t = traces[traces.fill_reading.notna() & (traces.phase == 1)]
    cols = ["trial_id", "method", "scene", "case", "capacity_ml"]
    t = t.merge(records[cols], on="trial_id", how="inner")
    t = t.assign(truth=t.true_target_ml / t.capacity_ml)
    t = t[t.truth >= top].assign(error_pts=lambda d: 100 * (d.fill_reading - d.truth))

    def figures(g):
        return {"steps": int(len(g)), "trials": int(g.trial_id.nunique()),
                "bias_pts": float(g.error_pts.mean()) if len(g) else None,  # None: no step that full
                "mae_pts": float(g.error_pts.abs().mean()) if len(g) else None}

    out = {}
    for method, g in t.groupby("method"):
        out[method] = {"diagnostic": True, "top_fill": top, **{case: figures(g[g.case == case]) for case in ("seen", "unseen")},
                       "per_scene": {str(int(s)): figures(h) for s, h in g.groupby("scene")}}
    return out


def top_state_accuracy(predictions: pd.DataFrame, n_states: int, column: str = "state_pred") -> pd.DataFrame:
    """F2's accuracy on the test frames labelled N-1 and N, per scene (offline, from evaluate_offline;
    ``column``: which F2's predictions, state_target_pred for the target view's)."""
    d = predictions[(predictions.split == "test") & predictions.state.isin([n_states - 1, n_states])]
    return (d.assign(right=d[column] == d.state).groupby(["scene", "state"]).right.agg(["mean", "size"])
            .reset_index().rename(columns={"mean": "accuracy", "size": "frames"}))


def _variant_figures(records: pd.DataFrame, delays: pd.DataFrame, rung: str, scenes) -> dict:
    """A variant's rate, final fill and slowing-down delay over some scenes of the ladder."""
    v = records[(records.rung == rung) & records.scene.isin(scenes)]
    vd = delays[delays.scene.isin(scenes)] if len(delays) else delays
    return {"rate": online.rate(v), "final_fill_pct_mean": float(100 * v.fill_fraction.mean()),
            "final_fill_pct_sd": float(100 * v.fill_fraction.std(ddof=0)),
            "slowing_delay_s_mean": float(vd.delay_s.mean()) if len(vd) else float("nan")}


def summarise_ladder(records: pd.DataFrame, delays: pd.DataFrame, top: pd.DataFrame, shapes: dict) -> dict:
    """Each rung's rate with n and a 95 % Wilson interval (seen, unseen, all), its failures, and per
    scene and container shape what explains EHIL's failures."""
    out = {"rungs": {}}
    for rung in [*RUNGS, *sorted(set(records.rung) - set(RUNGS))]:
        g = records[records.rung == rung]
        if not len(g):
            continue
        out["rungs"][rung] = {"diagnostic": rung in ORACLE_RUNGS, "seen": online.rate(g[g.case == "seen"]),
                              "unseen": online.rate(g[g.case == "unseen"]), "overall": online.rate(g),
                              "failures": online.failure_counts(g),
                              "per_scene": {str(s): online.rate(h) for s, h in g.groupby("scene")}}
    ehil = records[records.rung == "ehil"]
    variants = sorted(set(records.rung) - set(RUNGS))
    delays_of = {m: delays[delays.method == m] if len(delays) else delays for m in ("ehil", *variants)}
    per_scene = {}
    for scene, g in ehil.groupby("scene"):
        fill = 100 * g.fill_fraction
        dl = delays_of["ehil"]
        dl = dl[dl.scene == scene] if len(dl) else dl
        tp = top[top.scene == scene] if len(top) else top
        per_scene[str(scene)] = {
            "shape": shapes.get(int(scene)), "ehil": online.rate(g),
            "final_fill_pct_mean": float(fill.mean()), "final_fill_pct_sd": float(fill.std(ddof=0)),
            "slowing_delay_s_mean": float(dl.delay_s.mean()) if len(dl) else float("nan"),
            "slowing_delay_s_sd": float(dl.delay_s.std(ddof=0)) if len(dl) else float("nan"),
            "fill_at_controller_slow_mean": float(dl.fill_at_controller_slow.mean()) if len(dl) else float("nan"),
            "f2_top_state_accuracy": {str(int(r.state)): float(r.accuracy) for r in tp.itertuples()},
        }
        for m in variants:  # the same figures for each variant on the same trials
            per_scene[str(scene)][m] = _variant_figures(records, delays_of[m], m, [scene])
    out["ehil_per_scene"] = per_scene
    by_shape = {}
    for shape in sorted({v["shape"] for v in per_scene.values() if v["shape"]}):
        scenes = [int(s) for s, v in per_scene.items() if v["shape"] == shape]
        g = ehil[ehil.scene.isin(scenes)]
        dl = delays_of["ehil"]
        dl = dl[dl.scene.isin(scenes)] if len(dl) else dl
        tp = top[top.scene.isin(scenes)] if len(top) else top
        by_shape[shape] = {"scenes": scenes, "ehil": online.rate(g),
                           "final_fill_pct_mean": float(100 * g.fill_fraction.mean()),
                           "final_fill_pct_sd": float(100 * g.fill_fraction.std(ddof=0)),
                           "slowing_delay_s_mean": float(dl.delay_s.mean()) if len(dl) else float("nan"),
                           "f2_top_state_accuracy": float((tp.accuracy * tp.frames).sum() / tp.frames.sum())
                           if len(tp) else float("nan")}
        for m in variants:
            by_shape[shape][m] = _variant_figures(records, delays_of[m], m, scenes)
    out["ehil_per_shape"] = by_shape
    return out


def ladder_table(summary: dict) -> pd.DataFrame:
    rows = []
    for rung, r in summary["rungs"].items():
        for case in ("seen", "unseen", "overall"):
            x = r[case]
            rows.append({"rung": rung, "case": case, "successes": x["successes"], "trials": x["trials"],
                         "rate": x["rate"], "ci95_low": x["ci95"][0], "ci95_high": x["ci95"][1],
                         "diagnostic": r["diagnostic"]})
    return pd.DataFrame(rows)


def plot_ladder(table: pd.DataFrame, out: Path) -> Path:
    """The ladder as bars with their 95 % intervals (oracle rungs hatched: diagnostics)."""
    from ehil.plotting import pyplot, save_figure

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(9, 3.6))
    rungs = list(dict.fromkeys(table.rung))
    colors = {"seen": "#1f77b4", "unseen": "#ff7f0e", "overall": "#555555"}
    for j, case in enumerate(("seen", "unseen", "overall")):
        g = table[table.case == case].set_index("rung").reindex(rungs)
        xs = np.arange(len(rungs)) + (j - 1) * 0.27
        err = np.vstack([g.rate - g.ci95_low, g.ci95_high - g.rate])
        bars = ax.bar(xs, g.rate, 0.27, yerr=err, capsize=3, color=colors[case], label=case, alpha=0.85)
        for b, diag in zip(bars, g.diagnostic):
            if diag:
                b.set_hatch("//")
        for x, r in zip(xs, g.itertuples()):
            ax.text(x, 0.02, f"{r.successes}/{r.trials}", ha="center", fontsize=6, rotation=90, color="white")
    ax.set_xticks(range(len(rungs)), rungs)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("success rate (95 % CI)")
    ax.set_title("Where pours fail: the ladder on the success suite's trials (hatched: oracle, diagnostic)", fontsize=9)
    ax.legend(fontsize=7)
    return save_figure(fig, out)


def diagnose(cfg, models_dir, labels_dir, dataset_dir, online_dir, predictions_path, progress: bool = True):
    """Run the ladder's own rungs, join EHIL and BC from evaluate_online, and summarise."""
    import tempfile

    from ehil.config import to_dict
    from ehil.deploy.export import write_bundle
    from ehil.evaluation.lambda_tuning import read_tuned_lambda
    from ehil.policy.constraints import limits_from_labels
    from ehil.sim.scenes import get_scene

    labels = pd.read_parquet(Path(labels_dir) / "labels.parquet")
    index = pd.read_parquet(Path(dataset_dir) / "index.parquet", columns=["sample", "gt_target_ml", "gt_in_flight_ml"])
    episodes = json.loads((Path(dataset_dir) / "episodes.json").read_text())
    slow_fill = slowing_fill(labels, index, episodes)
    physics = PhysicsConfig(**to_dict(cfg.world.physics))
    ev = cfg.evaluate
    trials = plan_ladder(ev, int(cfg.data.label.n_states))
    op_trials = [t for t in trials if t.method == "operator"]
    oracle_trials = [t for t in trials if t.method != "operator"]
    operator = run_operator(op_trials, int(cfg.seed), int(cfg.data.episodes.operators), physics)
    limits = limits_from_labels(labels_dir, cfg.deploy.alpha_quantile)
    with tempfile.TemporaryDirectory() as tmp:
        write_bundle(tmp, models_dir, limits, read_tuned_lambda(models_dir), cfg.data.ingest.resolution,
                     int(cfg.data.ingest.fps), methods=("ehil",))
        oracle, oracle_traces = online.run_trials(tmp, oracle_trials, physics, cfg.world.resolution, int(ev.workers),
                                                  None, progress, job=_run_rung, worker_extra={"slow_fill": slow_fill})
    paper = pd.read_csv(Path(online_dir) / "trials.csv")
    paper = paper[paper.suite == "success"].assign(rung=lambda d: d.method, diagnostic=False)
    paper_traces = pd.read_parquet(Path(online_dir) / "traces.parquet")
    graphs = paper[paper.method.map(lambda m: get_method(m).uses_lambda)]  # EHIL and its variants: with states
    delays = slowing_delays(graphs, paper_traces[paper_traces.trial_id.isin(graphs.trial_id)], slow_fill,
                            int(cfg.data.label.n_states))
    predictions = pd.read_parquet(predictions_path)
    top = top_state_accuracy(predictions, int(cfg.data.label.n_states))
    records = pd.concat([operator, oracle, paper], ignore_index=True)
    shapes = {int(s): get_scene(int(s)).shape for s in records.scene.unique()}
    summary = summarise_ladder(records, delays, top, shapes)
    if "state_target_pred" in predictions:  # the target view's F2 (ehil_target_view) on the same frames
        tv = top_state_accuracy(predictions, int(cfg.data.label.n_states), "state_target_pred")
        for scene, v in summary["ehil_per_scene"].items():
            t = tv[tv.scene == int(scene)]
            v["f2_target_view_top_state_accuracy"] = {str(int(r.state)): float(r.accuracy) for r in t.itertuples()}
        for v in summary["ehil_per_shape"].values():
            t = tv[tv.scene.isin(v["scenes"])]
            v["f2_target_view_top_state_accuracy"] = (float((t.accuracy * t.frames).sum() / t.frames.sum())
                                                      if len(t) else float("nan"))
    summary["fill_reading"] = fill_reading_errors(paper, paper_traces)
    summary["slow_fill"] = slow_fill
    return records, oracle_traces, delays, summary
