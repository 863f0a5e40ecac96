"""The fewest rules that pour (issue 38): the shipped fill-paced EHIL with each of its rules left
out in turn, every variant on the same trials of the design draw (scenes developers may look at,
never the report draw's), beside the method itself and the paper's EHIL. The draw pours into
empty containers; the same scenes also start pours part-full, in Table IV's situations
(``part_full_trials``), where a rule may earn its place that pours from empty never ask for
(``tilt_back`` did); and other design scenes whose source holds so little drink that it pours only
above approaching's highest demonstrated tilt (``steep_source_trials``), which the draw's first
scenes lack and ``tilt_on`` is for. A rule is kept only where leaving it out costs more than its
interval (the paired 95 % interval of the drop in success excludes zero) on any kind of pour."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ehil.evaluation.online import METHOD_COLORS, rate, situation_trial
from ehil.policy.methods import FillPacedEhil, get_method, use
from ehil.policy.rules import NEEDS
from ehil.rollout.trial import Trial
from ehil.sim.scenes import get_scene
from ehil.sim.world import SourceCup
from ehil.vocabulary.scenes import draws

WITHOUT = "_without_"  # a variant's name: <method>_without_<rule>
PART_FULL = "part_full"  # the suite of the design scenes' pours that start part-full
STEEP = "steep_source"  # the suite of the design scenes whose source pours only far over
KINDS = {"from empty": None, "part-full": PART_FULL, "steep source": STEEP}  # a kind of pour -> its summary's key
# world seeds seed + 100 s + 50 + j for situation j: the adaptability suite's offsets, which no pour from empty uses
FIRST_OFFSET, LAST_OFFSET = 50, 79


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


def part_full_trials(situations, scenes, base_seed: int, methods, n_states: int) -> list:
    """One pour per scene and situation (Table IV's kinds, without their scenes: ``situation_trial``),
    every method on the same trials, each situation on world seed ``base_seed + 100 scene + 50 + j``."""
    situations = list(situations)
    if not situations or len(situations) > LAST_OFFSET - FIRST_OFFSET + 1:
        raise ValueError(f"evaluate.rule_ablation.part_full: {len(situations)} situations; 1-"
                         f"{LAST_OFFSET - FIRST_OFFSET + 1} (world seeds +{FIRST_OFFSET}..+{LAST_OFFSET} of each scene)")
    cases = [str(c.get("case", "")) for c in situations]
    if "" in cases or len(set(cases)) != len(cases):
        raise ValueError(f"evaluate.rule_ablation.part_full: cases {cases}; each situation needs a case of its own")
    return [situation_trial(PART_FULL, c, scene, base_seed + 100 * int(scene) + FIRST_OFFSET + j, m, n_states)
            for scene in scenes for j, c in enumerate(situations) for m in methods]


def source_critical_angle(scene: int) -> float:
    """The tilt (rad) at which a drawn scene's source cup, filled as the world fills it (the scene's
    ``source_ratio`` times the target's capacity, at most 0.92 of the cup: ``PouringWorld.reset``),
    starts to pour."""
    s = get_scene(int(scene))
    if s.source_ratio is None:
        raise ValueError(f"scene {scene}: its source's fill is the world's draw per trial (a catalogue scene or a draw "
                         "within the catalogue), not the scene's")
    cup = SourceCup()
    return cup.critical_angle(min(s.container.capacity * s.source_ratio, 0.92 * cup.capacity))


def steep_source_trials(c, draw: str, base_seed: int, methods) -> list:
    """``c.pours`` pours from empty on each scene of the design draw from ``c.first`` to ``c.last``
    whose source starts to pour only above ``c.above_rad`` (``source_critical_angle``), every method on
    the same trials, on world seeds ``base_seed + 100 scene + i`` (the draw's own). The draw's first
    scenes hold no such source, so a rule for it would earn its place on no other trial."""
    band = draws()[str(draw)]
    first, last, pours, above = int(c.first), int(c.last), int(c.pours), float(c.above_rad)
    if not (band.start <= first <= last < band.stop) or not 0 < pours <= 49:
        raise ValueError(f"evaluate.rule_ablation.steep_source: scenes {first}-{last} and {pours} pours; the scenes must "
                         f"lie in the {draw} draw's band {band.start}-{band.stop - 1} and pours in 1-49 (world seeds "
                         f"+0..+49 of each scene)")
    scenes = [s for s in range(first, last + 1) if source_critical_angle(s) > above]
    if not scenes:
        raise ValueError(f"evaluate.rule_ablation.steep_source: no scene in {first}-{last} has a source that starts to "
                         f"pour above {above} rad")
    return [Trial(STEEP, str(draw), s, base_seed + 100 * s + i, m) for s in scenes for i in range(pours) for m in methods]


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
    key = ["case", "scene", "seed"]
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


def verdicts(summary: dict) -> dict[str, bool]:
    """Rule -> keep it: leaving it out costs more than its interval on pours from empty
    (``rules``), on pours that start part-full (``part_full.rules``) or on steep sources
    (``steep_source.rules``), where they ran."""
    others = [summary.get(k, {}).get("rules", {}) for k in KINDS.values() if k]
    return {rule: bool(r["keep"] or any(o.get(rule, {}).get("keep", False) for o in others))
            for rule, r in summary["rules"].items()}


def ablation_table(summary: dict) -> pd.DataFrame:
    """One row per kind of pour (``pours``: from empty, part-full, steep source) and method (the shipped one, each
    variant, the paper's EHIL): rate, n, interval; for a variant the cost of its rule on those pours,
    whether that alone keeps it (``keep``) and the rule's verdict on both (``verdict``; DVC plot,
    the note's table)."""
    rows, verdict = [], verdicts(summary)
    sets = [(kind, summary if key is None else summary[key]) for kind, key in KINDS.items() if key is None or key in summary]
    for pours, d in sets:
        for name, r in d["methods"].items():
            rows.append({"pours": pours, "method": name, "left_out": "", "successes": r["successes"],
                         "trials": r["trials"], "rate": r["rate"], "ci95_low": r["ci95"][0], "ci95_high": r["ci95"][1],
                         "cost": float("nan"), "cost_low": float("nan"), "cost_high": float("nan"), "keep": "",
                         "verdict": ""})
        for rule, r in d["rules"].items():
            rows.append({"pours": pours, "method": r["method"], "left_out": "+".join(r["left_out"]),
                         "successes": r["successes"], "trials": r["trials"], "rate": r["rate"],
                         "ci95_low": r["ci95"][0], "ci95_high": r["ci95"][1], "cost": r["cost"]["drop"],
                         "cost_low": r["cost"]["ci95"][0], "cost_high": r["cost"]["ci95"][1],
                         "keep": "keep" if r["keep"] else "drop", "verdict": "keep" if verdict[rule] else "drop"})
    return pd.DataFrame(rows)


def plot_ablation(table: pd.DataFrame, out):
    """Success of each variant with its 95 % interval (a bar each), the shipped method's as a line."""
    from ehil.plotting import pyplot, save_figure

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(9, 0.42 * len(table) + 1.2))
    labels = [(f"without {r.left_out}" if r.left_out else r.method) + f" ({r.pours})" for r in table.itertuples()]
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
    ax.set_xlabel("success on the design draw's scenes (95 % Wilson interval); green: a rule worth keeping "
                  "on those pours", fontsize=8)
    ax.grid(axis="x", alpha=0.3)
    return save_figure(fig, out)
