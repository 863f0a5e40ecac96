"""One experiment for a composed config: train the method, evaluate it offline, then closed
loop on the success suite (seen and unseen scenes) of ``evaluate``.

    python pipelines/experiment.py method=bc
    python pipelines/experiment.py -m method=ehil,bc seed=0,1,2        # six jobs, one MLflow parent

Each job is an MLflow run (its hierarchies nested inside it) under the sweep's parent
run, with its own models, checkpoints and plots in the Hydra job folder. It reads the
labelled dataset the DVC pipeline made (data.ingest.out_dir, data.label.out_dir).
"""

from __future__ import annotations

import json
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from ehil.tracking import child_run, stage_run
from ehil.training import stages

HIERARCHIES = {"ehil": ("train_phase", "train_state", "train_action"), "bc": ("train_bc",)}


def closed_loop(cfg: DictConfig, method: str, p: dict, out_dir: Path) -> dict:
    """The method's closed-loop success in the world, through an exported bundle."""
    from ehil.evaluation.online import evaluate_models, plan_trials, summarise

    trials = plan_trials(cfg.evaluate, int(cfg.data.label.n_states), suites=("success",), methods=(method,))
    records, _, _ = evaluate_models(cfg, p["models"], p["labels"], float(cfg.deploy["lambda"]), trials,
                                    methods=(method,))
    records.to_csv(out_dir / "trials.csv", index=False)
    return summarise(records)


def run_experiment(cfg: DictConfig, out_dir: Path) -> dict:
    import mlflow

    from ehil.evaluation.offline import evaluate_offline

    method = str(cfg.method.name)
    if method not in HIERARCHIES:
        raise ValueError(f"method.name={method!r}: expected one of {sorted(HIERARCHIES)}")
    cfg = OmegaConf.merge(cfg, {"train": {"out_dir": str(out_dir / "models"),
                                          "checkpoints_dir": str(out_dir / "checkpoints")}})
    p = stages.paths(cfg)
    data_hash = stages.data_hash(cfg)
    with stage_run(f"experiment {method} seed={cfg.seed}", cfg, data_hash) as run:
        mlflow.set_tags({"method": method, "seed": str(cfg.seed), "ehil.kind": "experiment"})
        for name in HIERARCHIES[method]:
            with child_run(name) as child:
                net, trainer, path = stages.STAGES[name](cfg, data_hash, child.info.run_id)
                mlflow.log_artifact(str(path), "model")
        metrics = evaluate_offline(p["dataset"], p["labels"], p["models"], out_dir / "plots", methods=(method,),
                                   train_stride=int(cfg.train.frame_stride))
        flat = {f"{split}_{k}": v for split, row in metrics["table3"].items() for k, v in row.items()}
        mlflow.log_metrics(flat)
        for png in sorted((out_dir / "plots").glob("*.png")):
            mlflow.log_artifact(str(png))
        metrics["online"] = closed_loop(cfg, method, p, out_dir)
        for group, r in metrics["online"].get("success", {}).get(method, {}).items():
            if group in ("seen", "unseen", "overall"):
                mlflow.log_metrics({f"online_{group}_success_rate": r["rate"], f"online_{group}_trials": r["trials"]})
        (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
        metrics["run_id"] = run.info.run_id
    return metrics
