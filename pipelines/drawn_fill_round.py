"""DVC stage `drawn_fill_round` (the laboratory's, research/dvc.yaml): one more round of the fill
network's data aggregation, on drawn scenes of the design draw that no design trial and no product
round pours (``ehil.evaluation.drawn_round``). The shipped method pours there; its kept views,
labelled with the target's true fill (a scale's reading on a rig), join every earlier round's; the
shipped fill network trains again from its weights with its round's code. Then the shipped method
runs with the network before and after on the same trials: the design draw (where the decision is
made), the report draw and the paper's suites (where it is reported). It decided the product's
round 4 (``aggregate_fill4``); run on the product now, it asks the same of a fifth round."""

import sys
from pathlib import Path

import pandas as pd

from ehil.config import load_params, paths
from ehil.evaluation.aggregate import aggregate_round
from ehil.evaluation.drawn_round import copy_networks, round_config
from ehil.evaluation.hierarchy_dagger import paired_on, plan_groups, plot_rates
from ehil.evaluation.online import evaluate_models, rate
from ehil.policy.methods import configure
from ehil.tracking import data_hash, digest_files, publish
from ehil.training.stages import STAGES, stage_dataset
from ehil.vocabulary import model_path

HEADLINE = ("suites.*.*.rate", "suites.*.gain.gain", "rollouts.rollouts.rate", "rollouts.frames")
AFTER = "after the drawn round"  # the shipped method on the round's network, in the table and the plot


def main() -> None:
    cfg = load_params(overrides=sys.argv[1:])
    method = configure(cfg)  # the config's method (with a run's overrides) in place of its preset file
    p, node = paths(cfg), cfg.laboratory.drawn_fill_round
    out = Path(node.out_dir)
    lab_models, network = out / "models", str(node.network)
    if network not in method.networks:
        raise ValueError(f"laboratory.drawn_fill_round.network: {network!r}; method {method.name} reads "
                         f"{', '.join(method.networks)}")
    cfg_round = round_config(cfg, node, method.name, lab_models, out / "rollouts", out / "checkpoints")
    copy_networks(p["models"], lab_models, method.networks)  # first: a folder that is the product's fails here

    # 1. The round: the shipped method pours the round's drawn scenes on its own networks.
    records, _, rollouts = aggregate_round(cfg_round, p["models"], p["labels"], network)
    records.to_csv(out / "rollouts.csv", index=False)
    print(f"round {rollouts['round']}, {method.name}: {rollouts['rollouts']['successes']}/{rollouts['rollouts']['trials']} "
          f"rollouts poured; {rollouts['frames']} frames kept")

    # 2. The fill network trained again from its weights (the round's own code and augmentation).
    stage = f"train_{network}"
    STAGES[stage](cfg_round, data_hash(cfg_round, stage_dataset(cfg_round, stage)), None)

    # 3. The shipped method with the network before and after, on the same trials.
    plans = plan_groups(cfg, node.draws, node.suites, [method.name])
    trials = [t for ts in plans.values() for t in ts]
    groups = [g for g, ts in plans.items() for _ in ts]
    runs = {}
    for label, models in (("before", p["models"]), ("after", lab_models)):
        done, _, _ = evaluate_models(cfg, models, p["labels"], trials, [method.name])
        done.insert(0, "group", groups)
        done.insert(1, "network", label)
        runs[label] = done
    pd.concat(runs.values()).to_csv(out / "trials.csv", index=False)

    suites, rows = {}, []
    for g in plans:
        before, after = (runs[k][runs[k].group == g].drop(columns=["group", "network"]) for k in ("before", "after"))
        paired = paired_on(after, before, method.name)
        suites[g] = {method.name: rate(before), AFTER: rate(after), "gain": paired["gain"]}
        for m in (method.name, AFTER):
            r = suites[g][m]
            rows.append({"suite": g, "method": m, "successes": r["successes"], "trials": r["trials"], "rate": r["rate"],
                         "ci95_low": r["ci95"][0], "ci95_high": r["ci95"][1]})
    table = pd.DataFrame(rows)
    plots = Path("plots")
    table.to_csv(plots / "drawn_fill_round.csv", index=False)
    plot_rates(table, plots / "drawn_fill_round.png",
               title=f"{method.name}: its fill network before and after a round on drawn design scenes")
    summary = {"method": method.name, "network": network, "rollouts": rollouts, "suites": suites}
    publish("drawn_fill_round", cfg, summary, headline=HEADLINE, logged=HEADLINE,
            data_hash=digest_files([model_path(lab_models, network)]),
            artifacts=[out / "trials.csv", out / "rollouts.csv", plots / "drawn_fill_round.png",
                       plots / "drawn_fill_round.csv"])
    for g, s in suites.items():
        b, a, gain = s[method.name], s[AFTER], s["gain"]
        print(f"{g:14s} before {b['successes']}/{b['trials']} = {b['rate']:.2f}, after {a['successes']}/{a['trials']} = "
              f"{a['rate']:.2f} [{a['ci95'][0]:.2f}, {a['ci95'][1]:.2f}]; paired gain {gain['gain']:+.3f} "
              f"[{gain['ci95'][0]:+.3f}, {gain['ci95'][1]:+.3f}]")


if __name__ == "__main__":
    main()
