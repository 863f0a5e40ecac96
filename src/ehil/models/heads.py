"""The networks as the deployment bundle ships them: preprocessed images in, probabilities and
SI units out (what ``ehil.policy.methods`` wraps each trained network in before export)."""

from __future__ import annotations

import torch
from torch import nn


class Probabilities(nn.Module):
    """A classifier's softmax: F1's P(c)."""

    def __init__(self, net):
        super().__init__()
        self.net = net

    def forward(self, x):
        return torch.softmax(self.net(x), dim=-1)


class StateAndFeatures(nn.Module):
    """F2's P(s) and f(.), the features F3 reads, from one pass of the trunk."""

    def __init__(self, net):
        super().__init__()
        self.net = net

    def forward(self, x):
        f = self.net.embed(x)
        return torch.softmax(self.net.classify(f), dim=-1), f


class Scaled(nn.Module):
    """A regression network's output in SI units (rad/s for F3, rad for BC)."""

    def __init__(self, net, scale: float):
        super().__init__()
        self.net, self.scale = net, float(scale)

    def forward(self, x):
        return self.net(x) * self.scale
