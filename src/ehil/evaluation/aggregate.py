"""Data aggregation (DAgger, Ross et al. 2011) for the fill network: run the learner's own
controller in the world on the training scenes, keep the target's view of the states it visits,
each labelled with the target's true fill V / V_all (on a rig: the scale under the target, as the
demonstrations' ``gt_target_ml``), and train on them beside the demonstrations.

Why (issue 12): the demonstrators began to slow down at about 93 % full, so the demonstrations
show a target above that only under a thinning stream and a cup tilting back. The robot pours on
at full stream there until its stop fires: frames no demonstration holds, on which the fill
network was never trained. Aggregation puts exactly those frames, with their true fill, into the
training set. The label needs no expert: the scale reads the fill whoever pours.

    <out_dir>/frames.npy      uint8 (n, h, w, 3) RGB: the view as the runtime reads it (crop, resize)
    <out_dir>/index.parquet   one row per kept frame: sample, trial, scene, seed, frame, step, t,
                              phase, state, fill (the label) and fill_reading (what the network read)

The world's ground truth is read after each step for the label only; the controller that pours
reads the frames alone, as in every evaluation.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from ehil.evaluation import online
from ehil.rollout.trial import Trial, mid_state_ml, run_trial, topped_up
from ehil.sim.scenes import get_scene
from ehil.vocabulary import crop_view, on_stride
from ehil.vocabulary.scenes import draw_of, draws

SUITE = "aggregate"


# The rounds of aggregation: stage -> the fill network it aggregates for, whose config node
# train.<network> says the rollouts (and, from the second round on, the earlier rounds' folders).
ROUNDS = {"aggregate_fill": "fill_dagger", "aggregate_fill2": "fill_dagger2", "aggregate_fill3": "fill_dagger3",
          "aggregate_fill4": "fill_dagger4", "aggregate_fill5": "fill_dagger5"}


# What a rollout pours into (``train.<network>.rollouts.situations``): an empty target, as the
# demonstrations and the success suite; or one of Table IV's situations, as a deployment meets them.
SITUATIONS = ("empty", "initial", "drink", "ice")


def situated(trial: Trial, situation: str, n_states: int) -> Trial:
    """``trial`` in ``situation``, its states drawn from its world seed: ``initial``, a target in the
    middle of state 2..N-3 at the start (Situation A); ``drink`` or ``ice``, added once the target
    is in the middle of state k1 = 2..4 to lift it to k2 = k1 + 1 or k1 + 2 (Situation B, as
    evaluate_online's adaptability suite adds them)."""
    if situation not in SITUATIONS:
        raise ValueError(f"rollout situation {situation!r}: expected one of {list(SITUATIONS)}")
    if situation == "empty":
        return trial
    rng = np.random.default_rng(trial.seed)
    k = get_scene(trial.scene).container.capacity * 1e6 / int(n_states)
    case = f"{trial.case}_{situation}"
    if situation == "initial":
        return replace(trial, case=case, initial_fill_ml=mid_state_ml(int(rng.integers(2, int(n_states) - 2)), k))
    k1 = int(rng.integers(2, 5))
    k2 = k1 + int(rng.integers(1, 3))
    return replace(trial, case=case, additions=(topped_up(situation, k1, k2, k),))


def round_scenes(spec, decision_scenes: int, where: str) -> list[int]:
    """A round's scene ids from ``spec`` (``train.<network>.rollouts.scenes``, named ``where`` in an
    error): a list of scene ids, or drawn scenes ``{draw: design, first, count}``, the ids ``first``
    .. ``first + count - 1`` of the design draw. A round never pours the report draw (it is run only
    to report), nor the design trials' scenes (the design band's first ``decision_scenes``,
    ``evaluate.rule_ablation.scenes``): a design is decided on scenes it did not train on."""
    if hasattr(spec, "keys"):
        if set(spec.keys()) != {"draw", "first", "count"} or str(spec["draw"]) != "design":
            raise ValueError(f"{where}: {dict(spec)}; drawn scenes are {{draw: design, first: <id>, count: <n>}} "
                             f"(the report draw is run only to report)")
        first, n = int(spec["first"]), int(spec["count"])
        band = draws()["design"]
        if n < 1 or first not in band or first + n - 1 not in band:
            raise ValueError(f"{where}: scenes {first}-{first + n - 1} leave the design draw's band "
                             f"{band.start}-{band.stop - 1}")
        ids = list(range(first, first + n))
    else:
        ids = [int(s) for s in spec]
    band = draws()["design"]
    decided = range(band.start, band.start + int(decision_scenes))
    for s in ids:
        if draw_of(s) == "report":
            raise ValueError(f"{where}: scene {s} is the report draw's; it is run only to report")
        if s in decided:
            raise ValueError(f"{where}: scene {s} is a design trial's (the design draw's first {int(decision_scenes)}, "
                             f"{decided.start}-{decided.stop - 1}: evaluate.rule_ablation.scenes); a round pours "
                             f"scenes the design is not decided on")
    return ids


def plan_rollouts(scenes, trials_per_scene: int, seed: int, seed_offset: int, method: str,
                  round_number: int = 1, situations=("empty",), n_states: int = 8) -> list[Trial]:
    """The rollouts of one round: ``trials_per_scene`` pours per scene, each with its own world seed
    ``seed + 100 scene + seed_offset + i`` (the suites use offsets below 100, so no rollout shares
    a trial with an evaluation; each round has its own offset), the i-th in ``situations[i % len]``."""
    if int(seed_offset) < 100:
        raise ValueError(f"seed_offset {seed_offset}: offsets below 100 are the evaluation suites' world seeds")
    situations = list(situations) or ["empty"]
    return [situated(Trial(SUITE, f"round{int(round_number)}", int(s), int(seed) + 100 * int(s) + int(seed_offset) + i,
                           method), situations[i % len(situations)], n_states)
            for s in scenes for i in range(int(trials_per_scene))]


def kept_frames(fill: np.ndarray, keep_stride: int, keep_above: float) -> np.ndarray:
    """Which frames of a rollout (0, 1, ... as a recording's) are kept: every ``keep_stride``-th
    (neighbouring frames are nearly the same picture) and every one with the target at least
    ``keep_above`` full (where the stop is decided)."""
    return on_stride(np.arange(len(fill)), keep_stride) | (fill >= float(keep_above))


def _collect_one(args):
    """One rollout in a worker of ``online.run_trials``: its record, and the kept steps' rows with
    the view the fill network read (column ``view``, uint8 RGB)."""
    trial, _ = args
    w = online._WORKER
    rt = w["runtimes"][trial.method]
    x = w["extra"]
    res = run_trial(rt, trial, w["physics"], w["resolution"], keep_frames=True)
    tr = res.trace
    fill = (tr.true_target_ml / res.record["capacity_ml"]).to_numpy()
    keep = kept_frames(fill, x["keep_stride"], x["keep_above"])
    view = rt.views[x["view"]]
    width, height = view["resize"]
    crops = [cv2.cvtColor(cv2.resize(crop_view(f, view["box"]), (width, height), interpolation=cv2.INTER_AREA),
                          cv2.COLOR_BGR2RGB) for f, k in zip(res.frames, keep) if k]  # as ingest reads a view
    rows = tr.loc[keep, ["trial_id", "step", "t", "phase", "state", "fill_reading"]].assign(
        scene=trial.scene, seed=trial.seed, frame=np.flatnonzero(keep), fill=fill[keep])
    rows["view"] = crops
    return res.record, rows


def collect(bundle_dir, trials: list[Trial], out_dir, view: str, keep_stride: int, keep_above: float,
            physics=None, resolution=None, workers: int = 2, progress: bool = True) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Run the rollouts with the bundle's methods and write the kept views and their labels under
    ``out_dir`` (see the module's doc). Returns the rollouts' records and the index."""
    extra = {"view": view, "keep_stride": int(keep_stride), "keep_above": float(keep_above)}
    return collect_with(_collect_one, extra, bundle_dir, trials, out_dir, physics, resolution, workers, progress)


def collect_with(job, extra: dict, bundle_dir, trials: list[Trial], out_dir, physics=None, resolution=None,
                 workers: int = 2, progress: bool = True) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The rollouts, each by ``job`` in a worker (its kept rows with their pictures in column
    ``view``), written under ``out_dir`` as ``frames.npy`` and ``index.parquet``."""
    kwargs = {} if resolution is None else {"resolution": resolution}
    records, rows = online.run_trials(bundle_dir, trials, physics, workers=workers, progress=progress,
                                      job=job, worker_extra=extra, **kwargs)
    if not len(rows):
        raise ValueError(f"{out_dir}: the {len(trials)} rollouts kept no frame")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    frames = np.stack(rows.pop("view").to_list())
    np.save(out / "frames.npy", frames)
    rows.insert(0, "sample", np.arange(len(rows)))
    rows = rows.astype({"fill": np.float32, "fill_reading": np.float32})
    rows.to_parquet(out / "index.parquet", index=False)
    return records, rows


def summarise(records: pd.DataFrame, index: pd.DataFrame, top: float) -> dict:
    """What a round collected: its rollouts' success (in all and per situation), the frames kept,
    and how far the network's readings were from the labels on the frames at least ``top`` full
    (points of the capacity); with no such frame there is no reading to score, and the two figures
    are left out (not NaN: nothing to plot, nothing for `dvc metrics diff` to compare)."""
    hi = index[index.fill >= top]
    err = 100 * (hi.fill_reading - hi.fill)
    out = {"rollouts": online.rate(records), "frames": int(len(index)), "frames_above_top": int(len(hi)),
           "situations": {str(case): online.rate(g) for case, g in records.groupby("case")},
           "top_fill": float(top), "failures": online.failure_counts(records)}
    if len(hi):
        out.update(reading_bias_pts_above_top=float(err.mean()), reading_mae_pts_above_top=float(err.abs().mean()))
    return out


def aggregate_round(cfg, models_dir, labels_dir, network: str = "fill_dagger",
                    progress: bool = True) -> tuple[pd.DataFrame, pd.DataFrame, dict]:
    """One round (``train.<network>.rollouts``; its number: one more than its ``earlier_rollouts``):
    a bundle of the rollouts' method exported from ``models_dir`` by the `export` stage's code (with
    the tuned lambda), its rollouts on the configured scenes, the kept views written to
    ``out_dir``. Returns records, index and summary."""
    from ehil.config import to_dict
    from ehil.policy.methods import get_method
    from ehil.sim.world import PhysicsConfig

    node = cfg.train[network]
    r = node.rollouts
    method = get_method(str(r.method))
    views = set(method.views.values())
    if len(views) != 1:
        raise ValueError(f"train.{network}.rollouts.method: {method.name!r} reads views {sorted(views)}, expected one "
                         f"(the fill network's)")
    round_number = 1 + len(node.get("earlier_rollouts") or ())
    scenes = round_scenes(r.scenes, int(cfg.evaluate.rule_ablation.scenes), f"train.{network}.rollouts.scenes")
    trials = plan_rollouts(scenes, int(r.trials_per_scene), int(cfg.seed), int(r.seed_offset), method.name,
                           round_number, list(r.get("situations") or ["empty"]), int(cfg.data.label.n_states))
    with online.exported_bundle(cfg, models_dir, labels_dir, (method,), demonstrators_required=True) as tmp:
        records, index = collect(tmp, trials, r.out_dir, views.pop(), int(r.keep_stride), float(r.keep_above),
                                 PhysicsConfig(**to_dict(cfg.world.physics)), cfg.world.resolution,
                                 int(cfg.evaluate.workers), progress)
    return records, index, {"method": method.name, "round": round_number,
                            **summarise(records, index, float(cfg.train.fill.top_fill))}
