"""Container geometry and the source cup's pouring tables."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ehil.sim.geometry import ML, Bowl, Cylinder, Frustum, SourceCup
from ehil.sim.scenes import load_scenes

SHAPES = [Cylinder(height=0.06, r=0.035), Frustum(height=0.05, r0=0.02, r_top=0.035), Bowl(height=0.025, a=0.045)]


@pytest.mark.parametrize("shape", SHAPES, ids=lambda s: type(s).__name__)
@given(frac=st.floats(0.0, 1.0))
@settings(max_examples=60, deadline=None)
def test_fill_height_inverts_volume(shape, frac):
    h = frac * shape.height
    assert shape.fill_height(shape.volume(h)) == pytest.approx(h, abs=1e-9)
    v = frac * shape.capacity
    assert shape.volume(shape.fill_height(v)) == pytest.approx(v, rel=1e-9, abs=1e-15)


def test_design_capacities():
    # world.md: small bowl about 88 ml, medium cone about 122 ml, big cylinder about 231 ml.
    caps = [s.capacity / ML for s in SHAPES]
    assert caps[0] == pytest.approx(231, abs=1) and caps[1] == pytest.approx(122, abs=1) and caps[2] == pytest.approx(88, abs=1)


def test_scene_capacities_match_their_size_class():
    scenes = load_scenes()
    assert sorted(scenes) == list(range(1, 35))
    for s in scenes.values():
        cap = s.capacity_ml
        assert {"small": cap < 100, "medium": 100 <= cap <= 150, "big": cap > 150}[s.size], (s.id, cap)
    assert len({round(s.capacity_ml) for s in scenes.values()}) > 20  # varied, not one value per class
    assert scenes[28].capacity_ml == pytest.approx(150, abs=1) and scenes[32].capacity_ml == pytest.approx(130, abs=1)


def test_critical_angle_matches_design_cylinder():
    cup = SourceCup(radius=0.03, height=0.10)
    assert math.degrees(cup.critical_angle(0.9 * cup.capacity)) == pytest.approx(18, abs=1.5)
    assert math.degrees(cup.critical_angle(0.2 * cup.capacity)) == pytest.approx(74, abs=2)


def test_critical_angle_rises_as_source_empties():
    cup = SourceCup()
    angles = [cup.critical_angle(f * cup.capacity) for f in (0.95, 0.8, 0.6, 0.4, 0.2, 0.05)]
    assert all(b > a for a, b in zip(angles, angles[1:]))


def test_level_below_lip_is_consistent_with_holdable_volume():
    cup = SourceCup()
    for deg in (10, 30, 60):
        th = math.radians(deg)
        assert cup.level_below_lip(th, cup.holdable_volume(th)) == pytest.approx(0.0, abs=1e-3)
        assert cup.level_below_lip(th, 0.5 * cup.holdable_volume(th)) > 0.005
