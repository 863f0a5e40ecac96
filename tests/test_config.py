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


def test_load_params_applies_dotted_overrides(tmp_path):
    p = tmp_path / "params.yaml"
    p.write_text((ROOT / "params.yaml").read_text())
    cfg = load_params(p, ["data.label.n_states=10"])
    assert cfg.data.label.n_states == 10
    assert cfg.data.ingest.fps == 25
