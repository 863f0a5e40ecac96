"""Ingest: the round trip world -> files -> dataset, and quarantine of each kind of bad input."""

import hashlib
import json
import os
import shutil
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest

from ehil.data.ingest import IngestError, ingest, load_frames
from ehil.sim.record import plan_demonstrations, run_teleop
from ehil.sim.world import PouringWorld
from ehil.vocabulary import episode_format as fmt


def tree_digest(root: Path) -> str:
    h = hashlib.md5()
    for p in sorted(root.rglob("*")):
        h.update(str(p.relative_to(root)).encode())
        if p.is_file():
            h.update(p.read_bytes())
    return h.hexdigest()


def test_round_trip_preserves_frames_and_kinematics(recorded, tmp_path):
    src, rows = recorded
    out = tmp_path / "ds"
    result = ingest(src, out, (160, 120), workers=1, progress=False)  # the recorded resolution: no resize
    assert len(result.ingested) == len(rows) and not result.quarantined
    frames = load_frames(out)
    index = pd.read_parquet(out / "index.parquet")
    assert frames.shape == (len(index), 120, 160, 3) and frames.dtype == np.uint8
    spec = plan_demonstrations(0, [1, 3, 9, 18], 1, [], 0, 3, pour_time_scale=0.5)[1]
    rendered, commanded, tilt = [], [], []
    for f, k, t, _ in run_teleop(PouringWorld(resolution=(160, 120)), spec):
        rendered.append(cv2.cvtColor(f, cv2.COLOR_BGR2RGB))
        commanded.append(-k[5])
        tilt.append(t.theta)
    ep = index[index.episode_id == spec.episode_id]
    assert len(ep) == len(rendered)
    got = frames[ep["sample"].to_numpy()].astype(float)
    err = np.abs(got - np.array(rendered, dtype=float)).mean()
    assert err < 6.0, f"decoded frames differ from the rendered ones by {err:.1f} levels on average"
    # Kinematics aligned to the frames by timestamp (the rig's clock jitters by ~2 ms).
    assert np.abs(ep.omega.to_numpy() - np.array(commanded)).max() < 0.05
    assert np.abs(ep.tilt.to_numpy() - np.array(tilt)).max() < 0.01
    assert np.allclose(np.diff(ep.t.to_numpy()), 0.04)


def _break(ep: Path, how: str) -> tuple[str, str]:
    """Damage one episode folder; return the (file, field) the quarantine must name."""
    kin = ep / fmt.KINEMATICS
    meta_p = ep / fmt.META
    meta = json.loads(meta_p.read_text())
    if how == "truncated_video":
        data = (ep / fmt.VIDEO).read_bytes()
        (ep / fmt.VIDEO).write_bytes(data[: len(data) // 2])
        return fmt.VIDEO, "-"
    if how == "unreadable_video":
        (ep / fmt.VIDEO).write_bytes(b"this is not a video" * 100)
        return fmt.VIDEO, "-"
    if how == "nan_row":
        df = pd.read_csv(kin)
        df.loc[10, "wz"] = np.nan
        df.to_csv(kin, index=False)
        return fmt.KINEMATICS, "wz"
    if how == "missing_column":
        pd.read_csv(kin).drop(columns=["tilt"]).to_csv(kin, index=False)
        return fmt.KINEMATICS, "tilt"
    if how == "non_monotonic_timestamps":
        df = pd.read_csv(kin)
        df.loc[[20, 21], "timestamp"] = df.loc[[21, 20], "timestamp"].to_numpy()
        df.to_csv(kin, index=False)
        return fmt.KINEMATICS, "timestamp"
    if how == "duplicated_timestamps":
        df = pd.read_csv(kin)
        df.loc[31, "timestamp"] = df.loc[30, "timestamp"]
        df.to_csv(kin, index=False)
        return fmt.KINEMATICS, "timestamp"
    if how == "other_frame_rate":
        cap = cv2.VideoCapture(str(ep / fmt.VIDEO))
        frames = []
        while True:
            ok, f = cap.read()
            if not ok:
                break
            frames.append(f)
        cap.release()
        w = cv2.VideoWriter(str(ep / fmt.VIDEO), cv2.VideoWriter_fourcc(*"mp4v"), 30, (frames[0].shape[1], frames[0].shape[0]))
        for f in frames:
            w.write(f)
        w.release()
        return fmt.VIDEO, "fps"
    if how == "meta_says_other_fps":
        meta["fps"] = 30
        meta_p.write_text(json.dumps(meta))
        return fmt.META, "fps"
    if how == "kinematics_shorter_than_video":
        df = pd.read_csv(kin)
        df.iloc[:-20].to_csv(kin, index=False)
        return fmt.KINEMATICS, "timestamp"
    if how == "missing_meta":
        meta_p.unlink()
        return fmt.META, "-"
    if how == "malformed_meta":
        meta_p.write_text(meta_p.read_text()[:-10])
        return fmt.META, "-"
    if how == "meta_missing_field":
        del meta["tilt_axis"]
        meta_p.write_text(json.dumps(meta))
        return fmt.META, "tilt_axis"
    if how == "unknown_scene":
        meta["scene"] = 99
        meta_p.write_text(json.dumps(meta))
        return fmt.META, "scene"
    if how == "nan_start_time":  # json writes and reads NaN and Infinity
        meta["video_start_time"] = float("nan")
        meta_p.write_text(json.dumps(meta))
        return fmt.META, "video_start_time"
    if how == "infinite_capacity":
        meta["target_container"]["capacity_ml"] = float("inf")
        meta_p.write_text(json.dumps(meta))
        return fmt.META, "target_container.capacity_ml"
    if how == "annotation_before_first_frame":
        fmt.write_annotations(ep, 8, {-5: 0, 0: 0, 40: 1}, {0: 0, 40: 1})
        return fmt.ANNOTATIONS, "phases"
    if how == "empty_folder":
        for p in ep.iterdir():
            p.unlink()
        return fmt.META, "-"
    if how == "decimal_comma":  # a spreadsheet in a comma-decimal locale
        df = pd.read_csv(kin).astype({"wz": object})
        df.loc[10, "wz"] = f"{df.loc[10, 'wz']:.4f}".replace(".", ",")
        df.to_csv(kin, index=False)  # the cell is quoted: "0,1234"
        return fmt.KINEMATICS, "wz"
    if how == "path_as_episode_id":  # the LeRobot import writes out_dir / episode_id
        meta["episode_id"] = "../../outside/x"
        meta_p.write_text(json.dumps(meta))
        return fmt.META, "episode_id"
    if how == "negative_volume":
        gt = pd.read_csv(ep / fmt.GROUND_TRUTH)
        gt.loc[12, "target_ml"] = -5.0
        gt.to_csv(ep / fmt.GROUND_TRUTH, index=False)
        return fmt.GROUND_TRUTH, "target_ml"
    if how == "ground_truth_not_a_number":
        gt = pd.read_csv(ep / fmt.GROUND_TRUTH).astype({"source_ml": object})
        gt.loc[3, "source_ml"] = "lots"
        gt.to_csv(ep / fmt.GROUND_TRUTH, index=False)
        return fmt.GROUND_TRUTH, "source_ml"
    if how == "kinematics_only":
        meta_p.unlink()
        (ep / fmt.VIDEO).unlink()
        return fmt.META, "-"
    raise ValueError(how)


BREAKAGES = ["truncated_video", "unreadable_video", "nan_row", "missing_column", "non_monotonic_timestamps",
             "duplicated_timestamps", "other_frame_rate", "meta_says_other_fps", "kinematics_shorter_than_video",
             "missing_meta", "malformed_meta", "meta_missing_field", "unknown_scene", "nan_start_time",
             "infinite_capacity", "annotation_before_first_frame", "empty_folder", "kinematics_only", "decimal_comma",
             "path_as_episode_id", "negative_volume", "ground_truth_not_a_number"]
MESSAGES = {  # what the quarantine says, where the words matter
    "decimal_comma": "has a decimal comma", "nan_row": "row 12 wz: missing", "negative_volume": "negative volume -5",
    "ground_truth_not_a_number": "'lots' is not a number", "path_as_episode_id": "not a path",
    "duplicated_timestamps": "s after", "unknown_scene": "unknown scene 99 (known: 1-34, 1000-3999)",
}


@pytest.mark.parametrize("how", BREAKAGES)
def test_bad_episode_is_quarantined_and_the_others_ingested(episodes_copy, tmp_path, how):
    victim = sorted(p for p in episodes_copy.iterdir() if p.is_dir())[1]
    file, field = _break(victim, how)
    before = tree_digest(episodes_copy)
    result = ingest(episodes_copy, tmp_path / "ds", (64, 48), workers=1, progress=False)
    assert tree_digest(episodes_copy) == before, "ingest modified its input"
    assert len(result.quarantined) == 1 and len(result.ingested) == 3
    q = result.quarantined[0]
    assert q["episode"] == victim.name
    assert any(p["file"] == file and (field == "-" or field in p["field"]) for p in q["problems"]), q
    assert MESSAGES.get(how, "") in " ".join(p["message"] for p in q["problems"]), q
    assert "np.float" not in json.dumps(q), "a numpy repr in a message"
    report = (tmp_path / "ds" / "report.md").read_text()
    assert victim.name in report and file in report
    assert json.loads((tmp_path / "ds" / "quarantine.json").read_text())[0]["episode"] == victim.name
    assert victim.name not in {r["episode_id"] for r in result.ingested}


def test_stage_fails_only_when_too_few_good_episodes(episodes_copy, tmp_path):
    for ep in sorted(p for p in episodes_copy.iterdir() if p.is_dir())[:2]:
        _break(ep, "unknown_scene")
    result = ingest(episodes_copy, tmp_path / "a", (64, 48), min_good_episodes=2, workers=1, progress=False)
    assert len(result.ingested) == 2
    with pytest.raises(IngestError, match="only 2 of 4 episodes"):
        ingest(episodes_copy, tmp_path / "b", (64, 48), min_good_episodes=3, workers=1, progress=False)
    assert (tmp_path / "b" / "report.md").exists()  # the report says why


def test_validator_accepts_a_good_episode_and_names_every_problem(recorded, tmp_path):
    src, _ = recorded
    good = sorted(p for p in src.iterdir() if p.is_dir())[0]
    assert fmt.validate_episode(good, known_scenes=range(1, 35)).ok
    bad = tmp_path / "bad"
    shutil.copytree(good, bad)
    meta = json.loads((bad / fmt.META).read_text())
    meta["scene"], meta["source"] = 99, "webcam"
    (bad / fmt.META).write_text(json.dumps(meta))
    chk = fmt.validate_episode(bad, known_scenes=range(1, 35))
    fields = {p.field for p in chk.problems}
    assert {"scene", "source"} <= fields


def test_annotations_are_validated_and_carried_into_the_dataset(episodes_copy, tmp_path):
    eps = sorted(p for p in episodes_copy.iterdir() if p.is_dir())
    fmt.write_annotations(eps[0], 8, {0: 0, 40: 1, 150: 2, 170: 3}, {0: 0, 40: 1, 60: 2, 150: 8, 170: 9}, success=True)
    (eps[1] / fmt.ANNOTATIONS).write_text("n_states: 8\nphases: {0: 0, 40: 7}\nstates: {0: 0}\n")
    result = ingest(episodes_copy, tmp_path / "ds", (64, 48), workers=1, progress=False)
    rec = {r["episode_id"]: r for r in result.ingested}
    assert rec[eps[0].name]["annotations"]["phases"] == {0: 0, 40: 1, 150: 2, 170: 3}
    bad = [q for q in result.quarantined if q["episode"] == eps[1].name]
    assert bad and bad[0]["problems"][0]["file"] == fmt.ANNOTATIONS and bad[0]["problems"][0]["field"] == "phases"


@pytest.mark.parametrize("where", ["same", "inside", "around"])
def test_an_out_dir_overlapping_the_input_is_refused_before_anything_is_deleted(episodes_copy, where):
    out = {"same": episodes_copy, "inside": episodes_copy / "dataset", "around": episodes_copy.parent}[where]
    before = tree_digest(episodes_copy)
    with pytest.raises(IngestError, match="overlaps the input folder"):
        ingest(episodes_copy, out, (64, 48), workers=1, progress=False)
    assert tree_digest(episodes_copy) == before


def test_empty_input_is_a_clear_error(tmp_path):
    (tmp_path / "in").mkdir()
    with pytest.raises(IngestError, match="no episode folders"):
        ingest(tmp_path / "in", tmp_path / "out", progress=False)


def test_validate_cli_reports_the_bad_episode(episodes_copy, capsys):
    from ehil.data.validate import main

    victim = sorted(p for p in episodes_copy.iterdir() if p.is_dir())[2]
    _break(victim, "nan_row")
    assert main([str(episodes_copy)]) == 1
    out = capsys.readouterr().out
    assert f"{victim}: {fmt.KINEMATICS} [wz]" in out and "3 of 4 episodes are valid" in out


def _victim(episodes: Path) -> Path:
    return sorted(p for p in episodes.iterdir() if p.is_dir())[1]


@pytest.mark.parametrize("workers", [1, 2])
def test_a_folder_name_that_is_not_utf8_is_quarantined_before_its_video_is_opened(episodes_copy, tmp_path, workers):
    # OpenCV crashed (a segmentation fault) on such a path, and a pool waited forever for the dead worker
    victim = _victim(episodes_copy)
    bad = Path(os.fsdecode(os.fsencode(episodes_copy) + b"/\xff\xfe" + os.fsencode(victim.name)))
    victim.rename(bad)
    result = ingest(episodes_copy, tmp_path / "ds", (64, 48), workers=workers, progress=False)
    assert len(result.ingested) == 3 and len(result.quarantined) == 1
    q = result.quarantined[0]
    assert q["episode"] == "\\xff\\xfe" + victim.name and q["problems"][0]["field"] == "folder name", q
    assert "\\xff\\xfe" in (tmp_path / "ds" / "report.md").read_text()


def test_an_episode_linked_from_outside_the_input_is_quarantined(episodes_copy, tmp_path):
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    victim = _victim(episodes_copy)
    shutil.move(victim, outside / victim.name)
    (episodes_copy / victim.name).symlink_to(outside / victim.name, target_is_directory=True)
    inside = sorted(p for p in episodes_copy.iterdir() if p.is_dir() and not p.is_symlink())[0]
    (inside / fmt.GROUND_TRUTH_META).unlink()  # a file linked out of the input is refused too
    (inside / fmt.GROUND_TRUTH_META).symlink_to(outside / victim.name / fmt.GROUND_TRUTH_META)
    result = ingest(episodes_copy, tmp_path / "ds", (64, 48), workers=1, progress=False)
    assert len(result.ingested) == 2
    why = {q["episode"]: q["problems"][0] for q in result.quarantined}
    assert why[victim.name]["field"] == "folder" and "outside the input folder" in why[victim.name]["message"]
    assert why[inside.name]["file"] == fmt.GROUND_TRUTH_META


@pytest.mark.parametrize("where", ["scratch", "inside_scratch", "previous"])
def test_an_input_inside_ingests_own_scratch_folders_is_refused_and_kept(tmp_path, recorded, where):
    src, _ = recorded
    out = tmp_path / "ds"
    inp = {"scratch": tmp_path / "ds.partial", "inside_scratch": tmp_path / "ds.partial" / "in",
           "previous": tmp_path / "ds.previous"}[where]
    shutil.copytree(src, inp)
    before = tree_digest(inp)
    with pytest.raises(IngestError, match="overlaps the input folder"):
        ingest(inp, out, (64, 48), workers=1, progress=False)
    assert tree_digest(inp) == before


def test_the_new_dataset_replaces_the_old_in_one_step(episodes_copy, tmp_path, monkeypatch):
    import ehil.data.ingest as ingest_module

    out = tmp_path / "ds"
    ingest(episodes_copy, out, (64, 48), workers=1, progress=False)
    old = tree_digest(out)
    seen = []
    exchange = ingest_module._exchange

    def watched(a, b):
        seen.append(tree_digest(b))  # what out_dir holds just before the swap: the old dataset, whole
        done = exchange(a, b)
        seen.append(tree_digest(b))
        return done

    monkeypatch.setattr(ingest_module, "_exchange", watched)
    _break(_victim(episodes_copy), "unknown_scene")
    result = ingest(episodes_copy, out, (64, 48), workers=1, progress=False)
    assert seen[0] == old and seen[1] == tree_digest(out) != old and len(result.ingested) == 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ds", "episodes"], "a scratch folder was left"


def test_a_swap_cut_short_where_there_is_no_atomic_exchange_loses_nothing(episodes_copy, tmp_path, monkeypatch):
    import ehil.data.ingest as ingest_module

    out = tmp_path / "ds"
    ingest(episodes_copy, out, (64, 48), workers=1, progress=False)
    old = tree_digest(out)
    monkeypatch.setattr(ingest_module, "_exchange", lambda a, b: False)
    real_rename = Path.rename

    def killed_after_the_first_rename(self, target):
        if Path(target).name == "ds":
            raise KeyboardInterrupt("killed between the two renames")
        return real_rename(self, target)

    monkeypatch.setattr(Path, "rename", killed_after_the_first_rename)
    with pytest.raises(KeyboardInterrupt):
        ingest(episodes_copy, out, (64, 48), workers=1, progress=False)
    assert not out.exists() and tree_digest(tmp_path / "ds.previous") == old
    monkeypatch.setattr(Path, "rename", real_rename)
    monkeypatch.undo()
    _break(_victim(episodes_copy), "unknown_scene")
    result = ingest(episodes_copy, out, (64, 48), workers=1, progress=False)  # the old one is put back, then replaced
    assert len(result.ingested) == 3 and not (tmp_path / "ds.previous").exists()


def dies_on_the_second_episode(args):
    """An ingest worker's job whose process dies on one episode (as OpenCV's crash did)."""
    from ehil.data.ingest import _load_episode

    if Path(args[0]).name == sorted(p.name for p in Path(args[1]).iterdir())[1]:
        os._exit(11)
    return _load_episode(args)


def test_an_ingest_worker_that_dies_fails_the_stage_by_episode_in_bounded_time(episodes_copy, tmp_path, bounded):
    victim = _victim(episodes_copy)
    with bounded(120), pytest.raises(IngestError, match=f"episode {victim.name}: its worker process died, twice"):
        ingest(episodes_copy, tmp_path / "ds", (64, 48), workers=2, progress=False, job=dies_on_the_second_episode)
    assert not (tmp_path / "ds.partial").exists()
