"""The Hydra groups in conf/ compose to the committed params.yaml that `dvc repro` reads."""

import yaml
from conftest import ROOT
from omegaconf import OmegaConf

from ehil.config import compose, load_params


def test_conf_composes_to_committed_params_yaml():
    composed = OmegaConf.to_container(compose(config_dir=ROOT / "conf"), resolve=True)
    committed = yaml.safe_load((ROOT / "params.yaml").read_text())
    assert composed == committed, "params.yaml is stale: recompose it from conf/ (see README, 'Configuration')"


def test_profiles_change_what_they_should():
    smoke = compose(["profile=smoke"], config_dir=ROOT / "conf")
    paper = compose(["profile=paper"], config_dir=ROOT / "conf")
    assert smoke.profile == "smoke" and paper.profile == "paper"
    assert list(smoke.world.resolution) == [160, 120]
    assert list(paper.data.ingest.resolution) == [640, 480]
    assert len(smoke.data.episodes.seen_scenes) < 20


def test_the_ablation_ships_every_registered_method_and_otherwise_the_default_bundle():
    from ehil.policy.methods import known_methods

    default = OmegaConf.to_container(compose(config_dir=ROOT / "conf").deploy, resolve=True)
    ablation = OmegaConf.to_container(compose(["deploy=ablation"], config_dir=ROOT / "conf").deploy, resolve=True)
    # every registered variant beside the paper's EHIL (a new one is measured there, on the same trials) ...
    assert ablation["methods"][:2] == ["ehil", "bc"] and sorted(ablation["methods"]) == sorted(known_methods(ROOT / "conf"))
    assert set(default["methods"]) < set(ablation["methods"])  # ... the default's among them
    assert {**ablation, "methods": default["methods"]} == default  # and nothing else changed


def test_load_params_applies_dotted_overrides(tmp_path):
    p = tmp_path / "params.yaml"
    p.write_text((ROOT / "params.yaml").read_text())
    cfg = load_params(p, ["data.label.n_states=10"])
    assert cfg.data.label.n_states == 10
    assert cfg.data.ingest.fps == 25


def test_a_profile_chosen_once_survives_dvc_exp_run(tmp_path):
    """`python -m ehil.config --profile smoke`, then `dvc exp run -S seed=1` (DVC's own Hydra
    composition, in a scratch repo with the project's conf/): params.yaml is still smoke, and
    DVC's rewrite differs from ours in the seed line only (the same composer and writer)."""
    import os
    import shutil
    import subprocess
    import sys

    repo = tmp_path / "repo"
    repo.mkdir()
    shutil.copytree(ROOT / "conf", repo / "conf")
    (repo / "dvc.yaml").write_text("stages:\n  show:\n    cmd: python -c \"print(open('params.yaml').read())\" > shown.txt\n"
                                   "    params: [seed, profile, world.resolution]\n    outs: [shown.txt]\n")
    env = {**os.environ, "DVC_NO_ANALYTICS": "1", "PATH": f"{os.path.dirname(sys.executable)}{os.pathsep}{os.environ['PATH']}"}
    run = lambda *cmd: subprocess.run(cmd, cwd=repo, env=env, capture_output=True, text=True)  # noqa: E731
    for cmd in (["git", "init", "-q"], [sys.executable, "-m", "dvc", "init", "-q"],
                [sys.executable, "-m", "dvc", "config", "hydra.enabled", "true"],
                [sys.executable, "-m", "ehil.config", "--profile", "smoke"]):
        res = run(*cmd)
        assert res.returncode == 0, f"{cmd}: {res.stderr}"
    ours = (repo / "params.yaml").read_text()
    assert yaml.safe_load(ours)["profile"] == "smoke" and "config_name = smoke" in (repo / ".dvc/config.local").read_text()
    for cmd in (["git", "add", "-A"], ["git", "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "smoke"],
                [sys.executable, "-m", "dvc", "exp", "run", "-S", "seed=1"]):
        res = run(*cmd)
        assert res.returncode == 0, f"{cmd}: {res.stdout[-2000:]} {res.stderr[-2000:]}"
    theirs = (repo / "params.yaml").read_text()
    composed = yaml.safe_load(theirs)
    assert composed["profile"] == "smoke" and composed["seed"] == 1 and composed["world"]["resolution"] == [160, 120]
    changed = [(a, b) for a, b in zip(ours.splitlines(), theirs.splitlines()) if a != b]
    assert len(ours.splitlines()) == len(theirs.splitlines()) and changed == [("seed: 0", "seed: 1")], changed


def test_profile_as_an_override_is_refused_with_the_way_to_choose_one(capsys):
    from ehil.config import main

    assert main(["profile=smoke"]) == 2
    assert "--profile" in capsys.readouterr().err
