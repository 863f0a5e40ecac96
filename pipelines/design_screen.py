"""DVC stage `design_screen` (the laboratory's, research/dvc.yaml): candidates screened on both
design draws. The shipped method (evaluate.rule_ablation.method), each candidate preset
(laboratory.design_screen.candidates) and the paper's EHIL on the same trials of each design draw;
each candidate's paired gain over the shipped method per draw and whether it passes (a gain above
zero on one draw, a loss on none). The report draw and the paper's suites are never run here."""

import sys
from pathlib import Path

import pandas as pd
from omegaconf import OmegaConf

from ehil.config import load_params, paths
from ehil.evaluation.design_screen import plot_screen, screen, screen_table, screened_draws
from ehil.evaluation.online import evaluate_models, plan_trials, summarise
from ehil.policy.methods import configure, networks_of
from ehil.tracking import digest_files, publish
from ehil.vocabulary import model_path

# metrics/design_screen.json (`dvc metrics show metrics/design_screen.json`); per scene and failures
# in breakdowns/design_screen.json.
HEADLINE = ("draws.*.*.rate", "candidates.*.paired.*.gain", "candidates.*.passes")


def main() -> None:
    cfg = load_params(overrides=sys.argv[1:])
    configure(cfg)  # the config's method (with a run's overrides) in place of its preset file
    p, s = paths(cfg), cfg.laboratory.design_screen
    method, candidates, beside = str(s.method), [str(c) for c in s.candidates], [str(b) for b in s.beside]
    methods = [method, *candidates, *beside]
    trials = []
    for draw in screened_draws(s.draws):
        ev = OmegaConf.merge(cfg.evaluate, {"drawn": {"draw": draw, "scenes": s.scenes,
                                                      "trials_per_scene": s.trials_per_scene}, "videos_per_suite": 0})
        trials += plan_trials(ev, int(cfg.data.label.n_states), suites=("drawn",), methods=methods)
    out = Path(s.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    records, _, files = evaluate_models(cfg, p["models"], p["labels"], trials, methods)
    records.to_csv(out / "trials.csv", index=False)
    summary = {"scenes": int(s.scenes), "trials_per_scene": int(s.trials_per_scene),
               **screen(records, method, candidates, beside),
               "per_scene": {str(d): summarise(g)["drawn"] for d, g in records.groupby("case", sort=False)},
               "bundle_files_sha256": files}
    for d in summary["per_scene"].values():  # the per-scene rates and failures; the overall are in "draws"
        for m in d.values():
            m.pop("overall", None)
    plots = Path("plots")
    table = screen_table(summary, method)
    table.to_csv(plots / "design_screen.csv", index=False)
    plot_screen(table, plots / "design_screen.png")
    publish("design_screen", cfg, summary, headline=HEADLINE, logged=HEADLINE,
            data_hash=digest_files([model_path(p["models"], k) for k in networks_of(methods)]),
            artifacts=[out / "trials.csv", plots / "design_screen.png", plots / "design_screen.csv"])
    with pd.option_context("display.width", 160, "display.max_columns", 20):
        print(table.round(3).to_string(index=False))


if __name__ == "__main__":
    main()
