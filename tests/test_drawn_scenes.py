"""Scenes nobody designed for (issue 38): drawn from stated ranges, a scene's id its seed, a design
draw and a report draw that never share a scene, a draw seed or a world seed."""

import numpy as np
import pytest
from omegaconf import OmegaConf

from ehil.config import compose
from ehil.evaluation.online import drawn_scene_ids, plan_trials
from ehil.sim.geometry import ML
from ehil.sim.record import plan_demonstrations, run_teleop
from ehil.sim.render import CONTAINER_COLORS, bgr
from ehil.sim.scenes import draw_scene, get_scene
from ehil.sim.world import PouringWorld
from ehil.vocabulary.scenes import catalogue, catalogue_ranges, draw_of, draws, ranges, within_catalogue

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]


def test_a_drawn_scene_is_its_id_and_lies_in_the_stated_ranges():
    r = ranges()
    scenes = [draw_scene(i) for i in draws()["report"][:200]]
    assert draw_scene.__wrapped__(2000) == scenes[0]  # the same id, the same scene, uncached
    assert {s.shape for s in scenes} == set(r["shapes"]) and {s.drink for s in scenes} == set(r["drinks"])
    for s in scenes:
        assert s.split == "report" and draw_of(s.id) == "report"
        for k, (lo, hi) in r["dims_cm"][s.shape].items():
            assert lo <= s.dims_cm[k] <= hi, (s.id, k)
        assert r["source_ratio"][0] <= s.source_ratio <= r["source_ratio"][1]
        assert s.color.startswith("#") and s.drink_color.startswith("#")
        cap = s.capacity_ml
        assert s.size == ("small" if cap < 100 else "medium" if cap <= 150 else "big")
    # the ranges cover and exceed Tables I and II: the catalogue's dimensions lie strictly inside
    for e in catalogue().values():
        for k, v in e["dims_cm"].items():
            lo, hi = r["dims_cm"][e["shape"]][k]
            assert lo < v < hi, (e["id"], k)
    caps = [s.capacity_ml for s in scenes]
    table = [get_scene(i).capacity_ml for i in catalogue()]
    assert min(caps) < min(table) and max(caps) > max(table)


def test_a_scene_drawn_within_the_tables_is_made_of_what_the_catalogue_has():
    """design_tables: each dimension within the catalogue's range for its shape, a colour and a
    (drink, drink colour) the catalogue names, the source drawn per trial as a catalogue scene's."""
    entries = list(catalogue().values())
    r = catalogue_ranges()
    assert r["dims_cm"]["bowl"]["rim_radius"] == [4.3, 4.7] and r["dims_cm"]["cylinder"]["height"] == [5.49, 6.26]
    scenes = [draw_scene(i) for i in draws()["design_tables"][:300]]
    assert draw_scene.__wrapped__(3000) == scenes[0]
    pairs = {(e["drink"], e["drink_color"]) for e in entries}
    assert {(s.drink, s.drink_color) for s in scenes} == pairs and {s.color for s in scenes} == {e["color"] for e in entries}
    assert {s.shape for s in scenes} == {"bowl", "cone", "cylinder"}
    for s in scenes:
        assert s.split == "design_tables" and s.source_ratio is None
        for k, (lo, hi) in r["dims_cm"][s.shape].items():
            assert lo <= s.dims_cm[k] <= hi, (s.id, k)
        assert s.size == {"bowl": "small", "cone": "medium", "cylinder": "big"}[s.shape]  # as in the tables
    w = PouringWorld(resolution=(160, 120))
    w.reset(3001, seed=3)  # the world draws the source as for a catalogue scene: 1.5-1.8 of the capacity
    cap, cup = w.target.capacity, 0.92 * w.cup.capacity
    assert min(1.5 * cap, cup) - 1e-9 <= w.source <= min(1.8 * cap, cup) + 1e-9


def test_a_draw_within_something_other_than_the_catalogue_is_refused(monkeypatch):
    from ehil.vocabulary import scenes as vocabulary

    doc = {**vocabulary._document(), "draws": {"design": {"first": 1000, "last": 1999, "within": "kitchen"}}}
    monkeypatch.setattr(vocabulary, "_document", lambda: doc)
    with pytest.raises(ValueError, match="scenes.yaml: draws.design.within: 'kitchen'; the one choice is catalogue"):
        within_catalogue("design")


def test_an_id_in_no_draw_is_refused_naming_the_bands():
    with pytest.raises(KeyError, match=r"unknown scene 500: .*design 1000-1999, report 2000-2999"):
        get_scene(500)
    with pytest.raises(KeyError, match="in no draw's band"):
        draw_scene(17)


def _evaluate(**drawn):
    cfg = compose([], config_dir=ROOT / "conf")
    ev = cfg.evaluate
    if drawn:
        ev = OmegaConf.merge(ev, {"drawn": drawn})
    return ev, int(cfg.data.label.n_states)


def test_design_and_report_trials_never_share_a_scene_or_a_seed():
    """The report draw's trials (evaluate_online's suite) against the design draw's (the laboratory's),
    and both against every catalogue suite's: scene ids, draw seeds (the ids) and world seeds apart."""
    ev, n = _evaluate()
    methods = ("ehil", "bc", "ehil_fill_tilt_on")
    report = [t for t in plan_trials(ev, n, methods=methods) if t.suite == "drawn"]
    assert len({(t.scene, t.seed) for t in report}) == 40 * 4 and {t.case for t in report} == {"report"}
    assert len(report) == 40 * 4 * len(methods)
    design = []
    for draw in ("design", "design_tables"):  # every design draw, each against the report's
        ev_design, _ = _evaluate(draw=draw, scenes=len(draws()[draw]), trials_per_scene=100)
        design += [t for t in plan_trials(ev_design, n, methods=methods) if t.suite == "drawn"]
    assert {t.case for t in design} == {"design", "design_tables"}
    assert len({t.seed for t in design}) == len({(t.scene, t.seed) for t in design})  # nor with each other
    assert not {t.scene for t in design} & {t.scene for t in report}
    assert not {t.seed for t in design} & {t.seed for t in report}
    catalogue_trials = [t for t in plan_trials(ev, n, methods=methods) if t.suite != "drawn"]
    catalogue_trials += [t for t in plan_trials(ev, n, suites=("lambda",), methods=methods)]
    assert not {t.seed for t in catalogue_trials} & ({t.seed for t in design} | {t.seed for t in report})
    assert all(draw_of(t.scene) is None for t in catalogue_trials)


@pytest.mark.parametrize("drawn, message", [
    ({"draw": "holdout"}, r"evaluate.drawn.draw: 'holdout'; the draws are design, report"),
    ({"scenes": 1001}, r"evaluate.drawn.scenes: 1001; 1-1000 \(the report draw's band 2000-2999\)"),
    ({"scenes": 0}, r"evaluate.drawn.scenes: 0"),
    ({"trials_per_scene": 101}, r"evaluate.drawn.trials_per_scene: 101; 1-100"),
])
def test_a_draw_that_would_leave_its_band_is_refused(drawn, message):
    ev, _ = _evaluate(**drawn)
    with pytest.raises(ValueError, match=message):
        drawn_scene_ids(ev.drawn)


def test_a_colour_is_a_catalogue_name_or_hex_and_nothing_else():
    assert bgr("#102030", CONTAINER_COLORS) == (0x30, 0x20, 0x10)
    assert bgr("pink", CONTAINER_COLORS) == CONTAINER_COLORS["pink"]
    with pytest.raises(ValueError, match="colour 'mauve': neither a catalogue colour"):
        bgr("mauve", CONTAINER_COLORS)


def test_the_world_builds_a_drawn_scene_with_its_colour_and_source_and_the_operator_pours_it():
    scene = draw_scene(1002)  # a design scene: tests may look at it
    w = PouringWorld(resolution=(160, 120))
    w.reset(scene.id, seed=3)
    assert w.source == pytest.approx(min(scene.source_ratio * w.target.capacity, 0.92 * w.cup.capacity))
    frame = w._renderer.render().astype(int)
    container = np.array(bgr(scene.color, CONTAINER_COLORS))
    # some pixels of the picture are the drawn container's colour (lit and noisy: within 40 a channel)
    assert (np.abs(frame - container).max(axis=2) < 40).sum() > 50
    spec = plan_demonstrations(7, [scene.id], 1, [], 0, 3)[0]
    for _ in run_teleop(w, spec):
        pass
    out = w.outcome()
    assert out["success"], out
    assert out["final_ml"] >= 0.8 * scene.capacity_ml and out["capacity_ml"] == pytest.approx(scene.capacity_ml)
    assert scene.capacity_ml == pytest.approx(w.target.capacity / ML)


def test_a_recording_of_a_drawn_scene_is_ingested_like_a_listed_one(tmp_path):
    """The episode validator knows the draws' ids (a drawn scene's recording names its id), and
    names the known ids as runs when it refuses one."""
    from ehil.data.ingest import ingest
    from ehil.sim.record import DemoSpec, record_demonstration
    from ehil.vocabulary import episode_format as fmt
    from ehil.vocabulary.scenes import id_ranges, scene_ids

    assert id_ranges(scene_ids()) == "1-34, 1000-3999" and id_ranges([3, 1, 2, 7]) == "1-3, 7"
    spec = DemoSpec("drawn_demo", 1002, 5, "operator0", 11)
    record_demonstration(spec, tmp_path / "episodes", (160, 120))
    assert not fmt.validate_episode(tmp_path / "episodes" / "drawn_demo", known_scenes=scene_ids()).problems
    result = ingest(tmp_path / "episodes", tmp_path / "dataset", (64, 48), workers=1, progress=False)
    assert len(result.ingested) == 1 and not result.quarantined
