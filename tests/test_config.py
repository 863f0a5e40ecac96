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


def test_the_product_ships_three_methods_and_the_laboratory_ablates_every_one():
    from ehil.policy.methods import known_methods

    cfg = OmegaConf.to_container(compose(config_dir=ROOT / "conf"), resolve=True)
    assert cfg["deploy"]["methods"] == ["ehil", "bc", "ehil_fill_tilt_on"] == ["ehil", "bc", cfg["method"]["name"]]
    assert "lambda" not in cfg["evaluate"]["suites"]  # the lambda ablation is the laboratory's
    ablation = cfg["evaluate"]["ablation"]
    assert ablation["methods"] is None and "lambda" in ablation["suites"]  # null: every method known
    methods = known_methods(ROOT / "conf")
    assert methods[:2] == ["ehil", "bc"] and set(cfg["deploy"]["methods"]) < set(methods) and len(methods) == 20


def test_load_params_applies_dotted_overrides(tmp_path):
    p = tmp_path / "params.yaml"
    p.write_text((ROOT / "params.yaml").read_text())
    cfg = load_params(p, ["data.label.n_states=10"])
    assert cfg.data.label.n_states == 10
    assert cfg.data.ingest.fps == 25


def test_load_params_reads_overrides_as_hydra_does(tmp_path):
    """`~key` deletes (a rule left out, as `dvc exp run -S '~key'` leaves it out), `+key` adds,
    `++key` sets either way; what Hydra would refuse is refused, naming the override and the file."""
    import pytest

    p = tmp_path / "params.yaml"
    p.write_text((ROOT / "params.yaml").read_text())
    plain = load_params(p)
    assert OmegaConf.to_container(plain) == yaml.safe_load(p.read_text())  # no override: the file, as it is
    rule = next(iter(plain.method.rules))
    cfg = load_params(p, [f"~method.rules.{rule}", "+laboratory.note=why", "++seed=3",
                          "method.rules.lead_stop.lead_s=0.5"])
    assert rule not in cfg.method.rules and len(cfg.method.rules) == len(plain.method.rules) - 1
    assert cfg.laboratory.note == "why" and cfg.seed == 3 and cfg.method.rules.lead_stop.lead_s == 0.5
    assert load_params(p, ["~seed=0"]).get("seed", "gone") == "gone"
    refused = {"~method.rules.no_such_rule": "has no key method.rules.no_such_rule to delete",
               "sead=1": r"has no key sead \(add one with \+sead=1\)",
               "+seed=1": "seed is already in",
               "~seed=5": "seed is 0 in .*not 5; nothing deleted",
               "seed=1,2": "a sweep",
               "seed=[1": "overrides of",
               "method=ehil": "method is a mapping in .*a config group is chosen in conf/"}
    for override, message in refused.items():
        with pytest.raises(ValueError, match=message):
            load_params(p, [override])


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


def test_the_rounds_of_aggregation_are_written_once_and_agree_with_the_config():
    """dvc.yaml's foreach items name what DVC cannot look up from the config itself (nested
    interpolation): each must be what train.<network> says."""
    import yaml

    stages = yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"]
    cfg = OmegaConf.to_container(compose(config_dir=ROOT / "conf").train, resolve=True)
    rounds, trainings = stages["aggregate_fill"]["foreach"], stages["train_fill_dagger"]["foreach"]
    assert list(rounds) == list(trainings) == ["1", "2", "3", "4", "5"]
    for k, r in rounds.items():
        node = cfg[r["network"]]
        assert r["stage"] == "aggregate_fill" + ("" if k == "1" else k)
        assert r["rollouts"] == node["rollouts"]["out_dir"] and r["preset"] == node["rollouts"]["method"]
        assert r["init"] == node["init_from"] and len(node["earlier_rollouts"]) == int(k) - 1
        assert trainings[k] == {"network": r["network"], "init": r["init"], "rollouts": r["rollouts"]}
