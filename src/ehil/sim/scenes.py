"""The paper's 34 scenes (Tables I and II) as the world builds them: the catalogue's entries
(``ehil.vocabulary.scenes``) with their containers' geometry."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

from ehil.sim.geometry import ML, Container, make_container
from ehil.vocabulary.scenes import catalogue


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
    return {i: Scene(**e) for i, e in catalogue().items()}


def get_scene(scene_id: int) -> Scene:
    scenes = load_scenes()
    if scene_id not in scenes:
        raise KeyError(f"unknown scene {scene_id}: scenes are 1-{max(scenes)} (see ehil/vocabulary/scenes.yaml)")
    return scenes[scene_id]
