"""LeRobot v3 datasets: the world's demonstrations exported in the published layout, imported back
to the same episodes, and a dataset recorded elsewhere (written here to LeRobot's layout by hand)
imported through the same validator and ingest."""

import json
import shutil

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from ehil.data.ingest import ingest, load_frames
from ehil.data.lerobot import CAMERA, LeRobotError, export_lerobot, import_lerobot, main
from ehil.vocabulary import episode_format as fmt
from ehil.vocabulary.video import iter_video, write_video


@pytest.fixture(scope="module")
def episodes(recorded, tmp_path_factory):
    """The recorded episodes, the first with a person's annotations (the world writes none)."""
    src, _ = recorded
    dst = tmp_path_factory.mktemp("lerobot") / "episodes"
    shutil.copytree(src, dst)
    first = fmt.find_episodes(dst)[0]
    n = fmt.validate_episode(first).video_frames
    fmt.write_annotations(first, 8, {0: 0, 10: 1, n - 20: 2, n - 10: 3}, {0: 0, 10: 1, 30: 5, n - 20: 8, n - 10: 9},
                          success=True)
    return dst


@pytest.fixture(scope="module")
def exported(episodes, tmp_path_factory):
    out = tmp_path_factory.mktemp("lerobot") / "dataset"
    info = export_lerobot(episodes, out, robot_type="ehil_pouring_world", progress=False)
    return out, info


def test_export_writes_lerobots_v3_layout(episodes, exported):
    out, info = exported
    checks = [fmt.validate_episode(p) for p in fmt.find_episodes(episodes)]
    n = sum(c.video_frames for c in checks)
    assert sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file()) == [
        "data/chunk-000/file-000.parquet", "meta/episodes/chunk-000/file-000.parquet", "meta/info.json",
        "meta/stats.json", "meta/tasks.parquet", f"videos/{CAMERA}/chunk-000/file-000.mp4"]
    on_disk = json.loads((out / "meta/info.json").read_text())
    assert on_disk == info and info["codebase_version"] == "v3.0" and info["fps"] == 25
    assert info["total_episodes"] == len(checks) and info["total_frames"] == n and info["splits"] == {"train": f"0:{len(checks)}"}
    assert info["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    assert info["video_path"] == "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
    f = info["features"]
    assert f[CAMERA]["dtype"] == "video" and f[CAMERA]["shape"] == [120, 160, 3] and f[CAMERA]["info"]["video.codec"] == "h264"
    assert f["action"] == {"dtype": "float32", "shape": [6], "names": ["vx", "vy", "vz", "wx", "wy", "wz"]}
    # Every episode has ground truth (the world's); only one has annotations, so no label features.
    assert "annotation.phase" not in f and f["ground_truth.target_ml"]["dtype"] == "float32"
    data = pq.read_table(out / "data/chunk-000/file-000.parquet")
    schema = {name: str(data.schema.field(name).type) for name in data.schema.names}
    assert schema["timestamp"] == "float" and schema["index"] == "int64" and schema["observation.state"] == "float"
    assert schema["action"].startswith("fixed_size_list<element: float>[6]")
    assert set(f) == set(data.schema.names) | {CAMERA}
    rows = data.to_pandas()
    assert list(rows["index"]) == list(range(n))
    eps = pd.read_parquet(out / "meta/episodes/chunk-000/file-000.parquet")
    assert list(eps.episode_index) == list(range(len(checks))) and int(eps.length.sum()) == n
    assert (eps.dataset_to_index - eps.dataset_from_index == eps.length).all()
    to = eps[f"videos/{CAMERA}/to_timestamp"].to_numpy()
    assert np.allclose(eps[f"videos/{CAMERA}/from_timestamp"].to_numpy()[1:], to[:-1]) and to[-1] == pytest.approx(n / 25)
    assert eps["stats/observation.state/count"].map(lambda c: c[0]).tolist() == eps.length.tolist()
    tasks = pd.read_parquet(out / "meta/tasks.parquet")
    assert tasks.index.name == "task" and sorted(tasks.task_index) == list(range(info["total_tasks"]))
    assert all(list(t) and t[0] in tasks.index for t in eps.tasks)
    # the video holds every frame, one episode after another, H.264 as the feature says
    import av

    with av.open(str(out / f"videos/{CAMERA}/chunk-000/file-000.mp4")) as c:
        assert c.streams.video[0].codec_context.name == "h264"
    assert sum(1 for _ in iter_video(out / f"videos/{CAMERA}/chunk-000/file-000.mp4")) == n
    stats = json.loads((out / "meta/stats.json").read_text())
    assert stats["action"]["count"] == [n] and np.asarray(stats[CAMERA]["mean"]).shape == (3, 1, 1)
    tilt = rows["observation.state"].to_numpy()
    assert stats["observation.state"]["max"][0] == pytest.approx(tilt.max(), rel=1e-6)
    assert stats["observation.state"]["mean"][0] == pytest.approx(tilt.mean(), rel=1e-5)


def test_an_export_imports_back_to_the_same_episodes(episodes, exported, tmp_path):
    out, _ = exported
    res = import_lerobot(out, tmp_path / "imported", progress=False)
    assert res.ok, res.invalid
    originals = {p.name: p for p in fmt.find_episodes(episodes)}
    assert sorted(p.name for p in res.written) == sorted(originals)
    for folder in res.written:
        orig = originals[folder.name]
        assert json.loads((folder / fmt.META).read_text()) == json.loads((orig / fmt.META).read_text())
        assert json.loads((folder / fmt.GROUND_TRUTH_META).read_text()) == json.loads((orig / fmt.GROUND_TRUTH_META).read_text())
        assert (folder / fmt.ANNOTATIONS).exists() == (orig / fmt.ANNOTATIONS).exists()
        if (orig / fmt.ANNOTATIONS).exists():
            assert fmt.validate_episode(folder).annotations == fmt.validate_episode(orig).annotations
    # What the pipeline reads of them is the same: ingest both and compare.
    a = ingest(episodes, tmp_path / "a", (64, 48), workers=1, progress=False)
    b = ingest(tmp_path / "imported", tmp_path / "b", (64, 48), workers=1, progress=False)
    assert a.frames == b.frames and not b.quarantined
    ia, ib = pd.read_parquet(tmp_path / "a/index.parquet"), pd.read_parquet(tmp_path / "b/index.parquet")
    assert list(ia.columns) == list(ib.columns)
    numeric = [c for c in ia.columns if pd.api.types.is_numeric_dtype(ia[c])]
    assert np.allclose(ia[numeric].to_numpy(float), ib[numeric].to_numpy(float), atol=1e-4, rtol=1e-5)
    assert (ia.gt_operator_mode == ib.gt_operator_mode).all()
    diff = np.abs(load_frames(tmp_path / "a").astype(int) - load_frames(tmp_path / "b"))
    assert diff.mean() < 3.0  # two H.264 encodings: about a grey level each


def _foreign_dataset(root, lengths=(30, 20), fps=25, version="v3.0"):
    """A dataset as LeRobot records one (a 7-joint arm, a top camera, two episodes in one video
    file), written by hand to the published layout: nothing of ehil's in it."""
    rng = np.random.default_rng(0)
    n = sum(lengths)
    names = ["j1", "j2", "j3", "j4", "j5", "wrist_roll", "gripper"]
    info = {"codebase_version": version, "robot_type": "so101", "total_episodes": len(lengths), "total_frames": n,
            "total_tasks": 1, "chunks_size": 1000, "data_files_size_in_mb": 100, "video_files_size_in_mb": 200,
            "fps": fps, "splits": {"train": f"0:{len(lengths)}"},
            "data_path": "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet",
            "video_path": "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4",
            "features": {"observation.images.top": {"dtype": "video", "shape": [96, 128, 3],
                                                    "names": ["height", "width", "channels"]},
                         "observation.state": {"dtype": "float32", "shape": [7], "names": names},
                         "action": {"dtype": "float32", "shape": [7], "names": names},
                         "timestamp": {"dtype": "float32", "shape": [1], "names": None},
                         "frame_index": {"dtype": "int64", "shape": [1], "names": None},
                         "episode_index": {"dtype": "int64", "shape": [1], "names": None},
                         "index": {"dtype": "int64", "shape": [1], "names": None},
                         "task_index": {"dtype": "int64", "shape": [1], "names": None}}}
    (root / "meta").mkdir(parents=True)
    (root / "meta/info.json").write_text(json.dumps(info))
    state = rng.normal(0, 0.1, (n, 7)).astype(np.float32)
    ep = np.concatenate([np.full(k, i) for i, k in enumerate(lengths)])
    fi = np.concatenate([np.arange(k) for k in lengths])
    state[:, 5] = np.concatenate([np.linspace(0, 1.2, k) for k in lengths])  # the wrist pours
    data = pa.table({"observation.state": pa.FixedSizeListArray.from_arrays(pa.array(state.reshape(-1)), 7),
                     "action": pa.FixedSizeListArray.from_arrays(pa.array(state.reshape(-1)), 7),
                     "timestamp": pa.array((fi / fps).astype(np.float32)), "frame_index": pa.array(fi),
                     "episode_index": pa.array(ep), "index": pa.array(np.arange(n)), "task_index": pa.array(np.zeros(n, int))})
    (root / "data/chunk-000").mkdir(parents=True)
    pq.write_table(data, root / "data/chunk-000/file-000.parquet")
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]]) / fps
    pq.write_table(pa.table({"episode_index": list(range(len(lengths))), "tasks": [["pour the water"]] * len(lengths),
                             "length": list(lengths), "data/chunk_index": [0] * len(lengths),
                             "data/file_index": [0] * len(lengths),
                             "dataset_from_index": list(np.cumsum([0, *lengths[:-1]])),
                             "dataset_to_index": list(np.cumsum(lengths)),
                             "videos/observation.images.top/chunk_index": [0] * len(lengths),
                             "videos/observation.images.top/file_index": [0] * len(lengths),
                             "videos/observation.images.top/from_timestamp": list(starts),
                             "videos/observation.images.top/to_timestamp": list(starts + np.array(lengths) / fps),
                             "meta/episodes/chunk_index": [0] * len(lengths),
                             "meta/episodes/file_index": [0] * len(lengths)}),
                   _mkdir(root / "meta/episodes/chunk-000") / "file-000.parquet")
    pd.DataFrame({"task_index": [0]}, index=pd.Index(["pour the water"], name="task")).to_parquet(root / "meta/tasks.parquet")
    frames = [np.full((96, 128, 3), (40 + 100 * e, 120, 200 - 100 * e), np.uint8) for e in ep]
    write_video(root / "videos/observation.images.top/chunk-000/file-000.mp4", frames, fps)
    return state, lengths


def _mkdir(p):
    p.mkdir(parents=True, exist_ok=True)
    return p


META = {"scene": 3, "operator": "lab-operator-1", "drink": {"type": "water", "color": "clear"},
        "target_container": {"shape": "cylinder", "size": "medium", "color": "white", "capacity_ml": 200.0}}


def test_a_dataset_recorded_with_lerobot_goes_through_the_validator_and_ingest(tmp_path):
    state, lengths = _foreign_dataset(tmp_path / "so101")
    res = import_lerobot(tmp_path / "so101", tmp_path / "episodes", tilt="observation.state:wrist_roll", meta=META,
                         tilt_axis="-wx", progress=False)
    assert res.ok, res.invalid
    assert [p.name for p in res.written] == ["so101_000000", "so101_000001"]
    for i, folder in enumerate(res.written):
        chk = fmt.validate_episode(folder)
        assert chk.video_frames == lengths[i] and chk.meta["source"] == "teleop" and chk.meta["scene"] == 3
        kin = chk.kinematics
        rows = state[sum(lengths[:i]):sum(lengths[:i + 1])]
        assert np.allclose(kin.tilt, rows[:, 5], atol=1e-6)
        # no velocity feature: the tilt rate is the tilt's time derivative, on the named axis, signed
        assert np.allclose(fmt.tilt_rate(kin, "-wx"), np.gradient(rows[:, 5].astype(float), kin.timestamp), atol=1e-4)
        assert np.allclose(kin[["vx", "vy", "vz", "wy", "wz"]], 0)
        first = next(iter_video(folder / fmt.VIDEO))[1]
        assert np.abs(first.astype(int) - (40 + 100 * i, 120, 200 - 100 * i)).max() < 6  # each episode its own frames
    result = ingest(tmp_path / "episodes", tmp_path / "dataset", (64, 48), workers=1, progress=False)
    assert result.frames == sum(lengths) and not result.quarantined


def test_an_import_without_the_meta_fields_names_them_and_keeps_the_episodes(tmp_path, capsys):
    _foreign_dataset(tmp_path / "so101")
    code = main(["import", str(tmp_path / "so101"), str(tmp_path / "episodes"), "--tilt", "observation.state:5"])
    said = capsys.readouterr().out
    assert code == 1 and "meta.json [scene]: missing required field" in said and "meta.json [drink]" in said
    assert len(fmt.find_episodes(tmp_path / "episodes")) == 2  # written, for a person to complete


@pytest.mark.parametrize("broken, message", [
    (lambda r: (r / "meta/info.json").unlink(), r"meta/info.json: missing"),
    (lambda r: _edit_info(r, codebase_version="v2.1"), r"\[codebase_version\]: v2.1 is not LeRobot's v3"),
    (lambda r: _edit_info(r, fps=30), r"\[fps\]: 30 fps is not the pipeline's 25 Hz"),
    (lambda r: (r / "videos/observation.images.top/chunk-000/file-000.mp4").unlink(), r"file-000.mp4: missing"),
    (lambda r: _edit_episodes(r, length=[31, 20]), r"episode 0 has 31 frames in its data but 30 in the video"),
])
def test_a_broken_dataset_is_refused_naming_the_file_and_field(tmp_path, broken, message):
    _foreign_dataset(tmp_path / "so101")
    broken(tmp_path / "so101")
    with pytest.raises(LeRobotError, match=message):
        import_lerobot(tmp_path / "so101", tmp_path / "episodes", tilt="observation.state:wrist_roll", meta=META,
                       progress=False)


def test_the_tilt_and_camera_must_be_named_where_the_dataset_does_not_say(tmp_path):
    _foreign_dataset(tmp_path / "so101")
    with pytest.raises(LeRobotError, match=r"no feature names a 'tilt'.*--tilt"):
        import_lerobot(tmp_path / "so101", tmp_path / "episodes", meta=META, progress=False)
    with pytest.raises(LeRobotError, match=r"has 7 values; name the tilt's"):
        import_lerobot(tmp_path / "so101", tmp_path / "episodes", tilt="observation.state", meta=META, progress=False)
    with pytest.raises(LeRobotError, match=r"\[features.observation.state.names\]: no 'elbow'"):
        import_lerobot(tmp_path / "so101", tmp_path / "episodes", tilt="observation.state:elbow", progress=False)
    with pytest.raises(LeRobotError, match=r"\[features.observation.images.side\]: not a video feature"):
        import_lerobot(tmp_path / "so101", tmp_path / "episodes", camera="observation.images.side",
                       tilt="observation.state:5", progress=False)


def test_nothing_is_overwritten(exported, episodes, tmp_path):
    out, _ = exported
    with pytest.raises(LeRobotError, match="already exists"):
        export_lerobot(episodes, out, progress=False)
    import_lerobot(out, tmp_path / "imported", progress=False)
    with pytest.raises(LeRobotError, match="already exists; an import does not overwrite"):
        import_lerobot(out, tmp_path / "imported", progress=False)


def test_an_invalid_episode_is_named_and_nothing_is_exported(episodes_copy, tmp_path):
    first = fmt.find_episodes(episodes_copy)[0]
    (first / fmt.KINEMATICS).write_text("timestamp,vx\n0,0\n")
    with pytest.raises(LeRobotError, match=rf"{first.name}: kinematics.csv \[.*\]: missing columns"):
        export_lerobot(episodes_copy, tmp_path / "out", progress=False)
    assert not (tmp_path / "out").exists() and not (tmp_path / "out.partial").exists()


def _edit_info(root, **kw):
    info = json.loads((root / "meta/info.json").read_text())
    info.update(kw)
    (root / "meta/info.json").write_text(json.dumps(info))


def _edit_episodes(root, **kw):
    path = root / "meta/episodes/chunk-000/file-000.parquet"
    eps = pd.read_parquet(path)
    for k, v in kw.items():
        eps[k] = v
    eps.to_parquet(path, index=False)


@pytest.mark.parametrize("episode_id", ["../../outside/x", "/etc/x", "..", ""])
def test_an_episode_id_that_is_a_path_is_refused_and_nothing_is_written_outside(tmp_path, episode_id):
    _foreign_dataset(tmp_path / "so101")
    with pytest.raises(LeRobotError, match=r"meta/episodes: episode 0, episode_id \(from meta_defaults\)"):
        import_lerobot(tmp_path / "so101", tmp_path / "out" / "episodes", tilt="observation.state:wrist_roll",
                       meta={**META, "episode_id": episode_id}, tilt_axis="-wx", progress=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "so101"]
    assert not any((tmp_path / "out").rglob("*.mp4"))
