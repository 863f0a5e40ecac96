"""The paper's 34 scenes (Tables I and II), read from ``scenes.yaml``."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from importlib import resources

import yaml

from ehil.sim.geometry import ML, Container, make_container


@dataclass(frozen=True)
class Scene:
    id: int
    split: str  # "seen" (Table I, demonstrations) or "unseen" (Table II)
    shape: str
    size: str
    color: str
    drink: str
    drink_color: str
    dims_cm: dict

    @property
    def container(self) -> Container:
        return make_container(self.shape, self.dims_cm)

    @property
    def capacity_ml(self) -> float:
        return self.container.capacity / ML


@lru_cache(maxsize=1)
def load_scenes() -> dict[int, Scene]:
    text = resources.files("ehil.sim").joinpath("scenes.yaml").read_text()
    entries = yaml.safe_load(text)["scenes"]
    scenes = {}
    for e in entries:
        e = dict(e)
        e.pop("capacity_ml", None)  # derived; written in the file for readers only
        scenes[int(e["id"])] = Scene(**e)
    return scenes


def get_scene(scene_id: int) -> Scene:
    scenes = load_scenes()
    if scene_id not in scenes:
        raise KeyError(f"unknown scene {scene_id}: scenes are 1-{max(scenes)} (see ehil/sim/scenes.yaml)")
    return scenes[scene_id]
