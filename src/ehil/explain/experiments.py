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

from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import torch

from ehil.data.ingest import ingest, load_frames
from ehil.data.label import label_dataset
from ehil.deploy.runtime import Runtime
from ehil.explain.gradcam import explain_frames
from ehil.explain.prediction import predict_success
from ehil.models import io
from ehil.models.inference import predict
from ehil.plotting import pyplot, save_figure
from ehil.rollout.trial import Trial, run_trial
from ehil.sim.record import DemoSpec, record_demonstration
from ehil.sim.scenes import get_scene
from ehil.sim.world import Addition, Perturbations, PouringWorld, ResetOptions
from ehil.vocabulary import FPS, PHASE_NAMES, model_path


def record_task_demonstrations(tasks, repeats: int, seed: int, out_dir: Path, world_resolution, ingest_resolution,
                               physics, n_states: int, operators: int = 3, pipeline_seed: int = 0):
    """Record, ingest and label one demonstration per task and repeat (the rig's path for new data)."""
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
    scenes = sorted({int(t["scene"]) for t in tasks})
    label_dataset(out_dir / "dataset", out_dir / "labelled", n_states, scenes, test_fraction=0.0)
    return pd.DataFrame(rows)


def prediction_experiment(cfg, models_dir: Path, bundle_dir: Path, out_dir: Path, physics) -> tuple[dict, pd.DataFrame]:


    ex = cfg.explain
    n = int(cfg.data.label.n_states)
    tasks = [dict(t) for t in ex.prediction.tasks]
    demos = record_task_demonstrations(tasks, int(ex.prediction.repeats), int(ex.prediction.seed), out_dir,
                                       cfg.world.resolution, cfg.data.ingest.resolution, physics, n,
                                       pipeline_seed=int(cfg.seed))
    labels = pd.read_parquet(out_dir / "labelled" / "labels.parquet")
    frames = load_frames(out_dir / "dataset")
    phase_net, _ = io.load(model_path(models_dir, "phase"))
    state_net, _ = io.load(model_path(models_dir, "state"))
    runtime = Runtime.load(bundle_dir)
    rows, graphs = [], {}
    for d in demos.itertuples():
        ep = labels[labels.episode_id == d.episode_id].sort_values("frame")
        task = tasks[d.task]
        row = {"episode_id": d.episode_id, "scene": d.scene, "repeat": d.repeat, "perturbations": d.perturbations,
               "initial_fill_ml": d.initial_fill_ml, "demo_success": d.success}
        if ep.empty:  # the label stage could not label it (e.g. the operator never poured)
            rows.append({**row, "predicted_success": False, "criteria": "unlabelled", "n_violations": 0})
        else:
            samples = ep["sample"].to_numpy()
            p_phase = torch.softmax(torch.from_numpy(predict(phase_net, frames, samples)), 1).numpy()
            p_state = torch.softmax(torch.from_numpy(predict(state_net, frames, samples)), 1).numpy()
            verdict = predict_success(p_phase.argmax(1), p_state.argmax(1), n, int(ex.max_jump), int(ex.min_run))
            row.update(predicted_success=verdict["predicted_success"], criteria=" ".join(map(str, verdict["criteria"])),
                       n_violations=verdict["n_violations"],
                       first_violation=verdict["violations"][0]["detail"] if verdict["violations"] else "",
                       state_accuracy=float((p_state.argmax(1) == ep.state.to_numpy()).mean()),
                       phase_accuracy=float((p_phase.argmax(1) == ep.phase.to_numpy()).mean()))
            graphs[d.episode_id] = (ep, p_phase, p_state, verdict)
        trial = Trial("prediction", d.episode_id, int(d.scene), int(ex.prediction.seed) + 7919 * (d.repeat + 1)
                      + int(d.scene), "ehil", initial_fill_ml=float(d.initial_fill_ml),
                      perturbations=tuple(task.get("perturbations", [])))
        res = run_trial(runtime, trial, physics, tuple(cfg.world.resolution))
        row.update(actual_success=res.record["success"], actual_failure=res.record["failure_causes"],
                   actual_fill=res.record["fill_fraction"])
        row["correct"] = bool(row["predicted_success"] == row["actual_success"])
        rows.append(row)
    table = pd.DataFrame(rows)
    plot_prediction_sheet(graphs, table, n, out_dir / "prediction_sheet.png")
    k, total = int(table.correct.sum()), len(table)
    tp = int(((~table.predicted_success) & (~table.actual_success)).sum())
    summary = {"correct": k, "predictions": total, "accuracy": k / total if total else float("nan"),
               "predicted_failures": int((~table.predicted_success).sum()),
               "actual_failures": int((~table.actual_success).sum()), "failures_foreseen": tp}
    return summary, table


def plot_prediction_sheet(graphs: dict, table: pd.DataFrame, n_states: int, out: Path) -> Path:
    """Per task: the labels, F2's per-frame state and F1's phase (as the paper's Fig. 12), with
    the prediction and what happened closed loop."""
    plt = pyplot()

    ids = list(graphs)
    cols = 2
    rows = max(1, (len(ids) + 1) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(12, 2.2 * rows), squeeze=False)
    for ax, eid in zip(axes.ravel(), ids):
        ep, p_phase, p_state, verdict = graphs[eid]
        r = table[table.episode_id == eid].iloc[0]
        t = ep.t.to_numpy()
        ax.step(t, ep.state, where="post", color="red", lw=1.5, label="label s")
        ax.plot(t, p_state.argmax(1), ".", ms=2, color="black", label="F2 s")
        ax.step(t, ep.phase, where="post", color="salmon", lw=1, ls="--", label="label c")
        ax.plot(t, p_phase.argmax(1), ".", ms=1.5, color="grey", label="F1 c")
        pred = "success" if r.predicted_success else f"failure (criteria {r.criteria})"
        actual = "success" if r.actual_success else f"failure ({r.actual_failure})"
        ok = "right" if r.correct else "WRONG"
        ax.set_title(f"scene {r.scene} {r.perturbations}: predicted {pred}; closed loop {actual}: {ok}", fontsize=7,
                     color="black" if r.correct else "red")
        ax.set_ylim(-0.5, n_states + 1.5)
        ax.tick_params(labelsize=6)
    for ax in axes.ravel()[len(ids):]:
        ax.axis("off")
    axes[0, 0].legend(fontsize=6, ncol=4)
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
    for case in ex.cases:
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
