"""The scene catalogue: the paper's 34 scenes (Tables I and II) as ``scenes.yaml`` lists them.

Plain entries (ids, containers' shape and size in cm, drinks): what a rig's recordings name
in ``meta.json``. The simulator builds its geometry from them (``ehil.sim.scenes``).
"""

from __future__ import annotations

from functools import lru_cache
from importlib import resources

import yaml


@lru_cache(maxsize=1)
def catalogue() -> dict[int, dict]:
    """id -> the scene's entry in scenes.yaml (capacity_ml, written there for readers, left out)."""
    text = resources.files("ehil.vocabulary").joinpath("scenes.yaml").read_text()
    entries = {}
    for e in yaml.safe_load(text)["scenes"]:
        e = dict(e)
        e.pop("capacity_ml", None)  # derived from the dimensions
        entries[int(e["id"])] = e
    return entries


def scene_ids() -> list[int]:
    """The known scene ids (what the episode validator accepts)."""
    return sorted(catalogue())
