"""The scene catalogue: the paper's 34 scenes (Tables I and II) as ``scenes.yaml`` lists them,
and the draws (``draws``: each a band of ids) whose scenes are drawn from the stated ``ranges``.

Plain entries (ids, containers' shape and size in cm, drinks): what a rig's recordings name
in ``meta.json``. The simulator builds its geometry from them (``ehil.sim.scenes``).
"""

from __future__ import annotations

from functools import lru_cache
from importlib import resources

import yaml


@lru_cache(maxsize=1)
def _document() -> dict:
    return yaml.safe_load(resources.files("ehil.vocabulary").joinpath("scenes.yaml").read_text())


@lru_cache(maxsize=1)
def catalogue() -> dict[int, dict]:
    """id -> the scene's entry in scenes.yaml (capacity_ml, written there for readers, left out)."""
    entries = {}
    for e in _document()["scenes"]:
        e = dict(e)
        e.pop("capacity_ml", None)  # derived from the dimensions
        entries[int(e["id"])] = e
    return entries


def scene_ids() -> list[int]:
    """The known scene ids (what the episode validator accepts): the catalogue's and every draw's
    (a drawn scene's id is its seed, so a recording of one names it as a listed scene is named)."""
    return sorted({*catalogue(), *(i for band in draws().values() for i in band)})


def id_ranges(ids) -> str:
    """Sorted ids as runs: ``1-34, 1000-3999``."""
    ids = sorted(set(int(i) for i in ids))
    runs, start = [], None
    for k, i in enumerate(ids):
        if start is None:
            start = i
        if k + 1 == len(ids) or ids[k + 1] != i + 1:
            runs.append(f"{start}-{i}" if i > start else f"{i}")
            start = None
    return ", ".join(runs)


@lru_cache(maxsize=1)
def draws() -> dict[str, range]:
    """Each draw's band of scene ids (``design``: developers may look; ``report``: run only to report)."""
    return {name: range(int(b["first"]), int(b["last"]) + 1) for name, b in _document()["draws"].items()}


def bands() -> str:
    """The draws' bands as an error message names them: ``design 1000-1999, report 2000-2999, ...``."""
    return ", ".join(f"{name} {band.start}-{band.stop - 1}" for name, band in draws().items())


def draw_of(scene_id: int) -> str | None:
    """The draw whose band holds ``scene_id``; None for a catalogue scene (or an unknown id)."""
    return next((name for name, band in draws().items() if int(scene_id) in band), None)


def ranges() -> dict:
    """What a drawn scene's parameters are drawn from (scenes.yaml's ``ranges``)."""
    return _document()["ranges"]


@lru_cache(maxsize=1)
def catalogue_ranges() -> dict:
    """What a scene of a draw ``within: catalogue`` is drawn from: Tables I and II themselves. Per
    shape each dimension's range over the catalogue's scenes of that shape, the container colours
    and the (drink, drink colour) pairs the catalogue names, sorted; no source ratio (the world
    draws it per trial, as for a catalogue scene)."""
    entries = catalogue().values()
    shapes = sorted({e["shape"] for e in entries})
    dims = {s: {k: [min(e["dims_cm"][k] for e in entries if e["shape"] == s),
                    max(e["dims_cm"][k] for e in entries if e["shape"] == s)]
                for k in next(e for e in entries if e["shape"] == s)["dims_cm"]} for s in shapes}
    return {"shapes": shapes, "dims_cm": dims, "colors": sorted({e["color"] for e in entries}),
            "drinks": sorted({(e["drink"], e["drink_color"]) for e in entries})}


def within_catalogue(draw: str) -> bool:
    """Whether ``draw``'s scenes are drawn within the catalogue (``within: catalogue``) rather than
    from ``ranges``."""
    within = _document()["draws"][draw].get("within")
    if within not in (None, "catalogue"):
        raise ValueError(f"scenes.yaml: draws.{draw}.within: {within!r}; the one choice is catalogue")
    return within == "catalogue"
