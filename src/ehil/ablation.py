"""One ablation job for a composed config (Hydra multirun: EHIL vs BC, seeds, variants): train
the method, evaluate it offline, tune lambda for its networks as stage tune_lambda does, then
closed loop on the success suite (seen and unseen scenes) of ``evaluate`` and, for a method with
a logical graph, on its adaptability suite (Table IV) too.

    python pipelines/experiment.py method=bc
    python pipelines/experiment.py -m method=ehil,bc seed=0,1,2        # six jobs, one MLflow parent

Each job is an MLflow run (its hierarchies nested inside it) under the sweep's parent
run, with its own models, checkpoints and plots in the Hydra job folder. It reads the
labelled dataset the DVC pipeline made (data.ingest.out_dir, data.label.out_dir).
"""

from __future__ import annotations

import functools
import json
from pathlib import Path

import mlflow
from omegaconf import DictConfig, OmegaConf

from ehil.config import paths
from ehil.evaluation.aggregate import ROUNDS, aggregate_round
from ehil.evaluation.lambda_tuning import tune_and_write
from ehil.evaluation.offline import evaluate_offline
from ehil.evaluation.online import evaluate_models, method_figures, plan_trials, rate, summarise
from ehil.policy.methods import configure, view_datasets
from ehil.tracking import child_run, data_hash, numbers, stage_run
from ehil.training.stages import STAGES, stage_dataset

# The suites a job runs: the success suite, and Table IV's (plan_trials gives it to a method with B(.) alone),
# which a seed's networks can pass or fail apart from the success suite (issue 12's per-case bars).
JOB_SUITES = ("success", "adaptability")


def closed_loop(cfg: DictConfig, method, p: dict, out_dir: Path) -> dict:
    """The method's closed-loop success in the world, through an exported bundle: the success suite
    and, for a method with a logical graph, the adaptability suite, with the latter's rate over all
    its cases (``adaptability.overall``) beside each case's. Every decision of every trial goes to the
    job's ``traces.parquet`` (as evaluate_online's ``data/online/traces.parquet``), so a job's failures
    can be read as the pipeline's are; it stays in the job's folder, not in MLflow (megabytes a job)."""
    trials = plan_trials(cfg.evaluate, int(cfg.data.label.n_states), suites=JOB_SUITES, methods=(method.name,))
    records, traces, _ = evaluate_models(cfg, p["models"], p["labels"], trials, methods=(method.name,))
    records.to_csv(out_dir / "trials.csv", index=False)
    traces.to_parquet(out_dir / "traces.parquet", index=False)
    summary = summarise(records)
    adapt = records[records.suite == "adaptability"]
    if len(adapt):
        summary["adaptability"][method.name]["overall"] = rate(adapt)
    return summary


def aggregate(cfg: DictConfig, p: dict, stage: str, network: str) -> None:
    """A round of aggregation (stage aggregate_fill, aggregate_fill2, ...) inside a job, with the lambda
    tuned for the job's networks (tune_lambda reads F1 and F2 alone, which are trained by then)."""
    tune_and_write(cfg, p["models"])
    _, _, summary = aggregate_round(cfg, p["models"], p["labels"], network, progress=False)
    mlflow.log_metrics(numbers(summary, stage))  # as the stage names them


# A method's training steps that are not trainings: the rounds of aggregation.
STEPS = {stage: functools.partial(aggregate, stage=stage, network=network) for stage, network in ROUNDS.items()}


def job_rounds(cfg: DictConfig, out_dir: Path) -> dict:
    """Every round's rollouts in the job's folder (``train.<network>``), each round after the first
    training on the job's earlier rounds, as the pipeline's rounds do on its own."""
    rounds, folders = {}, []
    for network in ROUNDS.values():
        folder = str(out_dir / Path(cfg.train[network].rollouts.out_dir).name)
        rounds[network] = {"rollouts": {"out_dir": folder}, **({"earlier_rollouts": list(folders)} if folders else {})}
        folders.append(folder)
    return rounds


def run_experiment(cfg: DictConfig, out_dir: Path) -> dict:
    """The job's figures are named as the pipeline names them, in DVC and in MLflow
    (``offline.table3.test.hierarchy2_accuracy``, ``tune_lambda.lambda``,
    ``online.success.<method>.seen.rate``), so a sweep's runs and a `dvc repro`'s compare in one table. Its
    params are the composed config and the method's own (``Method.params``); the job's own
    folders (models, checkpoints, under Hydra's job directory) are the tag ``ehil.job_dir``, not
    params, so the compare view lists what differs between methods and seeds, not where each
    job wrote."""
    method = configure(cfg)  # the config's method, with the job's overrides
    logged = cfg
    cfg = OmegaConf.merge(cfg, {"train": {"out_dir": str(out_dir / "models"),
                                          "checkpoints_dir": str(out_dir / "checkpoints"), **job_rounds(cfg, out_dir)}})
    p = paths(cfg)
    read = data_hash(cfg)
    # the job's run starts when the job does: a sweep's jobs run one after another in one process
    with stage_run(f"experiment {method.name} seed={cfg.seed}", logged, read, from_process_start=False) as run:
        job_dir = out_dir.resolve()
        job_dir = job_dir.relative_to(Path.cwd().resolve()) if job_dir.is_relative_to(Path.cwd().resolve()) else job_dir
        mlflow.set_tags({"method": method.name, "seed": str(cfg.seed), "ehil.kind": "experiment",
                         "ehil.job_dir": str(job_dir)})
        mlflow.log_params(method.params())  # its class and controller settings, as evaluate_online's run of it
        for name in method.training_stages:
            with child_run(name) as child:
                if name in STEPS:
                    STEPS[name](cfg, p)
                    continue
                net, trainer, path = STAGES[name](cfg, data_hash(cfg, stage_dataset(cfg, name)), child.info.run_id)
                mlflow.log_artifact(str(path), "model")
        metrics = evaluate_offline(p["dataset"], p["labels"], p["models"], out_dir / "plots", methods=(method.name,),
                                   train_stride=int(cfg.train.frame_stride), views=view_datasets(cfg, (method.name,)))
        mlflow.log_metrics(numbers({"table3": metrics["table3"]}, "offline"))
        for png in sorted((out_dir / "plots").glob("*.png")):
            mlflow.log_artifact(str(png))
        if method.uses_lambda:  # the same rule as the pipeline: lambda tuned for these networks
            metrics["lambda"] = tune_and_write(cfg, p["models"])[0]["lambda"]
            mlflow.log_metrics(numbers({"lambda": metrics["lambda"]}, "tune_lambda"))
        metrics["online"] = closed_loop(cfg, method, p, out_dir)
        mlflow.log_metrics(numbers(method_figures(metrics["online"], method.name), "online"))  # as evaluate_online's
        mlflow.log_artifact(str(out_dir / "trials.csv"))
        (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
        mlflow.log_artifact(str(out_dir / "metrics.json"))
        metrics["run_id"] = run.info.run_id
    return metrics
