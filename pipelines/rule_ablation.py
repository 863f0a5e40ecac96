"""DVC stage `rule_ablation` (the laboratory's, research/dvc.yaml): the fewest rules that pour.
The method (evaluate.rule_ablation.method, the shipped preset) with each of its rules left out in
turn, every variant on the same trials of the design draw, beside the method and the paper's EHIL,
on the same scenes started part-full (evaluate.rule_ablation.part_full: Table IV's situations), and
on other design scenes whose source pours only far over (evaluate.rule_ablation.steep_source); what
leaving each rule out costs on each kind of pour, with its paired 95 % interval, and whether to
keep it (a cost beyond its interval on any)."""

import sys
from pathlib import Path

from omegaconf import OmegaConf

from ehil.config import load_params, paths
from ehil.evaluation.online import drawn_scene_ids, evaluate_models, plan_trials, rate, summarise
from ehil.evaluation.rule_ablation import (PART_FULL, STEEP, ablation_table, leave_one_out, part_full_trials,
                                           plot_ablation, rule_costs, steep_source_trials, verdicts)
from ehil.policy.methods import configure, networks_of
from ehil.tracking import digest_files, publish
from ehil.vocabulary import model_path

# metrics/rule_ablation.json (`dvc metrics show metrics/rule_ablation.json`); per scene and failures in
# breakdowns/rule_ablation.json.
HEADLINE = ("methods.*.rate", "rules.*.rate", "rules.*.cost.drop", "rules.*.keep", "part_full.rules.*.cost.drop",
            "steep_source.rules.*.cost.drop", "keep.*")


def main() -> None:
    cfg = load_params(overrides=sys.argv[1:])
    configure(cfg)  # the config's method (with a run's overrides) in place of its preset file
    p, a = paths(cfg), cfg.evaluate.rule_ablation
    if str(a.draw) == "report":
        raise SystemExit("evaluate.rule_ablation.draw: report; rules are chosen on the design draw, the report "
                         "draw is run only to report (issue 38)")
    variants = leave_one_out(str(a.method))
    methods = [str(a.method), *(v.name for v, _ in variants.values()), *map(str, a.beside)]
    ev = OmegaConf.merge(cfg.evaluate, {"drawn": {"draw": a.draw, "scenes": a.scenes,
                                                  "trials_per_scene": a.trials_per_scene}, "videos_per_suite": 0})
    n_states = int(cfg.data.label.n_states)
    trials = plan_trials(ev, n_states, suites=("drawn",), methods=methods)
    trials += part_full_trials(a.part_full, drawn_scene_ids(ev.drawn), int(ev.seed), methods, n_states)
    trials += steep_source_trials(a.steep_source, str(a.draw), int(ev.seed), methods)
    out = Path(a.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    records, _, files = evaluate_models(cfg, p["models"], p["labels"], trials, methods)
    records.to_csv(out / "trials.csv", index=False)
    drawn, part, steep = summarise(records)["drawn"], records[records.suite == PART_FULL], records[records.suite == STEEP]
    summary = {"draw": str(a.draw), "scenes": int(a.scenes), "trials_per_scene": int(a.trials_per_scene),
               "methods": {m: drawn[m]["overall"] for m in (str(a.method), *map(str, a.beside))},
               "rules": rule_costs(records[records.suite == "drawn"], str(a.method), variants),
               PART_FULL: {"situations": OmegaConf.to_container(a.part_full),
                           "methods": {m: rate(part[part.method == m]) for m in (str(a.method), *map(str, a.beside))},
                           "rules": rule_costs(part, str(a.method), variants)},
               STEEP: {**OmegaConf.to_container(a.steep_source), "scenes": sorted(int(x) for x in set(steep.scene)),
                       "methods": {m: rate(steep[steep.method == m]) for m in (str(a.method), *map(str, a.beside))},
                       "rules": rule_costs(steep, str(a.method), variants)},
               "per_scene": {m: drawn[m]["per_scene"] for m in methods}, "failures": {m: drawn[m]["failures"] for m in methods},
               "bundle_files_sha256": files}
    summary["keep"] = verdicts(summary)
    plots = Path("plots")
    table = ablation_table(summary)
    table.to_csv(plots / "rule_ablation.csv", index=False)
    plot_ablation(table, plots / "rule_ablation.png")
    publish("rule_ablation", cfg, summary, headline=HEADLINE, logged=HEADLINE,
            data_hash=digest_files([model_path(p["models"], k) for k in networks_of(methods)]),
            artifacts=[out / "trials.csv", plots / "rule_ablation.png", plots / "rule_ablation.csv"])
    for r in table.itertuples():
        what = f"without {r.left_out}" if r.left_out else r.method
        cost = f"  cost {r.cost:+.3f} [{r.cost_low:+.3f}, {r.cost_high:+.3f}] {r.keep}" if r.left_out else ""
        print(f"{r.pours:10s} {what:32s} {r.successes}/{r.trials} = {r.rate:.2f} [{r.ci95_low:.2f}, {r.ci95_high:.2f}]"
              f"{cost}" + (f", verdict {r.verdict}" if r.left_out else ""))


if __name__ == "__main__":
    main()
