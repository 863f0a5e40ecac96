"""The baselines a reviewer asks for (issue 36): how a pour ended, for the diagnosis of BC and the
ACT-style policy, and every method against the paper's EHIL on the same trials.

    ends = pour_ends(records, traces)          # per trial: how it ended, its largest tilt, the tilt it ended at
    anatomy(records, traces)                   # per method: successes, causes, how the pours ended
    table(records, reference="ehil")           # per method: rate, n, 95 % interval, paired gain on EHIL

A pour ends (``ehil.sim.world.PouringWorld.done``) at the time limit; or, once no drink is in the
air, when the cup is back upright, when the source is empty, or when the wrist has been still for
``hold_end_s`` after pouring. A policy that stops tilting before the target is full (a fixed point
of the tilt it reads and the tilt it asks for) ends held tilted, short of the fill."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from ehil.evaluation.online import rate
from ehil.evaluation.rule_ablation import paired_difference

TRIAL_KEY = ["suite", "case", "scene", "seed"]
UPRIGHT_RAD = math.radians(1.0)  # the world's "back upright"


def pour_ends(records: pd.DataFrame, traces: pd.DataFrame, time_limit_s: float) -> pd.DataFrame:
    """Per trial: ``end``, how the world ended it (time_limit; upright: the cup back below 1 degree;
    held_tilted: the wrist still, or the source empty, with the cup tilted), ``max_tilt_deg``,
    ``end_tilt_deg``, and the time of the largest tilt (``peak_s``)."""
    g = traces.groupby("trial_id")
    per = pd.DataFrame({"max_tilt_deg": np.degrees(g.theta.max()), "end_tilt_deg": np.degrees(g.theta.last()),
                        "peak_s": g.apply(lambda t: float(t.t.iloc[int(t.theta.to_numpy().argmax())]),
                                          include_groups=False)})
    out = records.set_index("trial_id").join(per, how="left")
    end = np.where(out.duration_s >= time_limit_s - 1e-6, "time_limit",
                   np.where(np.radians(out.end_tilt_deg) <= UPRIGHT_RAD, "upright", "held_tilted"))
    return out.assign(end=end).reset_index()


def anatomy(records: pd.DataFrame, traces: pd.DataFrame, time_limit_s: float) -> dict:
    """Per method: trials, successes, each failure cause's count, how the pours ended, and the
    median final fill (of capacity), largest tilt and tilt at the end, over all and the failures."""
    ends = pour_ends(records, traces, time_limit_s)
    out = {}
    for method, d in ends.groupby("method", sort=False):
        causes = d.failure_causes.fillna("").str.split(",").explode()
        fails = d[~d.success.astype(bool)]
        out[method] = {
            **rate(d),
            "causes": {c: int(n) for c, n in causes[causes != ""].value_counts().items()},
            "ends": {e: int(n) for e, n in d.end.value_counts().items()},
            "failures_end": {e: int(n) for e, n in fails.end.value_counts().items()},
            "median_fill_fraction": float(d.fill_fraction.median()),
            "median_fill_fraction_failures": float(fails.fill_fraction.median()) if len(fails) else None,
            "median_max_tilt_deg": float(d.max_tilt_deg.median()),
            "median_end_tilt_deg": float(d.end_tilt_deg.median()),
        }
    return out


def table(records: pd.DataFrame, reference: str = "ehil") -> pd.DataFrame:
    """One row per method: successes, trials, rate, 95 % interval, and the paired gain over
    ``reference`` on the same trials (with its 95 % bootstrap interval)."""
    ref = records[records.method == reference].set_index(TRIAL_KEY).sort_index()
    rows = []
    for method, d in records.groupby("method", sort=False):
        r = rate(d)
        row = {"method": method, "successes": r["successes"], "trials": r["trials"], "rate": r["rate"],
               "ci95_low": r["ci95"][0], "ci95_high": r["ci95"][1]}
        mine = d.set_index(TRIAL_KEY).sort_index()
        if method != reference and len(ref) and mine.index.equals(ref.index):
            diff = paired_difference(mine.success.astype(float).to_numpy(), ref.success.astype(float).to_numpy())
            row.update(gain=diff["drop"], gain_low=diff["ci95"][0], gain_high=diff["ci95"][1])
        rows.append(row)
    return pd.DataFrame(rows)
