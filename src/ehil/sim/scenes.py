"""The paper's 34 scenes (Tables I and II) as the world builds them, the catalogue's entries
(``ehil.vocabulary.scenes``) with their containers' geometry, and scenes nobody designed for:
drawn from stated ranges, a scene's id being its seed (``draw_scene``)."""

from __future__ import annotations

import colorsys
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ehil.sim.geometry import ML, Container, make_container
from ehil.vocabulary.scenes import bands, catalogue, catalogue_ranges, draw_of, ranges, within_catalogue


@dataclass(frozen=True)
class Scene:
    id: int
    split: str  # "seen" (Table I, demonstrations), "unseen" (Table II) or a draw's name ("design", "report")
    shape: str
    size: str
    color: str  # a catalogue colour's name, or "#rrggbb" (a drawn scene's)
    drink: str
    drink_color: str  # likewise
    dims_cm: dict
    source_ratio: float | None = None  # drink in the source as a multiple of capacity; None: the world draws it

    @property
    def container(self) -> Container:
        return make_container(self.shape, self.dims_cm)

    @property
    def capacity_ml(self) -> float:
        return self.container.capacity / ML


@lru_cache(maxsize=1)
def load_scenes() -> dict[int, Scene]:
    return {i: Scene(**e) for i, e in catalogue().items()}


def get_scene(scene_id: int) -> Scene:
    """A catalogue scene (1-34) or a drawn one (an id in a draw's band, ``draw_scene``)."""
    scenes = load_scenes()
    if scene_id in scenes:
        return scenes[scene_id]
    if draw_of(scene_id) is not None:
        return draw_scene(scene_id)
    raise KeyError(f"unknown scene {scene_id}: scenes are 1-{max(scenes)} (see ehil/vocabulary/scenes.yaml) "
                   f"or drawn ({bands()})")


def size_class(capacity_ml: float) -> str:
    """Tables I and II's size classes: small below 100 ml, medium 100-150 ml, big above."""
    return "small" if capacity_ml < 100 else "medium" if capacity_ml <= 150 else "big"


def _hex(rgb) -> str:
    return "#" + "".join(f"{int(round(min(max(c, 0), 255))):02x}" for c in rgb)


@lru_cache(maxsize=4096)
def draw_scene(scene_id: int) -> Scene:
    """The scene whose parameters ``numpy.random.default_rng(scene_id)`` draws from scenes.yaml's
    ``ranges`` (uniform each): shape, dimensions, container colour, drink and its colour, the
    source's fill. A draw ``within: catalogue`` draws the shape and dimensions within the
    catalogue's ranges instead, a colour and a drink the catalogue names, and leaves the source to
    the world (per trial, as for a catalogue scene). The id must lie in a draw's band (``draws``);
    the same id is the same scene on every machine and in every worker."""
    split = draw_of(scene_id)
    if split is None:
        raise KeyError(f"scene {scene_id} is in no draw's band ({bands()})")
    within = within_catalogue(split)
    r = catalogue_ranges() if within else ranges()
    rng = np.random.default_rng(int(scene_id))
    shape = str(r["shapes"][int(rng.integers(len(r["shapes"])))])
    dims = {k: round(float(rng.uniform(lo, hi)), 2) for k, (lo, hi) in r["dims_cm"][shape].items()}
    size = size_class(make_container(shape, dims).capacity / ML)
    if within:
        color = str(r["colors"][int(rng.integers(len(r["colors"])))])
        drink, drink_color = r["drinks"][int(rng.integers(len(r["drinks"])))]
        return Scene(id=int(scene_id), split=split, shape=shape, size=size, color=color, drink=drink,
                     drink_color=drink_color, dims_cm=dims)
    hsv = r["container_hsv"]
    h, s, v = (float(rng.uniform(*hsv[k])) for k in ("hue", "saturation", "value"))
    container_rgb = [255 * c for c in colorsys.hsv_to_rgb(h / 180.0, s / 255.0, v / 255.0)]
    names = sorted(r["drinks"])
    drink = names[int(rng.integers(len(names)))]
    d = r["drinks"][drink]
    bgr = [b + rng.uniform(-d["jitter"], d["jitter"]) for b in d["bgr"]]
    source_ratio = round(float(rng.uniform(*r["source_ratio"])), 3)
    return Scene(id=int(scene_id), split=split, shape=shape, size=size, color=_hex(container_rgb), drink=drink,
                 drink_color=_hex(bgr[::-1]), dims_cm=dims, source_ratio=source_ratio)
