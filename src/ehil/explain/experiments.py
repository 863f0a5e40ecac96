"""The paper's explainability experiments in the pouring world.

``prediction_experiment`` (fourth experiment): for each new task, a teleoperated
demonstration is recorded and goes through the same ingest and labelling as any recording;
F1/F2 run over it and the three criteria predict success or failure; then EHIL runs the task
closed loop and the prediction is scored against what happened.

``perturbation_experiment`` (fifth experiment): one closed-loop pour is replayed with the
same commands in a world with a disturbance in view (stirring stick with milk, a hand, a
plate, a large occluding container); the physics is the same, only the picture differs, so
every decision that changes is the disturbance's doing. Grad-CAM frames show where F1 and F2
looked.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import torch
from tqdm import tqdm

from ehil.data.ingest import check_aligned, ingest, load_frames
from ehil.data.label import fill_fractions, label_dataset
from ehil.deploy.runtime import Runtime
from ehil.explain.gradcam import explain_frames
from ehil.explain.prediction import (
    CRITERIA,
    DEMONSTRATION_CRITERIA,
    PAPER_CRITERIA,
    Violation,
    failure_criteria,
    first_held,
    goal_offset,
    goal_tolerance,
    goal_violation,
    precision_recall,
    rehearsal_predicts_success,
    score,
)
from ehil.evaluation.online import run_trials
from ehil.models import io
from ehil.models.inference import predict
from ehil.plotting import pyplot, save_figure
from ehil.rollout.trial import Trial, run_trial
from ehil.sim.record import DemoSpec, record_demonstration
from ehil.sim.scenes import get_scene
from ehil.sim.world import Addition, Perturbations, PouringWorld, ResetOptions
from ehil.vocabulary import FPS, PHASE_NAMES, model_path
from ehil.vocabulary.scenes import bands as bands_text
from ehil.vocabulary.scenes import draws


def record_task_demonstrations(tasks, repeats: int, seed: int, out_dir: Path, world_resolution, ingest_resolution,
                               physics, n_states: int, operators: int = 3, pipeline_seed: int = 0, views=None):
    """Record, ingest and label one demonstration per task and repeat (the rig's path for new data).
    ``views`` (name -> its ``data.<name>_view`` config) are ingested too, to ``dataset_<name>_view``."""
    episodes = out_dir / "episodes"
    rows = []
    for r in range(int(repeats)):
        for i, task in enumerate(tasks):
            scene = int(task["scene"])
            cap = get_scene(scene).container.capacity * 1e6
            op = (scene + r) % operators  # the pipeline's own operators demonstrate the new tasks
            options = ResetOptions(initial_fill_ml=float(task.get("initial_fill_fraction", 0.0)) * cap,
                                   perturbations=Perturbations.from_names(task.get("perturbations", [])))
            spec = DemoSpec(f"task{i:02d}_scene{scene:02d}_r{r}", scene, seed + 100 * scene + r, f"operator{op}",
                            int(np.random.SeedSequence([pipeline_seed, 1000 + op]).generate_state(1)[0]), options)
            rec = record_demonstration(spec, episodes, tuple(world_resolution), physics)
            rows.append({**rec, "task": i, "repeat": r, "initial_fill_ml": options.initial_fill_ml,
                         "perturbations": " ".join(options.perturbations.names())})
    ingest(episodes, out_dir / "dataset", tuple(ingest_resolution), workers=1, progress=False)
    for name, view in (views or {}).items():
        ingest(episodes, out_dir / f"dataset_{name}_view", tuple(view.resolution), workers=1, progress=False,
               box=tuple(view.box))
        check_aligned(out_dir / "dataset", out_dir / f"dataset_{name}_view")
    scenes = sorted({int(t["scene"]) for t in tasks})
    label_dataset(out_dir / "dataset", out_dir / "labelled", n_states, scenes, test_fraction=0.0)
    return pd.DataFrame(rows)


@dataclass(frozen=True)
class GoalReading:
    """What a method stops on (criterion 4): its reading ``column`` (evaluate_offline's prediction
    column) reaches ``goal`` for ``frames`` frames running, against the label ``truth`` reaching it."""

    what: str
    column: str
    truth: str
    goal: float
    frames: int
    network: str  # the network that reads it
    view: str | None = None  # the view it reads (None: the whole frame)


def goal_reading(method, manifest: dict, n_states: int, min_run: int) -> GoalReading:
    """The paper's EHIL stops on F2's state N (Algorithm 2's slowing down); a method with a fill
    network stops once it reads the fill the demonstrators slowed down at (the manifest's
    ``demonstrators.retreat_fill``) for its fill stop's ``frames`` (one, without a fill stop)."""
    fill = getattr(method, "fill_network", None)
    if fill:
        at = float(manifest["demonstrators"]["retreat_fill"])
        frames = next((r.frames for r in method.rules if r.name == "fill_stop"), 1)
        return GoalReading(f"{fill} reads {at:.3f} full", f"{fill}_pred", "fill", at, int(frames), fill,
                           method.views[fill])
    return GoalReading("F2 reaches N", "state_pred", "state", float(n_states), int(min_run), "state")


def goal_tolerance_from_offline(predictions: Path, reading: GoalReading, quantile: float) -> tuple[float, int]:
    """Criterion 4's tolerance from evaluate_offline's per-frame predictions on its test split
    (demonstrations no network trained on): the ``quantile`` of |the goal offset| there, and how
    many held-out demonstrations reached the goal."""
    cols = ["episode_id", "frame", "split", reading.column, reading.truth]
    try:
        df = pd.read_parquet(predictions, columns=cols)
    except (KeyError, ValueError) as e:  # pyarrow names a missing column in its message
        raise ValueError(f"{predictions}: criterion 4 needs the columns {cols} ({reading.what}): {e}") from e
    test = df[df.split == "test"].sort_values(["episode_id", "frame"])
    if test.empty:
        raise ValueError(f"{predictions}: no rows with split 'test'; criterion 4 needs demonstrations held out from training")
    offsets = [goal_offset(ep[reading.column].to_numpy() >= reading.goal, ep[reading.truth].to_numpy() >= reading.goal,
                           reading.frames) for _, ep in test.groupby("episode_id", sort=False)]
    return goal_tolerance(offsets, quantile), sum(o is not None for o in offsets)


def _fired(violations, criteria) -> list[int]:
    return sorted({v.criterion for v in violations if v.criterion in criteria})


TASK_SOURCES = ("listed", "drawn")  # explain.prediction.tasks, and the tasks of explain.prediction.drawn's draw


def drawn_tasks(d) -> list[dict]:
    """The tasks of ``explain.prediction.drawn``: one empty-target pour into each of the first
    ``scenes`` scenes of the draw (ehil/vocabulary/scenes.yaml's band), none where it is null."""
    if d is None:
        return []
    bands = draws()
    if str(d.draw) not in bands:
        raise ValueError(f"explain.prediction.drawn.draw: {d.draw!r}; the draws are {bands_text()} "
                         f"(ehil/vocabulary/scenes.yaml)")
    band, n = bands[str(d.draw)], int(d.scenes)
    if not 0 < n <= len(band):
        raise ValueError(f"explain.prediction.drawn.scenes: {n}; 1-{len(band)} (the {d.draw} draw's band)")
    return [{"scene": int(s)} for s in band[:n]]


def prediction_experiment(cfg, models_dir: Path, bundle_dir: Path, out_dir: Path, physics,
                          offline_predictions: Path, workers: int = 1) -> tuple[dict, pd.DataFrame]:
    """Per task and method: the criteria's verdicts (the paper's 1-3 and 4 on the demonstration,
    5 from rehearsal pours), the scored closed-loop pour, and whether each prediction was right.
    Each method in ``explain.prediction.methods`` is predicted and scored on the same pours; the
    tasks are those listed (``tasks``) and those of a draw of scenes (``drawn``), scored in all and
    per source. The pours run on ``workers`` processes."""
    ex = cfg.explain
    pr = ex.prediction
    n = int(cfg.data.label.n_states)
    min_run = int(ex.min_run)
    tasks = [{**dict(t), "source": "listed"} for t in pr.tasks] + [
        {**t, "source": "drawn"} for t in drawn_tasks(pr.get("drawn"))]
    methods = [str(m) for m in pr.methods]
    rehearsals = int(pr.rehearsals)
    runtimes = {}
    for m in methods:
        try:
            runtimes[m] = Runtime.load(bundle_dir, method=m)
        except ValueError as e:
            raise ValueError(f"explain.prediction.methods: {m!r} cannot run from {bundle_dir}: {e}") from e
    readings = {m: goal_reading(rt.method, rt.bundle.manifest, n, min_run) for m, rt in runtimes.items()}
    tolerances = {m: goal_tolerance_from_offline(offline_predictions, r, float(pr.goal_quantile))
                  for m, r in readings.items()}
    views = {r.view: cfg.data[f"{r.view}_view"] for r in readings.values() if r.view}
    demos = record_task_demonstrations(tasks, int(pr.repeats), int(pr.seed), out_dir, cfg.world.resolution,
                                       cfg.data.ingest.resolution, physics, n, pipeline_seed=int(cfg.seed), views=views)
    labels = pd.read_parquet(out_dir / "labelled" / "labels.parquet")
    frames = {None: load_frames(out_dir / "dataset"), **{v: load_frames(out_dir / f"dataset_{v}_view") for v in views}}
    fill = fill_fractions(out_dir / "dataset") if any(r.truth == "fill" for r in readings.values()) else None
    phase_net, _ = io.load(model_path(models_dir, "phase"))
    state_net, _ = io.load(model_path(models_dir, "state"))
    fill_nets = {r.network: io.load(model_path(models_dir, r.network))[0] for r in readings.values() if r.truth == "fill"}
    pending, graphs, trials = [], {}, []
    for d in tqdm(list(demos.itertuples()), desc="failure prediction: the demonstrations read", unit="demonstration"):
        ep = labels[labels.episode_id == d.episode_id].sort_values("frame")
        task = tasks[d.task]
        cap = get_scene(int(d.scene)).container.capacity * 1e6
        demo = {"episode_id": d.episode_id, "scene": d.scene, "source": task["source"], "repeat": d.repeat,
                "perturbations": d.perturbations, "initial_fill_ml": d.initial_fill_ml, "demo_success": d.success}
        if ep.empty:  # the label stage could not label it (e.g. the operator never poured): nothing to read
            violations = [Violation(0, -1, "the demonstration could not be labelled")]
            read = {}
        else:
            samples = ep["sample"].to_numpy()
            p_phase = torch.softmax(torch.from_numpy(predict(phase_net, frames[None], samples)), 1).numpy()
            p_state = torch.softmax(torch.from_numpy(predict(state_net, frames[None], samples)), 1).numpy()
            violations = failure_criteria(p_phase.argmax(1), p_state.argmax(1), n, int(ex.max_jump), min_run)
            read = {"state": (p_state.argmax(1), ep.state.to_numpy())}
            for name, net in fill_nets.items():
                view = next(r.view for r in readings.values() if r.network == name)
                read[name] = (predict(net, frames[view], samples).ravel(), fill.reindex(samples).to_numpy())
            demo.update(state_accuracy=float((p_state.argmax(1) == ep.state.to_numpy()).mean()),
                        phase_accuracy=float((p_phase.argmax(1) == ep.phase.to_numpy()).mean()))
            if task["source"] == "listed":  # the sheet draws the listed tasks (the paper's Fig. 12)
                graphs[d.episode_id] = (ep, p_phase, p_state)
        scenario = {"initial_fill_ml": float(d.initial_fill_ml), "perturbations": tuple(task.get("perturbations", []))}
        for m in methods:
            reading, (tolerance, _) = readings[m], tolerances[m]
            offset, mine = None, list(violations)
            if reading.network in read:  # criterion 4 on what this method stops on
                value, truth = read[reading.network]
                offset = goal_offset(value >= reading.goal, truth >= reading.goal, reading.frames)
                off = goal_violation(offset, tolerance, first_held(truth >= reading.goal), reading.what)
                mine = sorted(mine + ([off] if off else []), key=lambda v: (v.step, v.criterion))
            # Criterion 5: rehearsal pours of the task (other seeds than the scored pour after them).
            trials += [Trial("rehearsal", f"{d.episode_id}_r{r}", int(d.scene),
                             int(pr.rehearsal_seed) + 7919 * r + int(d.scene), m, **scenario) for r in range(rehearsals)]
            trials.append(Trial("prediction", d.episode_id, int(d.scene),
                                int(pr.seed) + 7919 * (d.repeat + 1) + int(d.scene), m, **scenario))
            pending.append((demo, m, reading, tolerance, offset, mine, cap))
    records, _ = run_trials(bundle_dir, trials, physics, tuple(cfg.world.resolution), workers=workers,
                            progress=True)
    per_task = rehearsals + 1
    rows = []
    for i, (demo, m, reading, tolerance, offset, mine, cap) in enumerate(pending):
        pours = records.iloc[i * per_task:(i + 1) * per_task]
        wins = int(pours.success.iloc[:rehearsals].sum())
        res = pours.iloc[rehearsals]
        fired = _fired(mine, DEMONSTRATION_CRITERIA) + ([] if rehearsal_predicts_success(wins, rehearsals) else [5])
        row = {**demo, "method": m, "goal_reading": reading.what, "goal_offset_frames": offset,
               "goal_tolerance_frames": tolerance, "first_violation": mine[0].detail if mine else "",
               "rehearsal_successes": wins, "rehearsals": rehearsals, "criteria": " ".join(map(str, fired)),
               "predicted_success_paper": not set(fired) & set(PAPER_CRITERIA),
               "predicted_success_demonstration": not set(fired) & set(DEMONSTRATION_CRITERIA),
               "predicted_success": not fired,
               "actual_success": bool(res.success), "actual_failure": res.failure_causes,
               "actual_fill": res.fill_fraction, "capacity_ml": cap}
        row["correct_paper"] = bool(row["predicted_success_paper"] == row["actual_success"])
        row["correct"] = bool(row["predicted_success"] == row["actual_success"])
        rows.append(row)
    table = pd.DataFrame(rows)
    plot_prediction_sheet(graphs, table, n, out_dir / "prediction_sheet.png")
    summary = {"methods": {m: prediction_scores(table[table.method == m]) for m in methods},
               "by_source": {src: {m: prediction_scores(g[g.method == m]) for m in methods}
                             for src, g in table.groupby("source", sort=False)},
               "criteria": {str(c): text for c, text in CRITERIA.items()},
               "criterion_4": {m: {"reading": readings[m].what, "tolerance_frames": tol, "quantile": float(pr.goal_quantile),
                                   "held_out_demonstrations": held_out} for m, (tol, held_out) in tolerances.items()},
               "criterion_5": {"rehearsals": rehearsals}}
    if "drawn" in summary["by_source"]:
        plot_criteria(summary["by_source"]["drawn"], out_dir / "criteria_drawn.png",
                      f"failure prediction on {int(pr.drawn.scenes)} tasks of the {pr.drawn.draw} draw")
    return summary, table


def prediction_scores(table: pd.DataFrame) -> dict:
    """One method's predictions scored: with every criterion (the headline), with the paper's three,
    with the demonstration's four; and per criterion, the tasks it flagged, how many of them failed,
    the failures it alone foresaw, and its precision (flagged tasks that failed) and recall
    (failures it flagged), each with its 95 % interval."""
    actual = table.actual_success.to_numpy(bool)
    fired = [set(map(int, str(c).split())) if isinstance(c, str) and c else set() for c in table.criteria]
    by = {}
    for c in CRITERIA:
        flagged = np.array([c in f for f in fired], bool)
        alone = np.array([f == {c} for f in fired], bool)
        by[str(c)] = {"flagged": int(flagged.sum()), "flagged_and_failed": int((flagged & ~actual).sum()),
                      "failures_only_it_foresaw": int((alone & ~actual).sum()),
                      **precision_recall(~flagged, actual)}
    return {**score(table.predicted_success.to_numpy(bool), actual),
            "paper_criteria": score(table.predicted_success_paper.to_numpy(bool), actual),
            "demonstration_criteria": score(table.predicted_success_demonstration.to_numpy(bool), actual),
            "by_criterion": by}


def plot_criteria(scores: dict, out: Path, title: str) -> Path:
    """Per criterion and method: precision and recall of its failure predictions, with 95 %
    intervals (a criterion that flagged nothing has no precision: no bar)."""
    plt = pyplot()
    methods = list(scores)
    crits = [c for c in map(str, CRITERIA) if c != "0"] + ["all"]
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.2), sharey=True)
    width = 0.8 / len(methods)
    for ax, key in zip(axes, ("precision", "recall")):
        for j, m in enumerate(methods):
            s = scores[m]
            vals = [s["by_criterion"][c] if c != "all" else s for c in crits]
            x = np.arange(len(crits)) + (j - (len(methods) - 1) / 2) * width
            y = np.array([np.nan if v[key] is None else v[key] for v in vals], float)
            lo = np.array([np.nan if v[key] is None else v[key] - v[f"{key}_ci95"][0] for v in vals], float)
            hi = np.array([np.nan if v[key] is None else v[f"{key}_ci95"][1] - v[key] for v in vals], float)
            ax.bar(x, np.nan_to_num(y), width, yerr=np.vstack([np.nan_to_num(lo), np.nan_to_num(hi)]), capsize=2,
                   label=m)
        ax.set_xticks(np.arange(len(crits)), [f"criterion {c}" if c != "all" else "every criterion" for c in crits],
                      fontsize=7)
        ax.set_ylim(0, 1.05)
        ax.set_title(f"{key} (95 % interval)", fontsize=8)
    axes[0].legend(fontsize=7)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return save_figure(fig, out)


def plot_prediction_sheet(graphs: dict, table: pd.DataFrame, n_states: int, out: Path) -> Path:
    """Per task: the labels, F2's per-frame state and F1's phase (as the paper's Fig. 12), and per
    method the criteria that fired, the prediction and what happened closed loop."""
    plt = pyplot()

    ids = list(graphs)
    cols = 2
    rows = max(1, (len(ids) + 1) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(12, 2.5 * rows), squeeze=False)
    for ax, eid in zip(axes.ravel(), ids):
        ep, p_phase, p_state = graphs[eid]
        t = ep.t.to_numpy()
        ax.step(t, ep.state, where="post", color="red", lw=1.5, label="label s")
        ax.plot(t, p_state.argmax(1), ".", ms=2, color="black", label="F2 s")
        ax.step(t, ep.phase, where="post", color="salmon", lw=1, ls="--", label="label c")
        ax.plot(t, p_phase.argmax(1), ".", ms=1.5, color="grey", label="F1 c")
        lines, wrong = [], False
        for r in table[table.episode_id == eid].itertuples():
            pred = "success" if r.predicted_success else f"failure ({r.criteria})"
            actual = "success" if r.actual_success else f"failure ({r.actual_failure})"
            lines.append(f"{r.method}: predicted {pred}, closed loop {actual}" + ("" if r.correct else ": WRONG"))
            wrong |= not r.correct
        first = table[table.episode_id == eid].iloc[0]
        ax.set_title(f"scene {first.scene} {first.perturbations or ''}\n" + "\n".join(lines), fontsize=6,
                     color="red" if wrong else "black")
        ax.set_ylim(-0.5, n_states + 1.5)
        ax.tick_params(labelsize=6)
    for ax in axes.ravel()[len(ids):]:
        ax.axis("off")
    axes[0, 0].legend(fontsize=6, ncol=4)
    fig.tight_layout()
    return save_figure(fig, out)


def perturbation_experiment(cfg, models_dir: Path, bundle_dir: Path, out_dir: Path, physics) -> tuple[dict, pd.DataFrame]:


    ex = cfg.explain.perturbations
    n = int(cfg.data.label.n_states)
    res_world = tuple(cfg.world.resolution)
    runtime = Runtime.load(bundle_dir)
    base_trial = Trial("perturbation", "none", int(ex.scene), int(ex.seed), "ehil")
    base = run_trial(runtime, base_trial, physics, res_world)
    commands = np.r_[base.trace.theta.to_numpy()]
    cap = get_scene(int(ex.scene)).container.capacity * 1e6
    phase_net, _ = io.load(model_path(models_dir, "phase"))
    state_net, _ = io.load(model_path(models_dir, "state"))
    prep = runtime.prep
    rows, summary = [], {}
    for case in tqdm(list(ex.cases), desc="perturbations", unit="case"):
        names = ["stirring_stick"] if case == "stirring_stick_milk" else [str(case)]
        additions = (Addition(0.0, 0.1 * cap, "milk", 1.0, 0.3 * cap),) if case == "stirring_stick_milk" else ()
        # Replay: the same commands, the same seed, the disturbance in view.
        world = PouringWorld(physics, res_world)
        opts = replace(base_trial.options(), perturbations=Perturbations.from_names(names), additions=additions)
        obs = world.reset(base_trial.scene, base_trial.seed, opts)
        ctl_rt = Runtime(runtime.bundle)
        ctl_rt.reset()
        decisions, frames = [], []
        for theta in commands:
            d = ctl_rt.step(obs.frame)
            decisions.append((d.phase, d.state, int(np.argmax(d.phase_probs)), int(np.argmax(d.state_probs))))
            frames.append(obs.frame)
            obs = world.step((theta - world.theta) / world.dt)
        dec = np.array(decisions)
        ref = np.array([(r.phase, r.state, int(np.argmax([getattr(r, f"p_phase_{i}") for i in range(4)])),
                         int(np.argmax([getattr(r, f"p_state_{i}") for i in range(n + 2)])))
                        for r in base.trace.itertuples()])
        changed = dec != ref
        closed = run_trial(runtime, Trial("perturbation", str(case), base_trial.scene, base_trial.seed, "ehil",
                                          additions=additions, perturbations=tuple(names)), physics, res_world)
        row = {"case": str(case), "steps": len(dec),
               "phase_changed_frac": float(changed[:, 0].mean()), "state_changed_frac": float(changed[:, 1].mean()),
               "raw_phase_changed_frac": float(changed[:, 2].mean()), "raw_state_changed_frac": float(changed[:, 3].mean()),
               "first_change_t": float((np.argmax(changed[:, :2].any(1)) + 1) / FPS) if changed[:, :2].any() else None,
               "graph_visited": " ".join(map(str, dict.fromkeys(int(s) for s in dec[:, 1]))),
               "closed_loop_success": closed.record["success"], "closed_loop_failure": closed.record["failure_causes"]}
        rows.append(row)
        # Grad-CAM on frames where the raw decision changed (else spread over the pour), resized as the
        # bundle's preprocessing does.
        idx = np.flatnonzero(changed[:, 2:].any(1))
        if len(idx) < int(ex.frames):
            idx = np.linspace(len(frames) * 0.2, len(frames) * 0.8, int(ex.frames)).astype(int)
        else:
            idx = idx[np.linspace(0, len(idx) - 1, int(ex.frames)).astype(int)]
        w, h = prep["resize"]
        rgb = [cv2.cvtColor(cv2.resize(frames[i], (w, h), interpolation=cv2.INTER_AREA), cv2.COLOR_BGR2RGB) for i in idx]
        explain_frames(phase_net, state_net, np.stack(rgb), [f"{case} t={(i + 1) / FPS:.2f}s" for i in idx],
                       out_dir / f"gradcam_{case}.png", list(cfg.explain.roi), PHASE_NAMES, n)
    table = pd.DataFrame(rows)
    summary = {r["case"]: {k: v for k, v in r.items() if k != "case"} for r in rows}
    summary["baseline"] = {"success": base.record["success"], "steps": len(base.trace),
                           "visited": base.record["states_visited"]}
    return summary, table
