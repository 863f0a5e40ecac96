"""The fewest rules that pour: each rule of the shipped method left out in turn, its cost paired
on the same trials, kept only where the cost's interval is above zero."""

import numpy as np
import pandas as pd
import pytest

from omegaconf import OmegaConf

from ehil.config import compose
from ehil.evaluation.online import drawn_scene_ids, plan_trials
from ehil.evaluation.rule_ablation import (PART_FULL, STEEP, ablation_table, leave_one_out, paired_difference,
                                           part_full_trials, rule_costs, source_critical_angle, steep_source_trials,
                                           verdicts)
from ehil.policy import methods
from ehil.policy.methods import get_method
from ehil.rollout.trial import mid_state_ml
from ehil.sim.scenes import get_scene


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
    rows = [{"method": "ehil_fill_ends_pour", "case": "design", "scene": s, "seed": t, "success": True}
            for s, t in trials]
    for rule, (v, _) in variants.items():
        lost = 20 if rule == "fill_stop" else 1  # leaving fill_stop out loses half the pours, the others one
        rows += [{"method": v.name, "case": "design", "scene": s, "seed": t, "success": k >= lost}
                 for k, (s, t) in enumerate(trials)]
    records = pd.DataFrame(rows).sample(frac=1.0, random_state=0)  # the order trials finish in
    costs = rule_costs(records, "ehil_fill_ends_pour", variants)
    assert costs["fill_stop"]["keep"] and costs["fill_stop"]["cost"]["drop"] == pytest.approx(0.5)
    assert not any(c["keep"] for r, c in costs.items() if r != "fill_stop")
    summary = {"methods": {"ehil_fill_ends_pour": {"successes": 40, "trials": 40, "rate": 1.0, "ci95": [0.91, 1.0]}},
               "rules": costs}
    table = ablation_table(summary)
    assert len(table) == 1 + len(variants) and set(table.keep) == {"", "keep", "drop"}
    assert set(table.pours) == {"from empty"} and list(table.keep) == list(table.verdict)
    # Pours that start part-full: tilt_back costs half of them and nothing of the pours from empty
    part = records.assign(case="A2", success=True)
    part.loc[part.method == variants["tilt_back"][0].name, "success"] = np.arange(len(trials)) % 2 == 0
    summary[PART_FULL] = {"methods": summary["methods"], "rules": rule_costs(part, "ehil_fill_ends_pour", variants)}
    keep = verdicts(summary)
    assert keep["tilt_back"] and keep["fill_stop"] and sum(keep.values()) == 2  # kept where either costs
    both = ablation_table(summary)
    assert len(both) == 2 * len(table) and set(both.pours) == {"from empty", "part-full"}
    tilt = both[both.left_out == "tilt_back"].set_index("pours")
    assert tilt.keep.to_dict() == {"from empty": "drop", "part-full": "keep"} and set(tilt.verdict) == {"keep"}
    # Steep sources: a rule that only they ask for (thin_stream here) is kept too, and the table has their rows
    steep = records.assign(case="design", success=True)
    steep.loc[steep.method == variants["thin_stream"][0].name, "success"] = np.arange(len(trials)) % 2 == 0
    summary[STEEP] = {"methods": summary["methods"], "rules": rule_costs(steep, "ehil_fill_ends_pour", variants)}
    keep = verdicts(summary)
    assert keep["thin_stream"] and keep["tilt_back"] and keep["fill_stop"] and sum(keep.values()) == 3
    three = ablation_table(summary)
    assert len(three) == 3 * len(table) and list(three.pours.unique()) == ["from empty", "part-full", "steep source"]
    thin = three[three.left_out == "thin_stream"].set_index("pours")
    assert thin.keep.to_dict() == {"from empty": "drop", "part-full": "drop", "steep source": "keep"}
    missing = records[~((records.method == variants["tilt_back"][0].name) & (records.scene == 2000))]
    with pytest.raises(ValueError, match="rule tilt_back: ehil_fill_ends_pour_without_tilt_back did not run"):
        rule_costs(missing, "ehil_fill_ends_pour", variants)


def test_pours_that_start_part_full_are_table_ivs_situations_on_the_design_scenes_on_seeds_of_their_own():
    cfg = compose()
    a, n = cfg.evaluate.rule_ablation, int(cfg.data.label.n_states)
    ev = OmegaConf.merge(cfg.evaluate, {"drawn": {"draw": a.draw, "scenes": a.scenes, "trials_per_scene": a.trials_per_scene}})
    scenes = drawn_scene_ids(ev.drawn)
    methods = ["ehil_fill_ends_pour", "ehil"]
    part = part_full_trials(a.part_full, scenes, int(ev.seed), methods, n)
    assert len(part) == len(scenes) * len(a.part_full) * len(methods) and {t.suite for t in part} == {PART_FULL}
    for t in part:  # every method on the same trials
        assert sum(u.scene == t.scene and u.seed == t.seed and u.case == t.case for u in part) == len(methods)
    assert len({t.seed for t in part}) == len(scenes) * len(a.part_full)
    k = {s: get_scene(s).container.capacity * 1e6 / n for s in scenes}
    a2 = [t for t in part if t.case == "A2"]
    assert all(t.initial_fill_ml == pytest.approx(mid_state_ml(2, k[t.scene])) and not t.additions for t in a2)
    b23 = [t for t in part if t.case == "B23"]
    assert all(len(t.additions) == 1 and t.additions[0].kind == "drink" and t.additions[0].volume_ml == pytest.approx(
        k[t.scene]) for t in b23)
    # their world seeds are no pour from empty's of the design draw, nor any report or catalogue suite's trial
    others = plan_trials(ev, n, suites=("drawn",), methods=methods)
    others += plan_trials(cfg.evaluate, n, methods=methods)
    assert not {t.seed for t in part} & {t.seed for t in others}


@pytest.mark.parametrize("situations, message", [
    ([], r"evaluate.rule_ablation.part_full: 0 situations; 1-30"),
    ([{"case": "A2", "initial_state": 2}, {"case": "A2", "initial_state": 3}], r"each situation needs a case of its own"),
    ([{"initial_state": 2}], r"each situation needs a case of its own"),
    ([{"case": "B", "kind": "drink", "k1": 2}], r"needs initial_state \(Situation A\) or kind, k1 and k2"),
])
def test_a_part_full_situation_that_says_too_little_is_refused(situations, message):
    with pytest.raises(ValueError, match=message):
        part_full_trials(OmegaConf.create(situations), [1000], 50000, ["ehil"], 5)


def test_a_sources_critical_angle_is_the_worlds_and_a_catalogue_scene_has_none():
    from ehil.sim.world import PouringWorld

    w = PouringWorld(render=False)
    for scene in (1001, 1285, 1764):
        w.reset(scene, seed=7)
        assert source_critical_angle(scene) == pytest.approx(w.cup.critical_angle(w.source), abs=1e-12)
    with pytest.raises(ValueError, match="scene 17: its source's fill is the world's draw per trial"):
        source_critical_angle(17)


def test_steep_sources_are_design_scenes_that_pour_only_far_over_on_seeds_of_their_own():
    cfg = compose()
    a, n = cfg.evaluate.rule_ablation, int(cfg.data.label.n_states)
    methods = ["ehil_fill_ends_pour", "ehil"]
    steep = steep_source_trials(a.steep_source, str(a.draw), int(cfg.evaluate.seed), methods)
    scenes = sorted({t.scene for t in steep})
    c = a.steep_source
    assert scenes and all(int(c.first) <= s <= int(c.last) for s in scenes) and {t.suite for t in steep} == {STEEP}
    assert all(source_critical_angle(s) > float(c.above_rad) for s in scenes)
    assert not [s for s in range(int(c.first), int(c.last) + 1) if s not in scenes and source_critical_angle(s) > c.above_rad]
    assert len(steep) == len(scenes) * int(c.pours) * len(methods)
    for t in steep:  # every method on the same trials
        assert sum(u.scene == t.scene and u.seed == t.seed for u in steep) == len(methods)
    # no seed of the draw's pours from empty or part-full, of any suite, or of the rounds' scenes
    ev = OmegaConf.merge(cfg.evaluate, {"drawn": {"draw": a.draw, "scenes": a.scenes, "trials_per_scene": a.trials_per_scene}})
    first = drawn_scene_ids(ev.drawn)
    others = plan_trials(ev, n, suites=("drawn",), methods=methods) + plan_trials(cfg.evaluate, n, methods=methods)
    others += part_full_trials(a.part_full, first, int(ev.seed), methods, n)
    assert not {t.seed for t in steep} & {t.seed for t in others} and not set(scenes) & set(first)
    from ehil.evaluation.aggregate import ROUNDS, round_scenes

    poured = {s for spec in [cfg.train[n].rollouts.scenes for n in ROUNDS.values()]
              + [cfg.laboratory.drawn_fill_round.rollouts.scenes] for s in round_scenes(spec, int(a.scenes), "x")}
    assert not set(scenes) & poured  # no round of aggregation pours them, the laboratory's included
    for bad, message in (({"first": 990}, "must lie in the design draw's band 1000-1999"), ({"pours": 0}, "pours in 1-49"),
                         ({"above_rad": 1.5}, "no scene in 1260-1999 has a source")):
        with pytest.raises(ValueError, match=message):
            steep_source_trials(OmegaConf.merge(c, bad), "design", 0, methods)
