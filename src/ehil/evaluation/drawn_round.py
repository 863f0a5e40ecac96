"""One more round of the fill network's data aggregation on drawn scenes (issue 38, the laboratory's
stage ``drawn_fill_round``): does the fill network read the fill on containers and drinks nobody
designed for better once it has seen more of them? It decided the product's round 4
(``aggregate_fill4``, on round 3's network); it now asks the same of a round on top of round 4's.

The shipped method pours into drawn scenes of the *design* draw that no design trial and no product
round pours (``ehil.evaluation.aggregate.round_scenes``); each kept view is labelled
with the target's true fill, as a scale under the target labels it on a rig (a label, never the
controller's input). The fill network the method ships trains again from its weights on the
demonstrations, every earlier round's frames and these, with its round's own code and settings
(``ehil.training.stages``), as one more round of the paper's DAgger-style aggregation would. No
rule or threshold changes. Both networks then run the same trials, so each figure is paired."""

from __future__ import annotations

import shutil
from pathlib import Path

from omegaconf import OmegaConf

from ehil.evaluation.aggregate import ROUNDS, round_scenes
from ehil.vocabulary import lambda_path, model_path


def round_config(cfg, node, method: str, lab_models, rollouts_dir, checkpoints_dir):
    """The config that runs the round with the fill network's own round code: ``train.<network>``
    (``laboratory.drawn_fill_round.network``, one of the rounds' networks) starts from that network,
    keeps every earlier round's frames and this round's (``rollouts_dir``), and writes to
    ``lab_models``; its rollouts are ``method``'s pours on the round's scenes."""
    network = str(node.network)
    if network not in ROUNDS.values():
        raise ValueError(f"laboratory.drawn_fill_round.network: {network!r}; a round's network, one of "
                         f"{', '.join(ROUNDS.values())}")
    d, r = cfg.train[network], node.rollouts
    where = "laboratory.drawn_fill_round.rollouts.scenes"
    scenes = round_scenes(r.scenes, int(cfg.evaluate.rule_ablation.scenes), where)
    for other in ROUNDS.values():  # scenes a product round poured are not new to the network
        poured = set(round_scenes(cfg.train[other].rollouts.scenes, int(cfg.evaluate.rule_ablation.scenes),
                                  f"train.{other}.rollouts.scenes")) & set(scenes)
        if poured:
            raise ValueError(f"{where}: scenes {min(poured)}-{max(poured)} are poured by the product's round "
                             f"(train.{other}.rollouts.scenes); the round pours scenes no round has")
    folders = [str(f) for f in (*(d.get("earlier_rollouts") or ()), d.rollouts.out_dir)]
    rc = OmegaConf.merge(cfg, {"train": {
        "out_dir": str(lab_models), "checkpoints_dir": str(checkpoints_dir), "epochs": {network: int(node.epochs)},
        network: {"init_from": network, "lr": float(node.lr), "earlier_rollouts": folders, "rollouts": {
            "out_dir": str(rollouts_dir), "method": str(method),
            "trials_per_scene": int(r.trials_per_scene), "seed_offset": int(r.seed_offset),
            "keep_stride": int(r.keep_stride), "keep_above": float(r.keep_above),
            "situations": [str(s) for s in r.situations]}}}})
    OmegaConf.update(rc, f"train.{network}.rollouts.scenes", scenes, merge=False)  # ids, whatever the product's form
    return rc


def copy_networks(models_dir, lab_models, networks) -> None:
    """The method's networks and the tuned lambda copied (not linked: the round overwrites its own
    network there) into the laboratory's models folder."""
    lab_models = Path(lab_models)
    if lab_models.resolve() == Path(models_dir).resolve():
        raise ValueError(f"laboratory.drawn_fill_round.out_dir: its models folder {lab_models} is the product's "
                         f"{models_dir}; the round would overwrite the product's networks")
    for name in networks:
        src, dst = model_path(models_dir, name), model_path(lab_models, name)
        if dst.parent.exists():
            shutil.rmtree(dst.parent)
        shutil.copytree(src.parent, dst.parent)
    shutil.copyfile(lambda_path(models_dir), lambda_path(lab_models))
