"""Saving and loading trained networks: a state dict plus the config that rebuilds the network.

Loaded with ``torch.load(weights_only=True)``: tensors and plain values only, no pickled code.
"""

from __future__ import annotations

from pathlib import Path

import torch
from torch import nn

from ehil.models.networks import ActionNet, ActNet, BCNet, FeatureTrunk, FillNet, PhaseNet, StateNet

KINDS = ("phase", "state", "action", "bc", "fill", "act")


def build(kind: str, model_cfg: dict, n_states: int, in_features: int | None = None) -> nn.Module:
    t = model_cfg["trunk"]

    def trunk():
        return FeatureTrunk(tuple(t["widths"]), tuple(t["blocks"]), int(t["stem_channels"]), int(t["stem_kernel"]),
                            stem_pool=bool(t.get("stem_pool", True)))

    drop = float(model_cfg.get("dropout", 0.0))
    if kind == "phase":
        return PhaseNet(trunk(), tuple(model_cfg["phase_head"]), 4, drop)
    if kind == "state":
        return StateNet(trunk(), tuple(model_cfg["state_head"]), n_states + 2, int(model_cfg["shared_layers"]), drop)
    if kind == "action":
        return ActionNet(int(in_features), tuple(model_cfg["action_head"]))
    if kind == "bc":
        return BCNet(trunk(), tuple(model_cfg["action_head"]))
    if kind == "fill":  # F2's fully connected layers, one output
        return FillNet(trunk(), tuple(model_cfg["state_head"]))
    if kind == "act":  # the ACT-style baseline (model.act: its transformer and chunk)
        a = model_cfg["act"]
        return ActNet(trunk(), int(a["chunk"]), int(a["d_model"]), int(a["heads"]), int(a["encoder_layers"]),
                      int(a["decoder_layers"]), int(a["feedforward"]), float(a["dropout"]))
    raise ValueError(f"unknown network kind {kind!r} (expected one of {KINDS})")


def save(path, net: nn.Module, kind: str, model_cfg: dict, n_states: int, **extra) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    doc = {"kind": kind, "model": model_cfg, "n_states": n_states, "state_dict": net.state_dict(), **extra}
    if kind == "action":
        doc["in_features"] = net.fc[0].in_features if len(net.fc) else net.out.in_features
    torch.save(doc, path)
    return path


def load(path) -> tuple[nn.Module, dict]:
    """The network (in eval mode) and the saved document (config, extras)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no trained network (run its training stage first)")
    doc = torch.load(path, map_location="cpu", weights_only=True)
    net = build(doc["kind"], doc["model"], int(doc["n_states"]), doc.get("in_features"))
    net.load_state_dict(doc["state_dict"])
    return net.eval(), doc
