"""DVC stage `hierarchy_dagger` (the laboratory's, research/dvc.yaml): the paper's remedy for its
gap, measured. The paper's EHIL pours on the training scenes; every frame it visits is labelled by
the label stage's causal rules (``ehil.evaluation.hierarchy_dagger``); F1 and F2 train again on the
demonstrations and those frames, F3 on the new F2's f(.); the paper's EHIL on these networks, with
no rule added, runs the report draw, the design draw and the success suite, paired with the paper's
EHIL and the shipped method on the same trials (evaluate_online's and rule_ablation's)."""

import shutil
import sys
from pathlib import Path

import pandas as pd
from omegaconf import OmegaConf

from ehil.config import load_params, paths
from ehil.evaluation.hierarchy_dagger import aggregate, paired_on, plan_groups, plot_rates, test_accuracy
from ehil.evaluation.online import evaluate_models, rate
from ehil.policy.methods import configure
from ehil.tracking import data_hash, digest_files, publish
from ehil.training.stages import train_action, train_hierarchy_dagger
from ehil.vocabulary import lambda_path, model_path

NAME = "ehil_hierarchy_dagger"  # the paper's EHIL on the aggregated F1/F2 (and F3 on the new f(.)), in its tables
HEADLINE = ("suites.*.*.rate", "suites.*.*.gain.gain", "offline.*.*", "rollouts.slowing_lag_steps.median")


def main() -> None:
    cfg = load_params(overrides=sys.argv[1:])
    configure(cfg)  # the config's method (with a run's overrides) in place of its preset file
    p, node = paths(cfg), cfg.laboratory.hierarchy_dagger
    shipped = str(cfg.method.name)
    out = Path(node.out_dir)
    models = out / "models"

    # 1. The round: the paper's EHIL pours on the training scenes; its frames, labelled.
    records, index, rollouts = aggregate(cfg, p["models"], p["labels"])
    records.to_csv(out / "rollouts.csv", index=False)
    print(f"{rollouts['rollouts']['successes']}/{rollouts['rollouts']['trials']} rollouts poured; {rollouts['frames']} "
          f"frames kept; the robot slowed down {rollouts['slowing_lag_steps']['median']} steps after the labels (median)")

    # 2. F1 and F2 again from their weights, F3 on the new f(.); the tuned lambda kept (not tuned again).
    read = data_hash(cfg, p["dataset"])
    for kind in ("phase", "state"):
        train_hierarchy_dagger(cfg, kind, p["models"], models, [out / "rollouts"], int(node.epochs[kind]),
                               float(node.lr), read)
    shutil.copyfile(lambda_path(p["models"]), lambda_path(models))
    train_action(OmegaConf.merge(cfg, {"train": {"out_dir": str(models)}}), read)
    labels = pd.read_parquet(p["labels"] / "labels.parquet")
    offline = {"ehil": test_accuracy(p["models"], p["dataset"], labels), NAME: test_accuracy(models, p["dataset"], labels)}

    # 3. The paper's EHIL on the new networks, on trials the reference stages ran with the old ones.
    plans = plan_groups(cfg, node.draws, node.suites, ["ehil"])
    references = {g: Path(cfg.evaluate.rule_ablation.out_dir if g == "design draw" else cfg.evaluate.out_dir)
                  for g in plans}
    trials = [t for ts in plans.values() for t in ts]
    done, _, files = evaluate_models(cfg, models, p["labels"], trials, ["ehil"])
    done.insert(0, "group", [g for g, ts in plans.items() for _ in ts])
    done.to_csv(out / "trials.csv", index=False)

    suites, rows = {}, []
    for g in plans:
        mine = done[done.group == g].drop(columns="group")
        reference = pd.read_csv(references[g] / "trials.csv")
        paired = {m: paired_on(mine, reference, m) for m in ("ehil", shipped)}
        suites[g] = {"ehil": paired["ehil"], NAME: rate(mine), shipped: paired[shipped]}  # the order of the plot's bars
        for m, r in suites[g].items():
            rows.append({"suite": g, "method": m, "successes": r["successes"], "trials": r["trials"], "rate": r["rate"],
                         "ci95_low": r["ci95"][0], "ci95_high": r["ci95"][1]})
    table = pd.DataFrame(rows)
    plots = Path("plots")
    table.to_csv(plots / "hierarchy_dagger.csv", index=False)
    plot_rates(table, plots / "hierarchy_dagger.png")
    summary = {"rollouts": rollouts, "offline": offline, "suites": suites, "bundle_files_sha256": files}
    publish("hierarchy_dagger", cfg, summary, headline=HEADLINE, logged=HEADLINE,
            data_hash=digest_files([model_path(models, k) for k in ("phase", "state", "action")]),
            artifacts=[out / "trials.csv", out / "rollouts.csv", plots / "hierarchy_dagger.png",
                       plots / "hierarchy_dagger.csv"])
    for g, s in suites.items():
        r = s[NAME]
        line = [f"{g:12s} {NAME} {r['successes']}/{r['trials']} = {r['rate']:.2f} [{r['ci95'][0]:.2f}, {r['ci95'][1]:.2f}]"]
        for m in ("ehil", shipped):
            gain = s[m]["gain"]
            line.append(f"{m} {s[m]['successes']}/{s[m]['trials']} (gain {gain['gain']:+.3f} "
                        f"[{gain['ci95'][0]:+.3f}, {gain['ci95'][1]:+.3f}])")
        print("; ".join(line))
    print(f"test split: F1 {offline['ehil']['phase']:.3f} -> {offline[NAME]['phase']:.3f}, "
          f"F2 {offline['ehil']['state']:.3f} -> {offline[NAME]['state']:.3f}")


if __name__ == "__main__":
    main()
