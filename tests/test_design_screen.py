"""A candidate screened on both design draws: paired with the shipped method on the same trials of
each, passing only with a gain above zero on one draw and a loss on none; the report draw refused."""

import numpy as np
import pandas as pd
import pytest

from ehil.config import compose
from ehil.evaluation.design_screen import passes, plot_screen, screen, screen_table, screened_draws
from ehil.policy.methods import known_methods
from ehil.vocabulary.scenes import draws, within_catalogue

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]


def _gain(lo, hi):
    return {"gain": (lo + hi) / 2, "ci95": [lo, hi], "trials": 160}


@pytest.mark.parametrize("gains, verdict", [
    ({"design": _gain(0.02, 0.14), "design_tables": _gain(-0.03, 0.03)}, True),  # a gain, no loss
    ({"design": _gain(0.02, 0.14), "design_tables": _gain(-0.13, -0.02)}, False),  # fast_stream's: a loss
    ({"design": _gain(-0.01, 0.09), "design_tables": _gain(-0.03, 0.03)}, False),  # no gain anywhere
    ({"design": _gain(0.0, 0.09)}, False),  # an interval that touches zero is no gain
])
def test_a_candidate_passes_with_a_gain_on_one_draw_and_a_loss_on_none(gains, verdict):
    assert passes(gains) is verdict


def _records(outcomes: dict) -> pd.DataFrame:
    """Trials of each draw (case) for each method, 0/1 outcomes in the same trial order."""
    rows = []
    for (draw, method), wins in outcomes.items():
        for i, w in enumerate(wins):
            rows.append({"suite": "drawn", "case": draw, "scene": 1000 + i // 4 if draw == "design" else 3000 + i // 4,
                         "seed": i, "method": method, "success": bool(w)})
    return pd.DataFrame(rows)


def test_the_screen_pairs_each_candidate_with_the_shipped_method_draw_by_draw(tmp_path):
    rng = np.random.default_rng(0)
    base_d, base_t = rng.random(80) < 0.8, rng.random(80) < 0.9
    gain_d = base_d | (rng.random(80) < 0.6)  # gains on the wide draw ...
    loss_t = base_t & (rng.random(80) < 0.6)  # ... and loses within the tables
    records = _records({("design", "shipped"): base_d, ("design", "cand"): gain_d, ("design", "ehil"): base_d & False,
                        ("design_tables", "shipped"): base_t, ("design_tables", "cand"): loss_t,
                        ("design_tables", "ehil"): base_t})
    s = screen(records, "shipped", ["cand"], ["ehil"])
    assert list(s["draws"]) == ["design", "design_tables"]
    assert s["draws"]["design"]["cand"]["successes"] == int(gain_d.sum())
    g = s["candidates"]["cand"]["paired"]
    assert g["design"]["gain"] == pytest.approx(gain_d.mean() - base_d.mean()) and g["design"]["ci95"][0] > 0
    assert g["design"]["only_with"] == int((gain_d & ~base_d).sum()) and g["design"]["only_without"] == 0
    assert g["design_tables"]["ci95"][1] < 0 and s["candidates"]["cand"]["passes"] is False
    table = screen_table(s, "shipped")
    assert len(table) == 6 and set(table.verdict) == {"shipped", "fails", ""}
    assert np.isnan(table[table.method == "ehil"].gain).all()
    assert plot_screen(table, tmp_path / "screen.png").stat().st_size > 10_000
    shuffled = records[~((records.method == "cand") & (records.case == "design") & (records.seed == 0))]
    with pytest.raises(ValueError, match="draw design: cand did not run shipped's trials"):
        screen(shuffled, "shipped", ["cand"])


@pytest.mark.parametrize("names, message", [
    (["design", "report"], "laboratory.design_screen.draws: report; designs are decided on design draws"),
    (["design", "holdout"], "laboratory.design_screen.draws: 'holdout'; the draws are design, report, design_tables"),
    (["design", "design"], r"one or more design draws, each once"),
    ([], r"one or more design draws"),
])
def test_the_report_draw_and_a_draw_that_does_not_exist_are_refused(names, message):
    with pytest.raises(ValueError, match=message):
        screened_draws(names)


def test_the_stages_settings_name_design_draws_and_known_presets():
    cfg = compose([], config_dir=ROOT / "conf")
    s = cfg.laboratory.design_screen
    assert screened_draws(s.draws) == ["design", "design_tables"] and within_catalogue("design_tables")
    assert not within_catalogue("design") and not within_catalogue("report") and "design_tables" in draws()
    assert set(s.candidates) <= set(known_methods(ROOT / "conf")) and s.method == cfg.evaluate.rule_ablation.method
    assert s.method not in s.candidates and s.scenes == cfg.evaluate.rule_ablation.scenes
