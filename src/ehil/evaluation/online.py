"""Closed-loop evaluation in the pouring world, from camera frames only (paper Section III).

Suites: ``success`` (seen scenes 17-20 and unseen 21-24, EHIL and BC on the same trials),
``adaptability`` (Table IV: a target not empty at the start, C1-C4; drink or ice added during
the pour, C5-C8), ``manipulability`` (Table V: a goal volume by s_goal; BC, which has no goal
input, is run on the same trials to show what it does) and ``lambda`` (EHIL's success against
lambda), and ``robustness`` (beyond the paper: the success suite's scenes under a lighting and
a camera pose no recording has). Every rate comes with its number of trials and a 95 % Wilson
interval.

The world renders at the recordings' resolution and the runtime resizes as ingest does, so
the networks see what they were trained on; only the video compression is skipped.
"""

from __future__ import annotations

import contextlib
import math
import tempfile
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

from ehil.config import to_dict
from ehil.deploy.bundle import load_bundle, read_manifest
from ehil.deploy.export import write_bundle
from ehil.deploy.runtime import Runtime
from ehil.evaluation.lambda_tuning import read_tuned_lambda
from ehil.parallel import WorkerError, run_parallel
from ehil.plotting import pyplot, save_figure
from ehil.policy.constraints import limits_from_labels
from ehil.policy.methods import get_method, read_demonstrators
from ehil.rollout.trial import Trial, mid_state_ml, run_trial, topped_up, write_trial_video
from ehil.sim.scenes import get_scene
from ehil.sim.world import SPILL_CAUSES, UNDISTURBED, Perturbations, PhysicsConfig
from ehil.tracking import child_run, numbers
from ehil.vocabulary import CAMERA_RESOLUTION
from ehil.vocabulary.scenes import draws

FAILURE_KINDS = (*SPILL_CAUSES, "underfill")


def wilson(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of a rate (sensible at 0/n and n/n, unlike the normal one)."""
    if n == 0:
        return (float("nan"), float("nan"))
    p = successes / n
    d = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / d
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (max(0.0, mid - half), min(1.0, mid + half))


SUITES = ("success", "adaptability", "manipulability", "lambda", "robustness", "drawn")


def plan_trials(ev, n_states: int, suites=SUITES, methods=("ehil", "bc"), adaptability_needs_graph: bool = True
                ) -> list[Trial]:
    """The trials of the configured suites (``ev``: the ``evaluate`` config block) for ``methods``,
    each method on the same trials (scenes and world seeds): success, manipulability and robustness
    for every method, adaptability for those with a logical graph (B(.), its states; every method
    where not ``adaptability_needs_graph``: a target not empty, or topped up, is also a scene a
    policy without states must pour into), the lambda ablation for the paper's EHIL."""
    base = int(ev.seed)
    seed = lambda scene, i: base + 100 * int(scene) + i  # noqa: E731 - the same trial for every method
    trials: list[Trial] = []
    video_left: dict = {}

    def add(t: Trial):
        if t.suite not in suites or t.method not in methods:
            return
        key = (t.suite, t.method)
        video_left.setdefault(key, int(ev.videos_per_suite))
        if video_left[key] > 0:
            video_left[key] -= 1
            t = Trial(**{**asdict(t), "additions": t.additions, "video": True})  # asdict would turn them to dicts
        trials.append(t)

    s = ev.success
    for case, scenes in (("seen", s.seen_scenes), ("unseen", s.unseen_scenes)):
        for scene in scenes:
            for i in range(int(s.trials_per_scene)):
                for method in methods:
                    add(Trial("success", case, int(scene), seed(scene, i), method))
    a = ev.adaptability
    for c in a.cases:
        for i in range(int(a.trials_per_case)):
            for method in (m for m in methods if get_method(m).uses_lambda or not adaptability_needs_graph):
                add(situation_trial("adaptability", c, int(c.scene), seed(c.scene, 50 + i), method, n_states))
    m = ev.manipulability
    for c in m.cases:
        for i in range(int(m.trials_per_case)):
            for method in methods:
                # the case's name is an MLflow metric name's part: letters, digits, - _ . / and spaces
                add(Trial("manipulability", f"{int(c.scene)}-{float(c.goal_ml):g}ml", int(c.scene),
                          seed(c.scene, 70 + i), method, goal_ml=float(c.goal_ml)))
    la = ev.lambda_ablation
    for lam in la.lambdas:
        for scene in la.scenes:
            for i in range(int(la.trials_per_scene)):
                add(Trial("lambda", f"{float(lam):g}", int(scene), seed(scene, i), "ehil", lam=float(lam)))
    r = ev.get("robustness")
    if r is not None:  # the case is the perturbation: world seeds 80+ of each scene, which no other suite uses
        if not 0 < int(r.trials_per_case) <= 20:
            raise ValueError(f"evaluate.robustness.trials_per_case: {r.trials_per_case}; 1-20 "
                             "(world seeds seed + 100 s + 80 + t stay below the next scene's)")
        for name in r.perturbations:  # "none": the same seeds undisturbed, what each case is read against
            names = () if str(name) == UNDISTURBED else (str(name),)
            try:  # an unknown name fails here, before any trial runs
                Perturbations.from_names(names)
            except ValueError as e:
                raise ValueError(f"evaluate.robustness.perturbations: {e} (or {UNDISTURBED!r})") from None
            for scene in r.scenes:
                for i in range(int(r.trials_per_case)):
                    for method in methods:
                        add(Trial("robustness", str(name), int(scene), seed(scene, 80 + i), method,
                                  perturbations=names))
    d = ev.get("drawn")
    if d is not None:  # scenes nobody designed for: the draw's first scenes, every method on the same trials
        for scene in drawn_scene_ids(d):
            for i in range(int(d.trials_per_scene)):
                for method in methods:
                    add(Trial("drawn", str(d.draw), scene, seed(scene, i), method))
    return trials


def situation_trial(suite: str, c, scene: int, seed: int, method: str, n_states: int) -> Trial:
    """A pour in one of Table IV's situations (``c``: its ``case`` and either ``initial_state``,
    Situation A: the target starts in the middle of that state; or ``kind``, ``k1`` and ``k2``,
    Situation B: at state k1 someone adds ``kind``, drink or ice, that lifts the level to state k2)."""
    k = get_scene(int(scene)).container.capacity * 1e6 / n_states
    if "initial_state" in c:
        return Trial(suite, str(c.case), int(scene), seed, method, initial_fill_ml=mid_state_ml(c.initial_state, k))
    if all(f in c for f in ("kind", "k1", "k2")):
        return Trial(suite, str(c.case), int(scene), seed, method, additions=(topped_up(c.kind, c.k1, c.k2, k),))
    raise ValueError(f"situation {dict(c)}: needs initial_state (Situation A) or kind, k1 and k2 (Situation B)")


def drawn_scene_ids(d) -> list[int]:
    """The scene ids of ``evaluate.drawn`` (or the laboratory's design draw): the first ``scenes``
    of the draw's band (ehil/vocabulary/scenes.yaml), refused when they would leave it."""
    bands = draws()
    if str(d.draw) not in bands:
        raise ValueError(f"evaluate.drawn.draw: {d.draw!r}; the draws are {', '.join(bands)} (ehil/vocabulary/scenes.yaml)")
    band, n = bands[str(d.draw)], int(d.scenes)
    if not 0 < n <= len(band):
        raise ValueError(f"evaluate.drawn.scenes: {n}; 1-{len(band)} (the {d.draw} draw's band {band.start}-{band.stop - 1})")
    if not 0 < int(d.trials_per_scene) <= 100:
        raise ValueError(f"evaluate.drawn.trials_per_scene: {d.trials_per_scene}; 1-100 (world seeds seed + 100 id + t "
                         "stay below the next scene's)")
    return list(band[:n])


# --- parallel execution ---------------------------------------------------------------------
_WORKER: dict = {}


def _init_worker(bundle_dir: str, physics, resolution, extra=None) -> None:
    bundle = load_bundle(bundle_dir)  # its networks run on one thread each: one trial per core
    _WORKER.update(runtimes={m: Runtime(bundle, m) for m in bundle.manifest["methods"]}, physics=physics,
                   resolution=resolution, extra=extra or {})


def _run_one(args):
    trial, video_dir = args
    rt = _WORKER["runtimes"][trial.method]
    res = run_trial(rt, trial, _WORKER["physics"], _WORKER["resolution"], keep_frames=bool(trial.video and video_dir))
    if res.frames:
        path = Path(video_dir) / f"{trial.trial_id}.mp4"
        write_trial_video(res.frames, res.trace, res.record, path)
        res.record["video"] = str(path)
    return res.record, res.trace


class TrialError(WorkerError):
    """A closed-loop trial that could not be run, by its id."""


def run_trials(bundle_dir, trials: list[Trial], physics=None, resolution=CAMERA_RESOLUTION, workers: int = 2,
               video_dir=None, progress: bool = True, job=_run_one,
               worker_extra: dict | None = None) -> tuple[pd.DataFrame, pd.DataFrame]:
    """All trials, in parallel on ``workers`` processes, with a progress bar. Returns the per-trial
    records and the per-step traces (every decision, with its probabilities and rules), in the
    trials' order. A trial that raises fails the run with a TrialError naming it; a worker
    process that dies costs its unfinished trials a rerun, and one that dies again fails the run
    with a TrialError naming it (``ehil.parallel.run_parallel``). ``job``: what a worker runs for
    a trial (tests pass one that dies); ``worker_extra``: what such a job needs beside the bundle
    (``_WORKER["extra"]`` in the worker)."""
    if video_dir:
        Path(video_dir).mkdir(parents=True, exist_ok=True)
    jobs = [(t, str(video_dir) if video_dir else None) for t in trials]
    bar = tqdm(total=len(jobs), desc="closed-loop trials", unit="trial", disable=not progress)
    init = (str(bundle_dir), physics, tuple(resolution), worker_extra)
    done: dict[int, tuple] = {}
    for i, result in run_parallel(job, jobs, workers, lambda j: f"trial {j[0].trial_id}", initializer=_init_worker,
                                  initargs=init, error=TrialError, say=bar.write):
        done[i] = result
        bar.set_postfix_str(f"{result[0]['trial_id'][:28]} {'ok' if result[0]['success'] else 'fail'}")
        bar.update()
    bar.close()
    records = [done[i][0] for i in range(len(jobs))]
    traces = [done[i][1] for i in range(len(jobs))]
    return pd.DataFrame(records), pd.concat(traces, ignore_index=True) if traces else pd.DataFrame()


def evaluate_models(cfg, models_dir, labels_dir, trials: list[Trial], methods=("ehil", "bc"),
                    video_dir=None, progress: bool = True) -> tuple[pd.DataFrame, pd.DataFrame, dict]:
    """The trials run by a bundle exported from ``models_dir`` with the code of the `export` stage
    (into a temporary folder), so what is evaluated is what is shipped: with the lambda that
    tune_lambda chose for these networks (``<models_dir>/lambda.json``). Returns the records,
    the traces and the bundle's file checksums."""
    with exported_bundle(cfg, models_dir, labels_dir, methods) as tmp:
        files = read_manifest(tmp)["files"]
        records, traces = run_trials(tmp, trials, PhysicsConfig(**to_dict(cfg.world.physics)), cfg.world.resolution,
                                     int(cfg.evaluate.workers), video_dir, progress)
    return records, traces, files


@contextlib.contextmanager
def exported_bundle(cfg, models_dir, labels_dir, methods, demonstrators_required: bool = False):
    """A bundle of ``methods`` exported from ``models_dir`` by the `export` stage's code into a
    temporary folder (yielded, removed after): the safety limits from the labels, the lambda that
    tune_lambda chose (where a method uses one) and the demonstrators' statistics (refused where
    ``demonstrators_required`` and the label stage wrote none)."""
    limits = limits_from_labels(labels_dir, cfg.deploy.alpha_quantile)
    lam = read_tuned_lambda(models_dir) if any(get_method(m).uses_lambda for m in methods) else None
    with tempfile.TemporaryDirectory() as tmp:
        write_bundle(tmp, models_dir, limits, lam, cfg.data.ingest.resolution, int(cfg.data.ingest.fps), methods=methods,
                     demonstrators=read_demonstrators(labels_dir, required=demonstrators_required))
        yield Path(tmp)


# --- summaries ---------------------------------------------------------------------------------
def rate(df: pd.DataFrame) -> dict:
    n, k = len(df), int(df.success.sum()) if len(df) else 0
    lo, hi = wilson(k, n)
    return {"successes": k, "trials": n, "rate": k / n if n else float("nan"), "ci95": [lo, hi]}


def failure_counts(df: pd.DataFrame) -> dict:
    causes = [c for s in df.failure_causes.fillna("") for c in s.split(",") if c]
    return {k: causes.count(k) for k in FAILURE_KINDS}


def method_figures(summary: dict, method: str) -> dict:
    """One method's part of a ``summarise`` document, named as in the whole document
    (``success.<method>.seen.rate``, ``adaptability.<method>.C2.rate``): what a per-method MLflow
    run carries, evaluate_online's child runs and a sweep's jobs alike."""
    return {k: {method: summary[k][method]} for k in ("success", "adaptability", "manipulability", "robustness", "drawn")
            if method in summary.get(k, {})}


def per_method_runs(summary: dict, methods, document: str):
    """One child run per method under the stage's run, with the method's figures by the names DVC
    and the stage's run give them (online.success.ehil.seen.rate), as a sweep job of the method
    has them, and its params as a sweep job's (``Method.params``): the MLflow UI lists how the
    variants differ."""
    import mlflow  # imported where used, as ehil.tracking does

    def inside(run):
        for method in methods:
            with child_run(method, tags={"method": method, "ehil.kind": "method"}):
                mlflow.log_params(get_method(method).params())
                mlflow.log_metrics(numbers(method_figures(summary, method), document))
    return inside


def summarise(records: pd.DataFrame) -> dict:
    out: dict = {}
    by = lambda suite: records[records.suite == suite]  # noqa: E731
    s = by("success")
    if len(s):
        out["success"] = {m: {"seen": rate(g[g.case == "seen"]), "unseen": rate(g[g.case == "unseen"]),
                              "overall": rate(g), "failures": failure_counts(g),
                              "per_scene": {str(sc): rate(h) for sc, h in g.groupby("scene")}}
                          for m, g in s.groupby("method")}
    a = by("adaptability")
    if len(a):
        out["adaptability"] = {  # per method (EHIL and its variants, on the same trials), per case
            meth: {c: {**rate(h), "scene": int(h.scene.iloc[0]), "failures": failure_counts(h),
                       "mean_fill": float(h.fill_fraction.mean())} for c, h in g.groupby("case")}
            for meth, g in a.groupby("method")}
    m = by("manipulability")
    if len(m):
        out["manipulability"] = {
            meth: {c: {**rate(h), "goal_ml": float(h.goal_ml.iloc[0]), "mean_final_ml": float(h.final_ml.mean()),
                       "mean_abs_error_ml": float((h.final_ml - h.goal_ml).abs().mean()),
                       "failures": failure_counts(h)} for c, h in g.groupby("case")}
            for meth, g in m.groupby("method")}
        for meth, g in m.groupby("method"):
            out["manipulability"][meth]["overall"] = rate(g)
    la = by("lambda")
    if len(la):
        out["lambda_ablation"] = {c: rate(g) for c, g in la.groupby("case")}
    r = by("robustness")
    if len(r):
        out["robustness"] = {  # per method, per perturbation (the case), with its scenes
            meth: {**{c: {**rate(h), "failures": failure_counts(h),
                          "per_scene": {str(sc): rate(q) for sc, q in h.groupby("scene")}} for c, h in g.groupby("case")},
                   "overall": rate(g)}
            for meth, g in r.groupby("method")}
    d = by("drawn")
    if len(d):
        out["drawn"] = {  # per method: the draw (the case) over all its scenes, per shape and per scene
            meth: {**{c: rate(h) for c, h in g.groupby("case")}, "overall": rate(g), "failures": failure_counts(g),
                   "per_shape": {sh: rate(h) for sh, h in g.groupby(g.scene.map(lambda s: get_scene(int(s)).shape))},
                   "per_scene": {str(sc): rate(h) for sc, h in g.groupby("scene")}}
            for meth, g in d.groupby("method")}
    out["trials"] = int(len(records))
    return out


def summary_table(records: pd.DataFrame) -> pd.DataFrame:
    """One row per suite/case/method with the rate, the trials and the interval (DVC plot, README)."""
    rows = []
    for (suite, case, method), g in records.groupby(["suite", "case", "method"]):
        r = rate(g)
        rows.append({"suite": suite, "case": case, "method": method, "successes": r["successes"],
                     "trials": r["trials"], "rate": r["rate"], "ci95_low": r["ci95"][0], "ci95_high": r["ci95"][1]})
    return pd.DataFrame(rows)


METHOD_COLORS = {"ehil": "#1f77b4", "bc": "#d62728", "ehil_target_view": "#2ca02c", "ehil_fill_stop": "#9467bd",
                 "ehil_fill_dagger": "#8c564b", "ehil_fill_paced": "#e377c2", "ehil_fill_stall": "#17becf",
                 "ehil_fill_reckon": "#bcbd22", "ehil_fill_reckon_dagger2": "#ff7f0e",
                 "ehil_fill_lead": "#393b79", "ehil_fill_lead_dagger3": "#637939",
                 "ehil_fill_tilt_back": "#843c39", "ehil_fill_stream_tilt": "#7b4173", "ehil_fill_ends_pour": "#e7969c",
                 "ehil_fill_kept_rules": "#9edae5",
                 "ehil_fill_fast_stream": "#c49c94", "ehil_fill_seven_rules": "#f7b6d2",
                 "ehil_fill_tilt_on": "#ad494a"}


def plot_success(records: pd.DataFrame, out: Path) -> Path:
    """Success rates with 95 % intervals, one bar per method: the success suite per scene group
    (and EHIL against lambda, where that suite ran) on the top row, adaptability (Table IV's cases) and manipulability
    (Table V's goals) across the bottom one, and one legend for all of them under it."""
    plt = pyplot()

    table = summary_table(records)
    order = [m for m in ("ehil", "bc") if m in set(table.method)] + sorted(set(table.method) - {"ehil", "bc"})
    fig = plt.figure(figsize=(14, 7.2))
    grid = fig.add_gridspec(2, 2, width_ratios=[1.6, 1], height_ratios=[1, 1])
    lam = "lambda" in set(table.suite)  # the laboratory's suite: beside the success suite where it ran
    panels = ((fig.add_subplot(grid[0, 0] if lam else grid[0, :]), ["success", "drawn"],
               "success (Table II) + scenes drawn, never designed on (report)"),
              *(((fig.add_subplot(grid[0, 1]), ["lambda"], "EHIL success vs lambda"),) if lam else ()),
              (fig.add_subplot(grid[1, :]), ["adaptability", "manipulability", "robustness"],
               "adaptability (Table IV) + manipulability (Table V) + robustness (lighting, camera pose)"))
    for ax, suites, title in panels:
        t = table[table.suite.isin(suites)]
        labels = list(dict.fromkeys(str(c) for c in t.case))
        x = {c: i for i, c in enumerate(labels)}
        methods = [m for m in order if m in set(t.method)]
        width = 0.84 / max(len(methods), 1)
        for j, method in enumerate(methods):
            g = t[t.method == method]
            xs = np.array([x[str(c)] for c in g.case]) + (j - (len(methods) - 1) / 2) * width
            err = np.vstack([g.rate - g.ci95_low, g.ci95_high - g.rate])
            ax.bar(xs, g.rate, width, yerr=err, capsize=1.5, error_kw={"elinewidth": 0.7, "alpha": 0.6},
                   color=METHOD_COLORS.get(method, "grey"), label=method, alpha=0.9)
            for xi, r in zip(xs, g.itertuples()):
                ax.text(xi, 0.02, f"{r.successes}/{r.trials}", ha="center", va="bottom", rotation=90,
                        fontsize=6 if len(methods) <= 4 else 5, color="white")
        ax.set_xticks(range(len(labels)), labels, fontsize=8)
        ax.set_xlim(-0.5, len(labels) - 0.5)
        ax.set_ylim(0, 1.05)
        ax.set_title(title, fontsize=9)
        ax.set_ylabel("success rate (95 % CI)", fontsize=8)
        ax.grid(axis="y", alpha=0.3)
    handles = [plt.Rectangle((0, 0), 1, 1, color=METHOD_COLORS.get(m, "grey"), alpha=0.9) for m in order]
    # one legend for the three panels, under the last (an axes' legend: the layout makes room for it)
    panels[-1][0].legend(handles, order, loc="upper center", bbox_to_anchor=(0.5, -0.08), ncol=min(len(order), 8),
                         fontsize=8, frameon=False)
    return save_figure(fig, out)
