"""One more round of the fill network's aggregation on drawn design scenes (issue 38, the
laboratory's stage drawn_fill_round): the round pours only design scenes the decision trials do
not, never the report draw, and trains the shipped fill network again with its own round's code."""

import pytest
from omegaconf import OmegaConf

from ehil.config import compose
from ehil.evaluation.aggregate import plan_rollouts
from ehil.evaluation.drawn_round import copy_networks, round_config, round_scenes
from ehil.evaluation.online import plan_trials
from ehil.vocabulary import lambda_path, model_path
from ehil.vocabulary.scenes import draws


def node(**rollouts):
    base = {"first": 1100, "scenes": 80, "trials_per_scene": 2, "situations": ["empty", "initial"],
            "seed_offset": 800, "keep_stride": 4, "keep_above": 0.8}
    return OmegaConf.create({"network": "fill_dagger3", "epochs": 2, "lr": 1e-4, "rollouts": {**base, **rollouts}})


def test_the_round_pours_design_scenes_the_design_trials_do_not_and_never_the_report_draw():
    assert round_scenes(node(), 40) == list(range(1100, 1180))
    with pytest.raises(ValueError, match=r"design trials pour scenes 1000-1039.*1040 or later"):
        round_scenes(node(first=1030), 40)
    report = draws()["report"].start
    with pytest.raises(ValueError, match="leave the design draw's band 1000-1999"):
        round_scenes(node(first=report), 40)
    with pytest.raises(ValueError, match="leave the design draw's band"):
        round_scenes(node(first=1990, scenes=20), 40)


def test_no_rollout_of_the_round_shares_a_world_seed_with_a_design_or_report_trial():
    cfg = compose()
    ids = round_scenes(cfg.laboratory.drawn_fill_round, int(cfg.evaluate.rule_ablation.scenes))
    r = cfg.laboratory.drawn_fill_round.rollouts
    rollouts = plan_rollouts(ids, int(r.trials_per_scene), int(cfg.seed), int(r.seed_offset), "ehil_fill_ends_pour",
                             4, list(r.situations), int(cfg.data.label.n_states))
    assert {t.case for t in rollouts} == {"round4", "round4_initial"}
    n = int(cfg.data.label.n_states)
    seeds = set()
    for draw, extra in (("design", {"scenes": cfg.evaluate.rule_ablation.scenes,
                                    "trials_per_scene": cfg.evaluate.rule_ablation.trials_per_scene}), ("report", {})):
        ev = OmegaConf.merge(cfg.evaluate, {"drawn": {"draw": draw, **extra}})
        seeds |= {t.seed for t in plan_trials(ev, n, suites=("drawn",), methods=["ehil_fill_ends_pour"])}
    assert len(seeds) == 320 and not seeds & {t.seed for t in rollouts}


def test_the_round_trains_the_shipped_network_from_its_weights_on_every_rounds_frames(tmp_path):
    cfg = compose()
    lab = cfg.laboratory.drawn_fill_round
    rc = round_config(cfg, lab, "ehil_fill_ends_pour", tmp_path / "models", tmp_path / "rollouts", tmp_path / "ckpt")
    d = rc.train.fill_dagger3
    assert d.init_from == "fill_dagger3" and d.lr == lab.lr and rc.train.epochs.fill_dagger3 == lab.epochs
    assert list(d.earlier_rollouts) == [cfg.train.fill_dagger.rollouts.out_dir, cfg.train.fill_dagger2.rollouts.out_dir,
                                        cfg.train.fill_dagger3.rollouts.out_dir]
    assert d.rollouts.out_dir == str(tmp_path / "rollouts") and d.rollouts.method == "ehil_fill_ends_pour"
    assert list(d.rollouts.scenes) == list(range(1100, 1180)) and list(d.rollouts.situations) == ["empty", "initial"]
    assert rc.train.out_dir == str(tmp_path / "models") and rc.train.checkpoints_dir == str(tmp_path / "ckpt")
    assert d.augment == cfg.train.fill_dagger3.augment  # the round's own augmentation, camera pipeline included
    assert cfg.train.fill_dagger3.init_from == "fill_dagger2"  # the product's config is left as it was
    with pytest.raises(ValueError, match="laboratory.drawn_fill_round.network: 'fill'"):
        round_config(cfg, OmegaConf.merge(lab, {"network": "fill"}), "ehil_fill_ends_pour", tmp_path, tmp_path, tmp_path)


def test_the_networks_are_copied_so_the_round_never_writes_the_products(tmp_path):
    src, dst = tmp_path / "models", tmp_path / "lab"
    for name in ("phase", "fill_dagger3"):
        model_path(src, name).parent.mkdir(parents=True)
        model_path(src, name).write_bytes(name.encode())
    lambda_path(src).write_text('{"lambda": 0.2}')
    copy_networks(src, dst, ("phase", "fill_dagger3"))
    model_path(dst, "fill_dagger3").write_bytes(b"the round's network")
    assert model_path(src, "fill_dagger3").read_bytes() == b"fill_dagger3"
    assert model_path(dst, "phase").read_bytes() == b"phase" and not model_path(dst, "phase").is_symlink()
    assert lambda_path(dst).read_text() == '{"lambda": 0.2}'
    copy_networks(src, dst, ("fill_dagger3",))  # again: the copy replaces what a run before left
    assert model_path(dst, "fill_dagger3").read_bytes() == b"fill_dagger3"
    with pytest.raises(ValueError, match="would overwrite the product's networks"):
        copy_networks(src, tmp_path / "." / "models", ("phase",))
    assert model_path(src, "phase").read_bytes() == b"phase"


def test_the_laboratory_plans_the_design_draw_on_rule_ablations_trials_and_the_report_draw_as_evaluate_online():
    from ehil.evaluation.hierarchy_dagger import plan_groups

    cfg = compose()
    n = int(cfg.data.label.n_states)
    plans = plan_groups(cfg, ["design", "report"], ["success"], ["ehil_fill_ends_pour"])
    assert list(plans) == ["design draw", "report draw", "success"]
    ra = cfg.evaluate.rule_ablation
    design = {t.scene for t in plans["design draw"]}
    assert design == set(range(draws()["design"].start, draws()["design"].start + int(ra.scenes)))
    assert len(plans["design draw"]) == int(ra.scenes) * int(ra.trials_per_scene)
    report = plan_trials(cfg.evaluate, n, suites=("drawn",), methods=["ehil_fill_ends_pour"])  # evaluate.drawn: report
    assert [t.seed for t in plans["report draw"]] == [t.seed for t in report]
    success = plan_trials(cfg.evaluate, n, suites=("success",), methods=["ehil_fill_ends_pour"])
    assert [(t.scene, t.seed) for t in plans["success"]] == [(t.scene, t.seed) for t in success]
