"""DVC stage `explain`: the paper's explainability experiments. Failure prediction from
demonstrations of new tasks (scored against closed-loop runs), the perturbation scenes with
Grad-CAM, and a failure trace (logical graph + what went wrong, when) for every failed trial
of `evaluate_online`."""

import json
import sys
import time
from pathlib import Path

import pandas as pd
import torch
from tqdm import tqdm

from ehil.policy.methods import configure
from ehil.config import load_params, paths, to_dict
from ehil.explain.experiments import perturbation_experiment, prediction_experiment
from ehil.explain.tracing import failure_trace
from ehil.sim.world import PhysicsConfig
from ehil.tracking import digest_files, publish
from ehil.vocabulary import model_path

# Failure prediction (per method: right with every criterion and with the paper's three, failures foreseen, false
# alarms) and tracing are what `dvc metrics show` lists; the per-criterion counts, criterion 4's tolerances, the
# criteria's wording, the per-task rows and the perturbations are in breakdowns/explain.json.
HEADLINE = tuple(f"prediction.methods.*.{k}" for k in ("correct", "predictions", "failures_foreseen", "false_alarms",
                                                       "paper_criteria.correct")) + tuple(
    f"prediction.by_source.drawn.*.{k}" for k in ("predictions", "precision", "recall")) + ("failure_traces",)


def fmt(x) -> str:
    return "-" if x is None else f"{x:.2f}"


def main() -> None:
    torch.set_num_threads(1)  # one frame at a time: threads only contend (as in evaluate_online's workers)
    cfg = load_params(overrides=sys.argv[1:])
    configure(cfg)  # the config's method (with a run's overrides) in place of its preset file
    p, ex = paths(cfg), cfg.explain
    t0 = time.perf_counter()
    out = Path(ex.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    bundle = Path(cfg.deploy.bundle_dir)
    physics = PhysicsConfig(**to_dict(cfg.world.physics))
    n = int(cfg.data.label.n_states)

    prediction, table = prediction_experiment(cfg, p["models"], bundle, out / "prediction", physics,
                                              Path("plots/offline_predictions.parquet"), int(cfg.evaluate.workers))
    table.to_csv(out / "prediction.csv", index=False)
    print(f"failure prediction experiment: {time.perf_counter() - t0:.0f} s")
    perturbation, ptable = perturbation_experiment(cfg, p["models"], bundle, out / "perturbations", physics)
    ptable.to_csv(out / "perturbations.csv", index=False)
    print(f"perturbation experiment: {time.perf_counter() - t0:.0f} s")

    online = Path(cfg.evaluate.out_dir)
    records = pd.read_csv(online / "trials.csv")
    traces = pd.read_parquet(online / "traces.parquet")
    failed = records[(~records.success) & (records.method == "ehil")]
    by_trial = dict(tuple(traces.groupby("trial_id", sort=False)))  # one pass, not a scan per trial
    traced = []
    for i, rec in enumerate(tqdm(failed.to_dict("records"), desc="failure traces", unit="trial")):
        doc, graph = failure_trace(rec, by_trial[rec["trial_id"]], n)
        (out / "traces").mkdir(exist_ok=True)
        (out / "traces" / f"{rec['trial_id']}.json").write_text(json.dumps(doc, indent=2, default=float) + "\n")
        if i < int(ex.traces.graphs):
            graph.render(out / "traces" / f"{rec['trial_id']}.png", f"{rec['trial_id']}: {rec['failure_causes']}")
        traced.append({"trial_id": rec["trial_id"], "causes": rec["failure_causes"], "skipped": graph.skipped,
                       "first_line": doc["explanation"][0] if doc["explanation"] else ""})
    ok = records[records.success & (records.method == "ehil")]
    if len(ok):  # one successful trial's graph, for comparison
        rec = ok.iloc[0].to_dict()
        _, graph = failure_trace(rec, by_trial[rec["trial_id"]], n)
        graph.render(out / "graph_success_example.png", f"{rec['trial_id']}: success")
    print(f"failure traces: {time.perf_counter() - t0:.0f} s")
    tasks = table.astype(object).where(table.notna(), None).to_dict("records")  # JSON: no NaN
    metrics = {"prediction": prediction, "prediction_tasks": tasks, "perturbations": perturbation,
               "failure_traces": {"failed_trials": len(failed), "with_skipped_states": sum(bool(t["skipped"]) for t in traced)}}
    # The pictures and tables; not the recorded demonstrations.
    artifacts = [(f, str(Path("explain") / f.parent.relative_to(out))) for f in sorted(out.rglob("*"))
                 if f.suffix in (".png", ".csv", ".json") and "dataset" not in f.parts and "episodes" not in f.parts]
    models = [model_path(p["models"], k) for k in ("phase", "state", "action")]
    publish("explain", cfg, metrics, artifacts=artifacts, metrics_artifact="explain_metrics.json",
            headline=HEADLINE,
            data_hash=digest_files([*models, bundle / "manifest.json"]), json_default=float)
    for m, r in prediction["methods"].items():
        print(f"failure prediction of {m}: {r['correct']}/{r['predictions']} right with every criterion, "
              f"{r['paper_criteria']['correct']} with the paper's three")
    for m, r in prediction["by_source"].get("drawn", {}).items():
        each = ", ".join(f"{c}: P {fmt(v['precision'])} R {fmt(v['recall'])}" for c, v in r["by_criterion"].items()
                         if c != "0")
        print(f"  on the {cfg.explain.prediction.drawn.draw} draw's {r['predictions']} tasks, {m}: {r['actual_failures']} "
              f"failed; every criterion P {fmt(r['precision'])} R {fmt(r['recall'])}; {each}")
    print(f"{len(failed)} failed EHIL trials traced")


if __name__ == "__main__":
    main()
