"""The fewest rules that pour (issue 38): the shipped fill-paced EHIL with each of its rules left
out in turn, every variant on the same trials of the design draw (scenes developers may look at,
never the report draw's), beside the method itself and the paper's EHIL. A rule is kept only
where leaving it out costs more than its interval: the paired 95 % interval of the drop in
success excludes zero."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ehil.evaluation.online import METHOD_COLORS, rate
from ehil.policy.methods import FillPacedEhil, get_method, use
from ehil.policy.rules import NEEDS

WITHOUT = "_without_"  # a variant's name: <method>_without_<rule>


def leave_one_out(method) -> dict[str, tuple[FillPacedEhil, tuple[str, ...]]]:
    """Rule -> (the method without it, every rule it lost): a rule that another needs before it
    (``lead_stop`` needs ``reckoned_stop``'s rate) goes with it. Each variant is made the one its
    name means in this process (``use``), so trial planning and the bundle carry it."""
    method = get_method(method)
    if not isinstance(method, FillPacedEhil):
        raise ValueError(f"method {method.name}: the rule ablation needs a fill-paced EHIL (a preset with rules)")
    config = method.config()
    variants = {}
    for rule in config["rules"]:
        gone = [rule]
        for r in gone:  # what needs a rule that goes, goes too (gone grows as it is read)
            gone += [k for k, (needed, _) in NEEDS.items() if needed == r and k in config["rules"] and k not in gone]
        rules = {k: v for k, v in config["rules"].items() if k not in gone}
        variant = FillPacedEhil(f"{method.name}{WITHOUT}{rule}", method.fill_network, rules)
        variants[rule] = (use(variant), tuple(gone))
    return variants


def paired_difference(a: np.ndarray, b: np.ndarray, resamples: int = 4000, seed: int = 0) -> dict:
    """The drop in success from ``a`` to ``b`` (0/1 outcomes of the same trials, in the same order)
    with a 95 % percentile interval from a seeded paired bootstrap over the trials."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.shape != b.shape or not len(a):
        raise ValueError(f"paired outcomes of {a.shape} and {b.shape} trials: expected the same trials, at least one")
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(a), (resamples, len(a)))
    drops = (a[idx] - b[idx]).mean(axis=1)
    lo, hi = np.percentile(drops, [2.5, 97.5])
    return {"drop": float(a.mean() - b.mean()), "ci95": [float(lo), float(hi)], "trials": int(len(a)),
            "only_with": int(((a == 1) & (b == 0)).sum()), "only_without": int(((a == 0) & (b == 1)).sum())}


def rule_costs(records: pd.DataFrame, method: str, variants: dict) -> dict:
    """Per rule: the variant's success, what leaving the rule out costs (paired on the same trials)
    and whether to keep it (the drop's interval above zero)."""
    key = ["scene", "seed"]
    full = records[records.method == method].set_index(key).sort_index()
    out = {}
    for rule, (variant, gone) in variants.items():
        v = records[records.method == variant.name].set_index(key).sort_index()
        if not full.index.equals(v.index):
            raise ValueError(f"rule {rule}: {variant.name} did not run {method}'s trials")
        diff = paired_difference(full.success.to_numpy(), v.success.to_numpy())
        out[rule] = {"method": variant.name, "left_out": list(gone), **rate(v.reset_index()), "cost": diff,
                     "keep": diff["ci95"][0] > 0}
    return out


def ablation_table(summary: dict) -> pd.DataFrame:
    """One row per method (the shipped one, each variant, the paper's EHIL): rate, n, interval,
    and for a variant the cost of its rule and the verdict (DVC plot, the note's table)."""
    rows = []
    for name, r in summary["methods"].items():
        rows.append({"method": name, "left_out": "", "successes": r["successes"], "trials": r["trials"],
                     "rate": r["rate"], "ci95_low": r["ci95"][0], "ci95_high": r["ci95"][1],
                     "cost": float("nan"), "cost_low": float("nan"), "cost_high": float("nan"), "keep": ""})
    for rule, r in summary["rules"].items():
        rows.append({"method": r["method"], "left_out": "+".join(r["left_out"]), "successes": r["successes"],
                     "trials": r["trials"], "rate": r["rate"], "ci95_low": r["ci95"][0], "ci95_high": r["ci95"][1],
                     "cost": r["cost"]["drop"], "cost_low": r["cost"]["ci95"][0], "cost_high": r["cost"]["ci95"][1],
                     "keep": "keep" if r["keep"] else "drop"})
    return pd.DataFrame(rows)


def plot_ablation(table: pd.DataFrame, out):
    """Success of each variant with its 95 % interval (a bar each), the shipped method's as a line."""
    from ehil.plotting import pyplot, save_figure

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(9, 0.42 * len(table) + 1.2))
    labels = [f"without {r.left_out}" if r.left_out else r.method for r in table.itertuples()]
    y = np.arange(len(table))[::-1]
    colors = [METHOD_COLORS.get(r.method, "grey") if not r.left_out else ("#2ca02c" if r.keep == "keep" else "#bbbbbb")
              for r in table.itertuples()]
    ax.barh(y, table.rate, xerr=[table.rate - table.ci95_low, table.ci95_high - table.rate], color=colors,
            error_kw={"elinewidth": 0.8, "alpha": 0.7})
    for yi, r in zip(y, table.itertuples()):
        ax.text(0.01, yi, f"{r.successes}/{r.trials}" + (f"   cost {r.cost:+.2f} [{r.cost_low:+.2f}, {r.cost_high:+.2f}]"
                                                          f" {r.keep}" if r.left_out else ""),
                va="center", fontsize=7, color="black")
    ax.set_yticks(y, labels, fontsize=8)
    ax.set_xlim(0, 1.02)
    ax.set_xlabel("success on the design draw (95 % Wilson interval); green: a rule worth keeping", fontsize=8)
    ax.grid(axis="x", alpha=0.3)
    return save_figure(fig, out)
