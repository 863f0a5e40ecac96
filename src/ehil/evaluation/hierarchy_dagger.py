"""The paper's own remedy for its gap, measured (issue 38): data aggregation (DAgger, Ross et al.
2011) of the robot's own frames for F1 and F2, with no added rule.

Why: the diagnosis ladder found that F1/F2 see "slowing down" late under the robot's own motion.
The demonstrations show the target near full only as the operator's tilt eases off; the paper's
EHIL pours on at full stream there, a picture no demonstration holds (covariate shift). Aggregation
runs the learner's policy (the paper's EHIL) on the training scenes and labels every frame it
visits by the label stage's causal rules (``ehil.data.label.phases_from_truth``), with one
expert's answer added: slowing down begins where the demonstrators began it (their median fill at
their first frame of phase 2, ``demonstrators.retreat_fill``), or where the robot itself tilted
back, whichever comes first. The states then follow from the phases and the target's fill as for
a demonstration (``states_from_phases``). On a rig the fill is the scale under the target, as the
demonstrations' ``gt_target_ml``; the controller that pours reads the frames alone.

F1 and F2 then train again from their weights on the demonstrations and these frames; F3, which
reads F2's frozen f(.), trains again on the new f(.) of the demonstrations (no expert labels a
tilt rate for the robot's frames). The method is the paper's EHIL unchanged: same B(.), lambda,
M(.) and Algorithm 2; only its three networks differ.

    <rollouts>/frames.npy      uint8 (n, h, w, 3) RGB: the whole frame as the runtime reads it
    <rollouts>/index.parquet   one row per kept frame: sample, trial_id, scene, seed, frame, step, t,
                               phase, state (the labels), fill, robot_phase, robot_state (what it decided)
"""

from __future__ import annotations

import cv2
import numpy as np
import pandas as pd
from omegaconf import OmegaConf

from ehil.data.label import LabelError, phases_from_truth, states_from_phases
from ehil.evaluation import online
from ehil.evaluation.aggregate import collect_with, plan_rollouts
from ehil.evaluation.rule_ablation import paired_difference
from ehil.rollout.trial import Trial, run_trial
from ehil.vocabulary import on_stride


def expert_labels(trace: pd.DataFrame, capacity_ml: float, slow_down_fill: float, n_states: int,
                  flow_threshold: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Phase and state of every step of a rollout by the label stage's rules, slowing down from the
    first step at ``slow_down_fill`` (the demonstrators') or the robot's own retreat, whichever is
    first. Raises LabelError where the rules cannot label it (no drink ever came out)."""
    fill = trace.true_target_ml.to_numpy(float) / float(capacity_ml)
    at = np.flatnonzero(fill >= float(slow_down_fill))
    phase = phases_from_truth(trace.true_outflow_ml_s, trace.true_inflow_ml_s, trace.true_in_flight_ml, trace.omega,
                              flow_threshold, expert_retreat=int(at[0]) if len(at) else None)
    return phase, states_from_phases(phase, trace.true_target_ml, capacity_ml, n_states)


ROW_COLUMNS = ["trial_id", "step", "t", "fill_reading", "scene", "seed", "frame", "fill", "phase", "state",
               "robot_phase", "robot_state", "view"]


def _collect_one(args):
    """One rollout in a worker of ``online.run_trials``: its record and the kept steps' rows with
    their expert labels and the whole frame as the runtime reads it (column ``view``)."""
    trial, _ = args
    w = online._WORKER
    rt = w["runtimes"][trial.method]
    x = w["extra"]
    res = run_trial(rt, trial, w["physics"], w["resolution"], keep_frames=True)
    tr, cap = res.trace, res.record["capacity_ml"]
    try:
        phase, state = expert_labels(tr, cap, x["slow_down_fill"], x["n_states"], x["flow_threshold"])
    except LabelError as e:  # nothing to learn from: say so in the record, keep no frame
        res.record.update(unlabelled=str(e), slowing_lag_steps=None)
        return res.record, pd.DataFrame(columns=ROW_COLUMNS)
    fill = (tr.true_target_ml / cap).to_numpy()
    # Every keep_stride-th step, and every step at least keep_above full until the drink stops
    # flowing (after it the target stays full and the leaving frames would outnumber the rest).
    keep = on_stride(np.arange(len(fill)), x["keep_stride"]) | ((fill >= x["keep_above"]) & (phase < 3))
    width, height = rt.prep["resize"]
    views = [cv2.cvtColor(cv2.resize(f, (width, height), interpolation=cv2.INTER_AREA), cv2.COLOR_BGR2RGB)
             for f, k in zip(res.frames, keep) if k]  # as ingest reads a frame
    rows = tr.loc[keep, ["trial_id", "step", "t", "fill_reading"]].assign(
        scene=trial.scene, seed=trial.seed, frame=np.flatnonzero(keep), fill=fill[keep], phase=phase[keep],
        state=state[keep], robot_phase=tr.phase.to_numpy()[keep], robot_state=tr.state.to_numpy()[keep])
    rows["view"] = views
    rows = rows[ROW_COLUMNS]
    res.record["unlabelled"] = ""
    res.record["slowing_lag_steps"] = slowing_lag(tr.phase.to_numpy(), phase)
    return res.record, rows


def slowing_lag(decided, labelled) -> int | None:
    """Steps from the labels' first step of slowing down (phase 2) to the robot's (positive: the
    robot saw it late); None where the labels have none. A robot that never slowed down is late by
    the rest of the pour."""
    lab = np.flatnonzero(np.asarray(labelled) >= 2)
    if not len(lab):
        return None
    own = np.flatnonzero(np.asarray(decided) >= 2)
    return int((own[0] if len(own) else len(labelled)) - lab[0])


def collect(bundle_dir, trials: list[Trial], out_dir, slow_down_fill: float, n_states: int, keep_stride: int,
            keep_above: float, flow_threshold: float = 0.5, physics=None, resolution=None, workers: int = 2,
            progress: bool = True) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Run the rollouts with the bundle's method and write the kept frames and their labels under
    ``out_dir`` (see the module's doc)."""
    extra = {"slow_down_fill": float(slow_down_fill), "n_states": int(n_states), "keep_stride": int(keep_stride),
             "keep_above": float(keep_above), "flow_threshold": float(flow_threshold)}
    return collect_with(_collect_one, extra, bundle_dir, trials, out_dir, physics, resolution, workers, progress)


def summarise_rollouts(records: pd.DataFrame, index: pd.DataFrame, n_states: int) -> dict:
    """What the round collected: its rollouts' success, the frames kept, how late the robot slowed
    down against the labels (steps, median and mean over the rollouts that slowed down), and how often
    its decided phase and state agreed with the labels on the kept frames."""
    lag = pd.to_numeric(records.get("slowing_lag_steps"), errors="coerce").dropna()
    return {"rollouts": online.rate(records), "unlabelled": int((records.unlabelled != "").sum()),
            "frames": int(len(index)), "frames_slowing_down": int((index.phase == 2).sum()),
            "slowing_lag_steps": {"median": float(lag.median()) if len(lag) else None,
                                  "mean": float(lag.mean()) if len(lag) else None, "rollouts": int(len(lag))},
            "robot_agrees": {"phase": float((index.robot_phase == index.phase).mean()),
                             "state": float((index.robot_state == index.state).mean()),
                             "state_N_frames_labelled": int((index.state == int(n_states)).sum()),
                             "state_N_frames_decided": int((index.robot_state == int(n_states)).sum())}}


def plan(cfg, method: str = "ehil") -> list[Trial]:
    """The round's rollouts (``laboratory.hierarchy_dagger.rollouts``): the learner's pours on the
    training scenes, with world seeds of their own."""
    r = cfg.laboratory.hierarchy_dagger.rollouts
    return plan_rollouts(r.scenes, int(r.trials_per_scene), int(cfg.seed), int(r.seed_offset), method, 1,
                         ["empty"], int(cfg.data.label.n_states))


PAIRED_KEY = ["suite", "case", "scene", "seed"]


def plan_groups(cfg, draws, suites, methods) -> dict[str, list]:
    """The laboratory's trials by group, each method on the same trials: ``"<draw> draw"`` for each
    of ``draws`` (the design draw on rule_ablation's scenes and pours, where a design is decided;
    the report draw as ``evaluate.drawn`` sets it), then each of ``suites`` as ``evaluate`` sets it."""
    n, ev = int(cfg.data.label.n_states), cfg.evaluate
    design = {"scenes": ev.rule_ablation.scenes, "trials_per_scene": ev.rule_ablation.trials_per_scene}
    plans = {f"{d} draw": online.plan_trials(OmegaConf.merge(ev, {"drawn": {"draw": str(d), **(
        {} if str(d) == "report" else design)}}), n, suites=("drawn",), methods=list(methods)) for d in draws}
    for suite in suites:
        plans[str(suite)] = online.plan_trials(ev, n, suites=(str(suite),), methods=list(methods))
    return plans


def paired_on(records: pd.DataFrame, reference: pd.DataFrame, method: str) -> dict:
    """The success of ``records`` against ``method``'s in ``reference`` on the same trials (suite,
    case, scene, world seed): the reference's rate and the paired gain (records minus reference)
    with its 95 % interval."""
    mine = records.set_index(PAIRED_KEY).sort_index()
    theirs = reference[reference.method == method].set_index(PAIRED_KEY).sort_index().reindex(mine.index)
    if theirs.success.isna().any():
        missing = mine.index[theirs.success.isna().to_numpy()][0]
        raise ValueError(f"{method} did not run the trial {dict(zip(PAIRED_KEY, missing))}: no pair to compare")
    d = paired_difference(mine.success.to_numpy(), theirs.success.astype(bool).to_numpy())
    return {**online.rate(theirs.reset_index()),
            "gain": {"gain": d["drop"], "ci95": d["ci95"], "trials": d["trials"],
                     "only_with_dagger": d["only_with"], "only_without": d["only_without"]}}


def test_accuracy(models_dir, dataset, labels: pd.DataFrame) -> dict:
    """F1's and F2's per-frame accuracy on the label stage's test split (demonstrations no network
    trained on): Table III's figures, from the paper's EHIL's own offline predictions."""
    from ehil.data.ingest import load_frames
    from ehil.policy.methods import get_method

    ehil = get_method("ehil")
    test = labels[labels.split == "test"]
    pred = ehil.predict_offline(ehil.load_networks(models_dir), {"frame": load_frames(dataset)}, test["sample"].to_numpy())
    return {kind: float((pred[f"{kind}_pred"] == test[kind].to_numpy()).mean()) for kind in ("phase", "state")}


def aggregate(cfg, models_dir, labels_dir, progress: bool = True) -> tuple[pd.DataFrame, pd.DataFrame, dict]:
    """The round: a bundle of the paper's EHIL exported from ``models_dir`` by the `export` stage's
    code (with the tuned lambda), its rollouts (``plan``), the kept frames written to
    ``<out_dir>/rollouts``. Returns records, index and summary."""
    from pathlib import Path

    from ehil.config import to_dict
    from ehil.policy.methods import read_demonstrators
    from ehil.sim.world import PhysicsConfig

    node = cfg.laboratory.hierarchy_dagger
    r = node.rollouts
    n = int(cfg.data.label.n_states)
    demonstrators = read_demonstrators(labels_dir)
    with online.exported_bundle(cfg, models_dir, labels_dir, ("ehil",), demonstrators_required=True) as tmp:
        records, index = collect(tmp, plan(cfg), Path(node.out_dir) / "rollouts", demonstrators["retreat_fill"], n,
                                 int(r.keep_stride), float(r.keep_above), float(cfg.data.label.flow_threshold_ml_s),
                                 PhysicsConfig(**to_dict(cfg.world.physics)), cfg.world.resolution,
                                 int(cfg.evaluate.workers), progress)
    return records, index, {"slow_down_fill": float(demonstrators["retreat_fill"]), **summarise_rollouts(records, index, n)}


def plot_rates(table: pd.DataFrame, out,
               title: str = "DAgger of the robot's frames for F1/F2: the paper's EHIL, no added rule"):
    """Success per suite of each of ``table``'s methods (here the paper's EHIL, it with F1/F2
    aggregated, and the shipped method), with their 95 % intervals (one group of bars per suite)."""
    from ehil.plotting import pyplot, save_figure

    plt = pyplot()
    suites = list(dict.fromkeys(table.suite))
    methods = list(dict.fromkeys(table.method))
    fig, ax = plt.subplots(figsize=(2.2 + 1.6 * len(suites), 3.2))
    width = 0.8 / max(1, len(methods))
    for j, m in enumerate(methods):
        rows = table[table.method == m].set_index("suite").reindex(suites)
        x = np.arange(len(suites)) + (j - (len(methods) - 1) / 2) * width
        err = np.vstack([rows.rate - rows.ci95_low, rows.ci95_high - rows.rate])
        ax.bar(x, rows.rate, width, yerr=err, capsize=3, label=m, color=online.METHOD_COLORS.get(m, "#8c6bb1"))
    ax.set_xticks(np.arange(len(suites)), [f"{s}\n(n={int(table[table.suite == s].trials.iloc[0])})" for s in suites])
    ax.set_ylim(0, 1)
    ax.set_ylabel("success rate (95 % interval)")
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title(title, fontsize=8)
    fig.tight_layout()
    return save_figure(fig, out)
