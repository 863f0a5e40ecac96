"""Rounds of the fill network's aggregation on drawn design scenes (issue 38: the product's round 4,
aggregate_fill4, and the laboratory's stage drawn_fill_round on top of it): a round pours only design
scenes the decision trials do not, never the report draw, and the laboratory's round trains the
shipped fill network again with its own round's code on scenes no product round poured."""

import pytest
from omegaconf import OmegaConf

from ehil.config import compose
from ehil.evaluation.aggregate import plan_rollouts, round_scenes
from ehil.evaluation.drawn_round import copy_networks, round_config
from ehil.evaluation.online import plan_trials
from ehil.evaluation.rule_ablation import steep_source_trials
from ehil.sim.scenes import get_scene
from ehil.vocabulary import lambda_path, model_path
from ehil.vocabulary.scenes import draws


def test_a_round_pours_design_scenes_the_design_trials_do_not_and_never_the_report_draw():
    spec = {"draw": "design", "first": 1100, "count": 80}
    where = "train.fill_dagger4.rollouts.scenes"
    assert round_scenes(spec, 40, where) == list(range(1100, 1180))
    assert round_scenes([18, 19], 40, where) == [18, 19]  # the training scenes, as rounds 1-3 pour
    with pytest.raises(ValueError, match=r"fill_dagger4.rollouts.scenes: scene 1030 is a design trial's.*1000-1039"):
        round_scenes({**spec, "first": 1030}, 40, where)
    report = draws()["report"].start
    with pytest.raises(ValueError, match="leave the design draw's band 1000-1999"):
        round_scenes({**spec, "first": report}, 40, where)
    with pytest.raises(ValueError, match="leave the design draw's band"):
        round_scenes({**spec, "first": 1990, "count": 20}, 40, where)
    with pytest.raises(ValueError, match=f"scene {report} is the report draw's"):
        round_scenes([18, report], 40, where)
    with pytest.raises(ValueError, match=r"drawn scenes are \{draw: design"):
        round_scenes({**spec, "draw": "report"}, 40, where)


def round_trials(cfg, r, round_number):
    ids = round_scenes(r.scenes, int(cfg.evaluate.rule_ablation.scenes), "x")
    return plan_rollouts(ids, int(r.trials_per_scene), int(cfg.seed), int(r.seed_offset), "ehil_fill_ends_pour",
                         round_number, list(r.situations), int(cfg.data.label.n_states))


def test_no_drawn_rollout_shares_a_world_seed_with_a_design_or_report_trial_or_another_round():
    cfg = compose()
    product = round_trials(cfg, cfg.train.fill_dagger4.rollouts, 4)  # stage aggregate_fill4
    fifth = round_trials(cfg, cfg.train.fill_dagger5.rollouts, 5)  # stage aggregate_fill5, in drawn bowls
    lab = round_trials(cfg, cfg.laboratory.drawn_fill_round.rollouts, 6)  # stage drawn_fill_round, on round 5
    assert {t.case for t in product} == {"round4", "round4_initial"} and len(product) == 160 and len(fifth) == 160
    assert {get_scene(t.scene).shape for t in fifth} == {get_scene(t.scene).shape for t in lab} == {"bowl"}
    assert not {t.scene for t in product} & {t.scene for t in lab} and not {t.scene for t in fifth} & {t.scene for t in lab}
    assert not {t.scene for t in product} & {t.scene for t in fifth}
    n = int(cfg.data.label.n_states)
    seeds = set()
    for draw, extra in (("design", {"scenes": cfg.evaluate.rule_ablation.scenes,
                                    "trials_per_scene": cfg.evaluate.rule_ablation.trials_per_scene}), ("report", {})):
        ev = OmegaConf.merge(cfg.evaluate, {"drawn": {"draw": draw, **extra}})
        seeds |= {t.seed for t in plan_trials(ev, n, suites=("drawn",), methods=["ehil_fill_ends_pour"])}
    a = cfg.evaluate.rule_ablation  # and the design trials of sources that pour only far over, which no round pours
    steep = steep_source_trials(a.steep_source, str(a.draw), int(cfg.evaluate.seed), ["ehil_fill_ends_pour"])
    assert not {t.scene for t in steep} & {t.scene for r in (product, fifth, lab) for t in r}
    seeds |= {t.seed for t in steep}
    assert len(seeds) == 320 + len(steep)
    for rollouts in (product, fifth, lab):
        assert not seeds & {t.seed for t in rollouts}
    assert not {t.seed for t in product} & {t.seed for t in lab} and not {t.seed for t in fifth} & {t.seed for t in lab}
    # round 5's scene 1099 has round 4's scene 1100's world seeds (another scene: the same nuisances), and no other
    assert {t.seed for t in product} & {t.seed for t in fifth} == {100 * 1099 + 900, 100 * 1099 + 901}


def test_the_round_trains_the_shipped_network_from_its_weights_on_every_rounds_frames(tmp_path):
    cfg = compose()
    lab = cfg.laboratory.drawn_fill_round
    rc = round_config(cfg, lab, "ehil_fill_tilt_on", tmp_path / "models", tmp_path / "rollouts", tmp_path / "ckpt")
    d = rc.train.fill_dagger5
    assert d.init_from == "fill_dagger5" and d.lr == lab.lr and rc.train.epochs.fill_dagger5 == lab.epochs
    assert list(d.earlier_rollouts) == [cfg.train[n].rollouts.out_dir for n in
                                        ("fill_dagger", "fill_dagger2", "fill_dagger3", "fill_dagger4", "fill_dagger5")]
    assert d.rollouts.out_dir == str(tmp_path / "rollouts") and d.rollouts.method == "ehil_fill_tilt_on"
    assert list(d.rollouts.scenes) == list(lab.rollouts.scenes) and list(d.rollouts.situations) == ["empty", "initial"]
    assert rc.train.out_dir == str(tmp_path / "models") and rc.train.checkpoints_dir == str(tmp_path / "ckpt")
    assert d.augment == cfg.train.fill_dagger3.augment  # the rounds' own augmentation, camera pipeline included
    assert cfg.train.fill_dagger5.init_from == "fill_dagger4"  # the product's config is left as it was
    with pytest.raises(ValueError, match="laboratory.drawn_fill_round.network: 'fill'"):
        round_config(cfg, OmegaConf.merge(lab, {"network": "fill"}), "ehil_fill_tilt_on", tmp_path, tmp_path, tmp_path)
    again = lab.copy()
    OmegaConf.update(again, "rollouts.scenes", {"draw": "design", "first": 1150, "count": 30}, merge=False)  # round 4's
    with pytest.raises(ValueError, match=r"scenes 1150-1179 are poured by the product's round \(train.fill_dagger4"):
        round_config(cfg, again, "ehil_fill_tilt_on", tmp_path, tmp_path, tmp_path)
    bowls = OmegaConf.merge(lab, {"rollouts": {"scenes": [1040, 1044]}})  # round 5's
    with pytest.raises(ValueError, match=r"scenes 1040-1044 are poured by the product's round \(train.fill_dagger5"):
        round_config(cfg, bowls, "ehil_fill_tilt_on", tmp_path, tmp_path, tmp_path)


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
