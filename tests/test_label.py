"""Labels: phases and states as the paper defines them, label QA, the split, and deployment statistics."""

import json
import math
import shutil

import numpy as np
import pandas as pd
import pytest

from ehil.data.label import (
    LabelError,
    assign_split,
    deployment_statistics,
    label_dataset,
    phases_from_truth,
    qa_violations,
    states_from_phases,
)
from ehil.vocabulary import episode_format as fmt


def test_phases_from_truth_on_a_hand_made_pour():
    # frames: 0-2 tilting, no drink; 3-6 pouring; 7-8 retreat with drink still landing; 9-10 leaving.
    outflow = [0, 0, 0, 5, 9, 9, 8, 3, 0, 0, 0]
    inflow = [0, 0, 0, 0, 5, 9, 9, 6, 2, 0, 0]
    in_flight = [0, 0, 0, 1, 1, 1, 1, 0.5, 0.2, 0, 0]
    omega = [0.3, 0.3, 0.2, 0.1, 0.1, 0.1, 0.05, -0.2, -0.2, -0.5, -0.5]
    assert phases_from_truth(outflow, inflow, in_flight, omega).tolist() == [0, 0, 0, 1, 1, 1, 1, 2, 2, 3, 3]
    with pytest.raises(LabelError, match="never came out"):
        phases_from_truth([0] * 5, [0] * 5, [0] * 5, [0.1] * 5)
    with pytest.raises(LabelError, match="never retreated"):
        phases_from_truth([0, 5, 5], [0, 0, 5], [0, 1, 1], [0.1, 0.1, 0.1])


def test_states_follow_the_fill_in_steps_of_k():
    # capacity 80 ml, N = 8: k = 10 ml; s = floor(V / k) + 1 while pouring, clipped to 1..N-1.
    phase = [0, 1, 1, 1, 1, 1, 2, 3]
    volume = [0, 0.0, 9.9, 10.0, 45.0, 79.0, 79.0, 80.0]
    assert states_from_phases(phase, volume, 80.0, 8).tolist() == [0, 1, 1, 2, 5, 7, 8, 9]


def test_qa_flags_backwards_skipped_and_inconsistent_sequences():
    good_p, good_s = [0, 0, 1, 1, 2, 3], [0, 0, 1, 3, 8, 9]
    assert qa_violations(good_p, good_s, 8) == []
    assert any("phase goes backwards" in v for v in qa_violations([0, 1, 0, 1, 2, 3], [0, 1, 0, 1, 8, 9], 8))
    assert any("never occur" in v for v in qa_violations([0, 1, 1, 3, 3, 3], [0, 1, 2, 9, 9, 9], 8))
    assert any("skips" in v for v in qa_violations([0, 1, 3, 3, 2, 3], [0, 1, 9, 9, 8, 9], 8))
    assert any("does not belong" in v for v in qa_violations([0, 1, 1, 2, 3], [0, 1, 8, 8, 9], 8))


def test_split_is_by_episode_spread_over_scenes():
    eps = pd.DataFrame({"episode_id": [f"s{s}_t{t}" for s in range(1, 25) for t in range(4)],
                        "scene": [s for s in range(1, 25) for _ in range(4)]})
    eps["eligible"] = True
    eps.loc[3, "eligible"] = False
    split = assign_split(eps, range(1, 21), 0.2, seed=0)
    assert (split[eps.scene > 20] == "heldout").all()
    assert split[3] == "rejected"
    seen = split[eps.scene <= 20]
    assert (seen == "test").sum() == round(0.2 * 79)
    per_scene = eps[eps.scene <= 20].assign(split=seen).groupby("scene").split.apply(lambda s: (s == "test").sum())
    assert per_scene.max() == 1  # spread: no scene gives two test pours before every scene gave one
    assert (eps[eps.scene <= 20].assign(split=seen).groupby("scene").split.apply(lambda s: (s == "train").sum()) >= 1).all()
    assert split.equals(assign_split(eps, range(1, 21), 0.2, seed=0))


def test_deployment_statistics_bounds_and_regressed_velocities():
    t = np.arange(0, 2, 0.04)
    rows = []
    for e, slope in (("a", 0.2), ("b", 0.4)):
        for i, ti in enumerate(t):
            phase = 0 if i < 25 else 3
            tilt = slope * ti if phase == 0 else max(0.0, slope * 1.0 - 0.5 * (ti - 1.0))
            rows.append({"episode_id": e, "t": ti, "tilt": tilt, "omega": slope, "phase": phase, "state": 0 if phase == 0 else 9})
    stats = deployment_statistics(pd.DataFrame(rows), 8, 0.0)
    assert stats["omega_approach"] == pytest.approx(0.3, abs=1e-6)
    assert stats["omega_leave"] == pytest.approx(-0.5, abs=1e-6)
    assert stats["omega_bounds_per_state"]["0"] == [0.2, 0.4]
    assert stats["omega_bounds_per_state"]["5"] is None


def test_label_dataset_from_ground_truth(dataset, tmp_path):
    r = label_dataset(dataset, tmp_path / "lab", 8, [1, 3, 9, 18], 0.2)
    index = pd.read_parquet(dataset / "index.parquet")
    assert len(r.labels) == len(index) and set(r.labels["sample"]) == set(index["sample"])
    for _, ep in r.labels.groupby("episode_id"):
        assert (np.diff(ep.phase) >= 0).all() and (np.diff(ep.state) >= 0).all()
        assert ep.state.max() == 9 and ep.phase.max() == 3
    assert (r.episodes.label_source == "ground_truth").all()
    assert set(r.episodes.split) <= {"train", "test", "rejected"}
    stats = json.loads((tmp_path / "lab" / "deploy_stats.json").read_text())
    assert stats["omega_approach"] > 0 > stats["omega_leave"]
    lo, hi = stats["theta_bounds_per_phase"]["1"]
    assert 0 < lo < hi < math.radians(90)
    assert r.metrics["phase_counts"]["2"] > 0


def _copy_dataset(dataset, tmp_path):
    d = tmp_path / "ds"
    shutil.copytree(dataset, d)
    return d, pd.read_parquet(d / "index.parquet"), json.loads((d / "episodes.json").read_text())


def test_unsuccessful_demonstrations_are_kept_out_of_training(dataset, tmp_path):
    d, index, records = _copy_dataset(dataset, tmp_path)
    victim = records[0]["episode_id"]
    index.loc[index.episode_id == victim, "gt_spilled_ml"] = 4.0
    index.loc[index.episode_id == victim, "gt_spilled_overflow_ml"] = 4.0
    index.to_parquet(d / "index.parquet")
    r = label_dataset(d, tmp_path / "lab", 8, [1, 3, 9, 18], 0.0)
    row = r.episodes.set_index("episode_id").loc[victim]
    assert row.split == "rejected" and "spilled 4.0 ml (mostly overflow)" in row.reason
    assert not (r.labels[r.labels.split == "train"].episode_id == victim).any()


def test_annotations_take_precedence_and_a_bare_recording_is_unlabelled(dataset, tmp_path):
    d, index, records = _copy_dataset(dataset, tmp_path)
    n = records[0]["n_frames"]
    records[0]["annotations"] = {"n_states": 8, "phases": {0: 0, 10: 1, n - 20: 2, n - 10: 3},
                                 "states": {0: 0, 10: 1, 30: 4, n - 20: 8, n - 10: 9}, "success": True}
    records[1]["annotations"] = {"n_states": 5, "phases": {0: 0}, "states": {0: 0}}
    gt_cols = [c for c in index.columns if c.startswith("gt_")]
    index.loc[index.episode_id == records[2]["episode_id"], gt_cols] = np.nan
    (d / "episodes.json").write_text(json.dumps(records))
    index.to_parquet(d / "index.parquet")
    r = label_dataset(d, tmp_path / "lab", 8, [1, 3, 9, 18], 0.0)
    eps = r.episodes.set_index("episode_id")
    ann = r.labels[r.labels.episode_id == records[0]["episode_id"]].sort_values("frame")
    assert eps.loc[records[0]["episode_id"], "label_source"] == "annotations"
    assert ann.state.tolist() == fmt.expand_boundaries(records[0]["annotations"]["states"], n).tolist()
    assert "N=5" in eps.loc[records[1]["episode_id"], "reason"]
    assert eps.loc[records[2]["episode_id"], "reason"].startswith("unlabelled: no labels")
    assert eps.loc[records[2]["episode_id"], "split"] == "rejected"


def test_boundaries_round_trip():
    labels = np.array([0, 0, 1, 1, 1, 4, 4, 9])
    assert fmt.expand_boundaries(fmt.boundaries_of(labels), len(labels)).tolist() == labels.tolist()
