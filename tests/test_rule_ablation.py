"""The fewest rules that pour: each rule of the shipped method left out in turn, its cost paired
on the same trials, kept only where the cost's interval is above zero."""

import numpy as np
import pandas as pd
import pytest

from ehil.evaluation.rule_ablation import ablation_table, leave_one_out, paired_difference, rule_costs
from ehil.policy import methods
from ehil.policy.methods import get_method


@pytest.fixture(autouse=True)
def _variants_stay_in_the_test(monkeypatch):
    """leave_one_out makes its variants current in the process (methods.use); the next test's
    known_methods() must not list them."""
    monkeypatch.setattr(methods, "_CONFIGURED", dict(methods._CONFIGURED))


def test_each_rule_is_left_out_once_and_a_rule_that_needs_it_goes_with_it():
    shipped = get_method("ehil_fill_ends_pour")
    variants = leave_one_out("ehil_fill_ends_pour")
    assert list(variants) == [r.name for r in shipped.rules]
    for rule, (variant, gone) in variants.items():
        assert variant.name == f"ehil_fill_ends_pour_without_{rule}" and get_method(variant.name) is variant
        assert [r.name for r in variant.rules] == [r.name for r in shipped.rules if r.name not in gone]
        assert variant.fill_network == shipped.fill_network
        kept = {r.name: r for r in variant.rules}
        assert all(kept[r.name] == r for r in shipped.rules if r.name in kept)  # the others' settings as shipped
    assert variants["reckoned_stop"][1] == ("reckoned_stop", "lead_stop")  # lead_stop needs its rate
    fast = leave_one_out("ehil_fill_fast_stream")  # the candidate: fast_stream needs the band's rate too
    assert fast["reckoned_stop"][1] == ("reckoned_stop", "lead_stop", "fast_stream") and fast["fast_stream"][1] == (
        "fast_stream",)
    assert variants["lead_stop"][1] == ("lead_stop",)


def test_a_method_without_rules_is_refused():
    with pytest.raises(ValueError, match="method ehil: the rule ablation needs a fill-paced EHIL"):
        leave_one_out("ehil")


def test_the_paired_drop_and_its_interval():
    a = np.array([1] * 40 + [0] * 0)
    b = np.array([1] * 30 + [0] * 10)
    d = paired_difference(a, b)
    assert d["drop"] == pytest.approx(0.25) and d["only_with"] == 10 and d["only_without"] == 0
    assert 0 < d["ci95"][0] < 0.25 < d["ci95"][1] and d == paired_difference(a, b)  # seeded
    same = paired_difference(a, a)
    assert same["drop"] == 0 and same["ci95"] == [0.0, 0.0]
    swap = paired_difference(np.r_[np.ones(5), np.zeros(5)], np.r_[np.zeros(5), np.ones(5)])
    assert swap["drop"] == 0 and swap["ci95"][0] < 0 < swap["ci95"][1]  # as many won as lost: no cost
    with pytest.raises(ValueError, match="expected the same trials"):
        paired_difference(a, b[:5])


def test_a_rule_is_kept_only_where_leaving_it_out_costs_more_than_its_interval():
    variants = leave_one_out("ehil_fill_ends_pour")
    trials = [(2000 + s, 7000 + i) for s in range(10) for i in range(4)]
    rows = [{"method": "ehil_fill_ends_pour", "scene": s, "seed": t, "success": True} for s, t in trials]
    for rule, (v, _) in variants.items():
        lost = 20 if rule == "fill_stop" else 1  # leaving fill_stop out loses half the pours, the others one
        rows += [{"method": v.name, "scene": s, "seed": t, "success": k >= lost} for k, (s, t) in enumerate(trials)]
    records = pd.DataFrame(rows).sample(frac=1.0, random_state=0)  # the order trials finish in
    costs = rule_costs(records, "ehil_fill_ends_pour", variants)
    assert costs["fill_stop"]["keep"] and costs["fill_stop"]["cost"]["drop"] == pytest.approx(0.5)
    assert not any(c["keep"] for r, c in costs.items() if r != "fill_stop")
    summary = {"methods": {"ehil_fill_ends_pour": {"successes": 40, "trials": 40, "rate": 1.0, "ci95": [0.91, 1.0]}},
               "rules": costs}
    table = ablation_table(summary)
    assert len(table) == 1 + len(variants) and set(table.keep) == {"", "keep", "drop"}
    missing = records[~((records.method == variants["tilt_back"][0].name) & (records.scene == 2000))]
    with pytest.raises(ValueError, match="rule tilt_back: ehil_fill_ends_pour_without_tilt_back did not run"):
        rule_costs(missing, "ehil_fill_ends_pour", variants)
