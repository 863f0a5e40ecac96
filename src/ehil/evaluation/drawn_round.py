"""A round of the fill network's data aggregation on drawn scenes (issue 38, the laboratory's stage
``drawn_fill_round``): does the fill network read the fill on containers and drinks nobody
designed for once it has seen some?

The shipped method pours into drawn scenes of the *design* draw that no design trial pours (the
decision trials are the draw's first ``evaluate.rule_ablation.scenes``); each kept view is labelled
with the target's true fill, as a scale under the target labels it on a rig (a label, never the
controller's input). The fill network the method ships trains again from its weights on the
demonstrations, every earlier round's frames and these, with its round's own code and settings
(``ehil.training.stages``), as one more round of the paper's DAgger-style aggregation would. No
rule or threshold changes. Both networks then run the same trials, so each figure is paired."""

from __future__ import annotations

import shutil
from pathlib import Path

from omegaconf import OmegaConf

from ehil.evaluation.aggregate import ROUNDS
from ehil.vocabulary import lambda_path, model_path
from ehil.vocabulary.scenes import draws


def round_scenes(node, decision_scenes: int) -> list[int]:
    """The round's scene ids (``laboratory.drawn_fill_round.rollouts``: ``first`` .. ``first + scenes - 1``
    of the design draw), refused where one lies outside the design draw's band or among the design
    trials' scenes (the band's first ``decision_scenes``): the decision is made on scenes the round
    never poured, and the report draw is never poured."""
    r = node.rollouts
    band = draws()["design"]
    first, n = int(r.first), int(r.scenes)
    ids = list(range(first, first + n))
    if n < 1 or first not in band or ids[-1] not in band:
        raise ValueError(f"laboratory.drawn_fill_round.rollouts: scenes {first}-{first + n - 1} leave the design "
                         f"draw's band {band.start}-{band.stop - 1} (the report draw is run only to report)")
    decided = range(band.start, band.start + int(decision_scenes))
    if first < decided.stop:
        raise ValueError(f"laboratory.drawn_fill_round.rollouts.first: {first}; the design trials pour scenes "
                         f"{decided.start}-{decided.stop - 1} (evaluate.rule_ablation.scenes), so the round starts "
                         f"at {decided.stop} or later")
    return ids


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
    folders = [str(f) for f in (*(d.get("earlier_rollouts") or ()), d.rollouts.out_dir)]
    return OmegaConf.merge(cfg, {"train": {
        "out_dir": str(lab_models), "checkpoints_dir": str(checkpoints_dir), "epochs": {network: int(node.epochs)},
        network: {"init_from": network, "lr": float(node.lr), "earlier_rollouts": folders, "rollouts": {
            "out_dir": str(rollouts_dir), "method": str(method),
            "scenes": round_scenes(node, int(cfg.evaluate.rule_ablation.scenes)),
            "trials_per_scene": int(r.trials_per_scene), "seed_offset": int(r.seed_offset),
            "keep_stride": int(r.keep_stride), "keep_above": float(r.keep_above),
            "situations": [str(s) for s in r.situations]}}}})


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
