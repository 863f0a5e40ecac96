"""A candidate screened on both design draws (issue 38): the shipped method, each candidate
preset and the paper's EHIL on the same trials of each design draw, every candidate paired trial
for trial with the shipped method. Two designs decided on the wide draw alone (``design``) gained
on the report draw and lost on the paper's own scenes; the draw within Tables I and II
(``design_tables``) showed one of those losses before any report trial ran. So a candidate
passes only where its paired gain's 95 % interval lies above zero on one design draw and below
zero on none. The report draw and the paper's suites are never run here."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ehil.evaluation.online import METHOD_COLORS, rate
from ehil.evaluation.rule_ablation import paired_difference
from ehil.vocabulary.scenes import draws


def screened_draws(names) -> list[str]:
    """The draws a screen runs on: design draws only, each once; the report draw is refused, as is
    a name no draw has (scenes.yaml's ``draws``)."""
    names = [str(n) for n in names]
    known = draws()
    for n in names:
        if n not in known:
            raise ValueError(f"laboratory.design_screen.draws: {n!r}; the draws are {', '.join(known)} "
                             "(ehil/vocabulary/scenes.yaml)")
        if n == "report":
            raise ValueError("laboratory.design_screen.draws: report; designs are decided on design draws, "
                             "the report draw is run only to report (issue 38)")
    if not names or len(set(names)) != len(names):
        raise ValueError(f"laboratory.design_screen.draws: {names}; one or more design draws, each once")
    return names


def passes(paired: dict[str, dict]) -> bool:
    """The screen's rule: a gain whose interval lies above zero on some draw, and none below zero."""
    return any(g["ci95"][0] > 0 for g in paired.values()) and not any(g["ci95"][1] < 0 for g in paired.values())


def screen(records: pd.DataFrame, method: str, candidates, beside=()) -> dict:
    """Per draw (a record's ``case``) each method's rate; per candidate and draw its paired gain
    over ``method`` (``gain``: the candidate's rate less the method's, its ``ci95``; ``only_with``:
    trials only the candidate poured, ``only_without``: only the method) and the verdict (``passes``)."""
    key = ["scene", "seed"]
    rates, paired = {}, {c: {} for c in candidates}
    for draw, d in records.groupby("case", sort=False):
        rates[str(draw)] = {m: rate(d[d.method == m]) for m in (method, *candidates, *beside)}
        base = d[d.method == method].set_index(key).sort_index()
        for c in candidates:
            cand = d[d.method == c].set_index(key).sort_index()
            if not len(base) or not base.index.equals(cand.index):
                raise ValueError(f"draw {draw}: {c} did not run {method}'s trials")
            g = paired_difference(cand.success.to_numpy(), base.success.to_numpy())
            paired[c][str(draw)] = {"gain": g.pop("drop"), **g}
    return {"draws": rates, "candidates": {c: {"paired": p, "passes": passes(p)} for c, p in paired.items()}}


def screen_table(summary: dict, method: str) -> pd.DataFrame:
    """One row per draw and method: rate, n, interval; a candidate's paired gain and verdict (DVC
    plot, the note's table)."""
    rows = []
    for draw, methods in summary["draws"].items():
        for m, r in methods.items():
            c = summary["candidates"].get(m)
            g = c["paired"][draw] if c else None
            rows.append({"draw": draw, "method": m, "successes": r["successes"], "trials": r["trials"],
                         "rate": r["rate"], "ci95_low": r["ci95"][0], "ci95_high": r["ci95"][1],
                         "gain": g["gain"] if g else np.nan, "gain_low": g["ci95"][0] if g else np.nan,
                         "gain_high": g["ci95"][1] if g else np.nan,
                         "verdict": ("passes" if c["passes"] else "fails") if c else ("shipped" if m == method else "")})
    return pd.DataFrame(rows)


def plot_screen(table: pd.DataFrame, out):
    """Per draw a panel: each method's success with its 95 % interval, a candidate's paired gain
    written beside its bar; the shipped method's rate as a line."""
    from ehil.plotting import pyplot, save_figure

    plt = pyplot()
    groups = list(table.groupby("draw", sort=False))
    fig, axes = plt.subplots(1, len(groups), figsize=(6 * len(groups), 0.5 * table.method.nunique() + 1.4),
                             squeeze=False)
    for ax, (draw, g) in zip(axes[0], groups):
        y = np.arange(len(g))[::-1]
        ax.barh(y, g.rate, xerr=[g.rate - g.ci95_low, g.ci95_high - g.rate],
                color=[METHOD_COLORS.get(m, "grey") for m in g.method], error_kw={"elinewidth": 0.8, "alpha": 0.7})
        shipped = g[g.verdict == "shipped"]
        if len(shipped):
            ax.axvline(float(shipped.rate.iloc[0]), color="black", lw=0.8, ls="--")
        for yi, r in zip(y, g.itertuples()):
            gain = f"   gain {r.gain:+.3f} [{r.gain_low:+.3f}, {r.gain_high:+.3f}] {r.verdict}" if np.isfinite(r.gain) else ""
            ax.text(0.01, yi, f"{r.successes}/{r.trials}{gain}", va="center", fontsize=7)
        ax.set_yticks(y, list(g.method), fontsize=8)
        ax.set_xlim(0, 1.02)
        ax.set_title(f"draw {draw}", fontsize=9)
        ax.set_xlabel("success (95 % Wilson interval); dashed: the shipped method", fontsize=8)
        ax.grid(axis="x", alpha=0.3)
    return save_figure(fig, out)
