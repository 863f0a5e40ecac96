"""Shared fixtures: a handful of short, low-resolution episodes recorded in the world
(the smoke profile's settings), and their ingested dataset."""

import contextlib
import shutil
import signal
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# Where test demonstrators slowed down (the label stage's demonstrators.json): the fill-paced presets' stop.
DEMONSTRATORS = {"retreat_fill": 0.93, "overshoot": 0.03, "episodes": 3}

# Deployment statistics of N = 8 as the label stage writes them (the safety limits of test bundles).
STATS = {
    "n_states": 8,
    "omega_bounds_per_state": {"0": [0.0, 1.6], "1": [0.0, 0.5], **{str(s): [0.015, 0.15] for s in range(2, 8)},
                               "8": [-0.26, -0.02], "9": [-1.0, -0.01]},
    "theta_bounds_per_phase": {"0": [0.0, 1.2], "1": [0.3, 1.4], "2": [1.0, 1.4], "3": [0.0, 1.4]},
    "omega_approach": 0.5,
    "omega_leave": -0.6,
}


def stats_limits():
    """The SafetyLimits of ``STATS`` (the controllers' tests' constraints)."""
    from ehil.policy.constraints import SafetyLimits

    return SafetyLimits.from_stats(STATS)


@pytest.fixture(autouse=True)
def _isolated_mlflow(tmp_path, monkeypatch):
    # Tests never write into the project's own store.
    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{tmp_path / 'mlflow.db'}")


@pytest.fixture()
def bounded():
    """``with bounded(seconds):`` fails the test with a TimeoutError when what it runs is still
    running after ``seconds`` (a pool that hangs), instead of blocking the whole test run."""

    @contextlib.contextmanager
    def within(seconds: int):
        def hangs(signum, frame):
            raise TimeoutError(f"still running after {seconds} s: it hangs")

        before = signal.signal(signal.SIGALRM, hangs)
        signal.alarm(seconds)
        try:
            yield
        finally:
            signal.alarm(0)
            signal.signal(signal.SIGALRM, before)

    return within


@pytest.fixture(scope="session")
def smoke_cfg():
    from ehil.config import compose

    return compose(["profile=smoke"], config_dir=ROOT / "conf")


@pytest.fixture(scope="session")
def recorded(tmp_path_factory, smoke_cfg):
    """Episode folders written by the world: scenes 1, 3 and 9, one pour each, plus scene 18."""
    from ehil.sim.record import plan_demonstrations, record_demonstration
    from ehil.sim.world import PhysicsConfig

    out = tmp_path_factory.mktemp("episodes")
    specs = plan_demonstrations(0, [1, 3, 9, 18], 1, [], 0, 3, pour_time_scale=0.5)
    rows = [record_demonstration(s, out, (160, 120), PhysicsConfig()) for s in specs]
    return out, rows


@pytest.fixture()
def episodes_copy(recorded, tmp_path):
    """A private, writable copy of the recorded episodes, for tests that break one."""
    src, _ = recorded
    dst = tmp_path / "episodes"
    shutil.copytree(src, dst)
    return dst


@pytest.fixture(scope="session")
def dataset(recorded, tmp_path_factory):
    from ehil.data.ingest import ingest

    src, _ = recorded
    out = tmp_path_factory.mktemp("dataset") / "dataset"
    ingest(src, out, (64, 48), workers=1, progress=False)
    return out


def smoke_training_cfg(dataset, smoke_cfg, root):
    """The smoke config over the recorded episodes' dataset, labelled under ``root`` with scene 18 as
    the test split (one pour per scene leaves no test episode by the split's rule), its models and
    checkpoints under ``root``."""
    import pandas as pd
    from omegaconf import OmegaConf

    from ehil.data.label import label_dataset

    root = Path(root)
    label_dataset(dataset, root / "labelled", 8, [1, 3, 9, 18], 0.25)
    path = root / "labelled" / "labels.parquet"
    labels = pd.read_parquet(path)
    labels.loc[labels.scene == 18, "split"] = "test"
    labels.to_parquet(path)
    return OmegaConf.merge(smoke_cfg, {
        "data": {"ingest": {"out_dir": str(dataset)}, "label": {"out_dir": str(root / "labelled")}},
        "train": {"out_dir": str(root / "models"), "checkpoints_dir": str(root / "checkpoints")},
        "trainer": {"enable_progress_bar": False}})


def write_untrained_networks(models_dir, model_cfg: dict, n_states: int, view: dict | None = None) -> Path:
    """Untrained networks of every kind (and, with ``view``, the target-view F2 and the fill networks) under ``models_dir``,
    saved as the training stages save them: what export and the runtime cannot tell from trained ones."""
    from ehil.models import io

    state = io.build("state", model_cfg, n_states)
    nets = [("phase", io.build("phase", model_cfg, n_states), "phase", {}), ("state", state, "state", {}),
            ("action", io.build("action", model_cfg, n_states, state.embed_features), "action", {"output_scale": 0.1}),
            ("bc", io.build("bc", model_cfg, n_states), "bc", {"output_scale": 1.0, "horizon_s": 0.4})]
    if view is not None:
        nets.append(("state_target", io.build("state", model_cfg, n_states), "state", {"view": view}))
        from ehil.policy.methods import FILL_NETWORKS

        for folder in FILL_NETWORKS:  # each with its own random weights
            nets.append((folder, io.build("fill", model_cfg, n_states), "fill", {"view": view}))
    for folder, net, kind, extra in nets:
        io.save(Path(models_dir) / folder / "model.pt", net, kind, model_cfg, n_states, **extra)
    return Path(models_dir)


def write_view_bundle(root, model_cfg: dict, n_states: int, box, methods, seed: int) -> Path:
    """``root/models``: untrained networks (seeded) with the target's view ``box`` at 36x25, and
    ``root/bundle``: the bundle of ``methods`` exported from them."""
    import torch

    from ehil.deploy.export import write_bundle
    from ehil.policy.constraints import SafetyLimits

    root = Path(root)
    torch.manual_seed(seed)
    write_untrained_networks(root / "models", model_cfg, n_states, view={"name": "target", "box": box, "resize": [36, 25]})
    write_bundle(root / "bundle", root / "models", SafetyLimits.from_stats(STATS), 0.2, (64, 48), methods=methods,
                 demonstrators=DEMONSTRATORS)
    return root


def view_training_cfg(recorded, dataset, smoke_cfg, tmp, box, train: dict | None = None):
    """The smoke config over the recorded episodes with their target's view ingested at 36x25
    (``box``) and labelled under ``tmp``, scene 18 as the test split (one pour per scene leaves no
    test episode otherwise); ``train``: more of the config's ``train`` block."""
    import pandas as pd
    from omegaconf import OmegaConf

    from ehil.data.ingest import ingest
    from ehil.data.label import label_dataset

    tmp = Path(tmp)
    view_dir = tmp / "dataset_target_view"
    ingest(recorded[0], view_dir, (36, 25), workers=1, progress=False, box=box)
    label_dataset(dataset, tmp / "labelled", 8, [1, 3, 9, 18], 0.25)
    labels = pd.read_parquet(tmp / "labelled" / "labels.parquet")
    labels.loc[labels.scene == 18, "split"] = "test"
    labels.to_parquet(tmp / "labelled" / "labels.parquet")
    return OmegaConf.merge(smoke_cfg, {
        "data": {"ingest": {"out_dir": str(dataset)}, "label": {"out_dir": str(tmp / "labelled")},
                 "target_view": {"out_dir": str(view_dir), "box": list(box), "resolution": [36, 25]}},
        "train": {"out_dir": str(tmp / "models"), "checkpoints_dir": str(tmp / "checkpoints"), **(train or {})},
        "trainer": {"enable_progress_bar": False}})


CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  "--autoplay-policy=no-user-gesture-required", "--window-size=1600,1000")


@pytest.fixture()
def render_page(tmp_path):
    """``render_page(page) -> DOM``: ``page`` (a file, served with its folder on loopback HTTP, or
    the URL of a page a local server serves),
    Debian's headless Chromium (the README's test command installs it) loads it, runs its
    scripts for ``wait_ms`` of virtual time and prints the DOM. No network is reached: the flags
    switch off Chromium's background connections."""
    import functools
    import subprocess
    import threading
    from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer

    exe = shutil.which("chromium")
    assert exe, "Debian's chromium is not installed: the README's test command installs it (apt-get install chromium)"
    servers = []

    def render(page, wait_ms: int = 5000) -> str:
        if isinstance(page, str) and page.startswith("http"):  # a page a server already serves
            url = page
        else:
            page = Path(page)
            handler = functools.partial(SimpleHTTPRequestHandler, directory=str(page.parent))
            handler.log_message = lambda *a, **k: None
            server = ThreadingHTTPServer(("127.0.0.1", 0), handler)
            servers.append(server)
            threading.Thread(target=server.serve_forever, daemon=True).start()
            url = f"http://127.0.0.1:{server.server_address[1]}/{page.name}"
        profile = tmp_path / f"chromium-profile-{len(list(tmp_path.glob('chromium-profile-*')))}"
        out = subprocess.run([exe, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", f"--virtual-time-budget={wait_ms}",
                              "--dump-dom", url], capture_output=True, text=True, timeout=120)
        assert out.returncode == 0, out.stderr[-2000:]
        return out.stdout

    yield render
    for server in servers:
        server.shutdown()
        server.server_close()
