"""The paper's networks (Fig. 5), with the residual blocks written out (no torchvision).

The feature extractor: a convolution and max pooling, residual blocks (two 3x3
convolutions, batch norm and ReLU after each, a shortcut with element-wise
addition, stride 2 where the feature map shrinks), average pooling, flatten.
With widths (64, 128, 256, 512) and (3, 4, 6, 3) blocks it is ResNet-34's trunk:
1 + 2 * 16 = 33 convolutions (the 1x1 projection shortcuts not counted).

F1 (PhaseNet): trunk + fully connected layers -> 4 phases.
F2 (StateNet): the same trunk + more fully connected layers -> N + 2 states,
initialised from F1. f(.) is F2's trunk and its first ``shared`` FC layers.
F3 (ActionNet): fully connected layers + a linear output on f(.), f frozen.
BC (BCNet): trunk + F3's fully connected layers, end to end, pixels -> angle.
FillNet: trunk + F2's fully connected layers -> the target's fill V / V_all (not the paper's: the
stop of method ehil_fill_stop reads it).
ActNet: an ACT-style policy (Zhao et al. 2023, "action chunking with transformers"; not the
paper's: the baseline a user would pick today): the trunk's feature map as tokens, a transformer
encoder over them, a decoder whose queries are the steps of a chunk -> the next ``chunk`` tilts.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn


class BasicBlock(nn.Module):
    def __init__(self, c_in: int, c_out: int, stride: int = 1):
        super().__init__()
        self.conv1 = nn.Conv2d(c_in, c_out, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(c_out)
        self.conv2 = nn.Conv2d(c_out, c_out, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(c_out)
        self.relu = nn.ReLU(inplace=True)
        self.shortcut = nn.Identity()
        if stride != 1 or c_in != c_out:  # projection where the feature map changes size
            self.shortcut = nn.Sequential(nn.Conv2d(c_in, c_out, 1, stride, bias=False), nn.BatchNorm2d(c_out))

    def forward(self, x):
        y = self.relu(self.bn1(self.conv1(x)))
        y = self.bn2(self.conv2(y))
        return self.relu(y + self.shortcut(x))


class FeatureTrunk(nn.Module):
    """Convolution, max pooling, residual stages, average pooling, flatten."""

    def __init__(self, widths: Sequence[int] = (64, 128, 256, 512), blocks: Sequence[int] = (3, 4, 6, 3),
                 stem_channels: int = 64, stem_kernel: int = 7, in_channels: int = 3, stem_pool: bool = True):
        super().__init__()
        # stem_pool=False keeps twice the resolution into the residual stages (small inputs need it).
        self.stem = nn.Sequential(
            nn.Conv2d(in_channels, stem_channels, stem_kernel, 2, stem_kernel // 2, bias=False),
            nn.BatchNorm2d(stem_channels), nn.ReLU(inplace=True),
            nn.MaxPool2d(3, 2, 1) if stem_pool else nn.Identity())
        layers, c = [], stem_channels
        for i, (w, n) in enumerate(zip(widths, blocks)):
            for j in range(n):
                layers.append(BasicBlock(c, w, stride=2 if (j == 0 and i > 0) else 1))
                c = w
        self.stages = nn.Sequential(*layers)
        self.pool = nn.AdaptiveAvgPool2d(1)
        self.out_features = c

    @property
    def n_convs(self) -> int:
        """3x3 and stem convolutions, as the paper counts them (projection shortcuts left out)."""
        return 1 + 2 * len(self.stages)

    def feature_map(self, x):
        """The last residual stage's output, before the pooling: B x C x h x w."""
        return self.stages(self.stem(x))

    def forward(self, x):
        return torch.flatten(self.pool(self.feature_map(x)), 1)


def mlp(c_in: int, hidden: Sequence[int], dropout: float = 0.0) -> tuple[nn.Sequential, int]:
    layers, c = [], c_in
    for h in hidden:
        layers += [nn.Linear(c, h), nn.ReLU(inplace=True)]
        if dropout:
            layers.append(nn.Dropout(dropout))
        c = h
    return nn.Sequential(*layers), c


class PhaseNet(nn.Module):
    """F1: the pouring phase (4 classes)."""

    def __init__(self, trunk: FeatureTrunk, hidden: Sequence[int] = (128,), n_classes: int = 4, dropout: float = 0.0):
        super().__init__()
        self.trunk = trunk
        self.fc, c = mlp(trunk.out_features, hidden, dropout)
        self.out = nn.Linear(c, n_classes)

    def forward(self, x):
        return self.out(self.fc(self.trunk(x)))


class StateNet(nn.Module):
    """F2: the pouring state (N + 2 classes), with more FC layers than F1.

    Its first ``shared`` FC layers sit in ``embed_fc``: trunk + embed_fc is f(.), the part F3 shares."""

    def __init__(self, trunk: FeatureTrunk, hidden: Sequence[int] = (128, 64), n_classes: int = 10,
                 shared: int = 1, dropout: float = 0.0):
        super().__init__()
        if not 0 <= shared <= len(hidden):
            raise ValueError(f"shared={shared}: f(.) can share at most the {len(hidden)} FC layers of F2")
        self.trunk = trunk
        self.embed_fc, c = mlp(trunk.out_features, hidden[:shared])
        self.fc, c = mlp(c, hidden[shared:], dropout)
        self.out = nn.Linear(c, n_classes)
        self.embed_features = hidden[shared - 1] if shared else trunk.out_features

    def embed(self, x):
        """f(.): the trunk and the shared FC layers."""
        return self.embed_fc(self.trunk(x))

    def classify(self, features):
        """F2's state logits from f(.) (what F2 adds on top of the features F3 shares)."""
        return self.out(self.fc(features))

    def forward(self, x):
        return self.classify(self.embed(x))

    def init_from_phase(self, phase: PhaseNet) -> list[str]:
        """Start from F1's weights: the trunk, and F1's first FC layer where the shapes agree.
        Returns the names of the parameters copied."""
        own = self.state_dict()
        mapping = {k: k for k in phase.state_dict() if k.startswith("trunk.")}
        mapping.update({"fc.0.weight": "embed_fc.0.weight", "fc.0.bias": "embed_fc.0.bias"})
        src = phase.state_dict()
        copied = {dst: src[k] for k, dst in mapping.items() if k in src and dst in own and own[dst].shape == src[k].shape}
        self.load_state_dict({**own, **copied})
        return sorted(copied)


class ActionNet(nn.Module):
    """F3: the wrist angular velocity from f(.) features, FC layers and a linear output."""

    def __init__(self, in_features: int, hidden: Sequence[int] = (64, 32)):
        super().__init__()
        self.fc, c = mlp(in_features, hidden)
        self.out = nn.Linear(c, 1)

    def forward(self, features):
        return self.out(self.fc(features)).squeeze(-1)


class BCNet(nn.Module):
    """The behaviour-cloning baseline: the same trunk and F3's FC layers, end to end, pixels -> angle."""

    def __init__(self, trunk: FeatureTrunk, hidden: Sequence[int] = (64, 32)):
        super().__init__()
        self.trunk = trunk
        self.head = ActionNet(trunk.out_features, hidden)

    def forward(self, x):
        return self.head(self.trunk(x))


class FillNet(nn.Module):
    """The target's fill fraction V / V_all (what a scale under the target reads, divided by its
    capacity) from pixels: a trunk and fully connected layers, one linear output. A regression,
    not F2's classes: a state N-1 frame 88 % full and one 97 % full are different targets here."""

    def __init__(self, trunk: FeatureTrunk, hidden: Sequence[int] = (128, 64)):
        super().__init__()
        self.trunk = trunk
        self.fc, c = mlp(trunk.out_features, hidden)
        self.out = nn.Linear(c, 1)

    def forward(self, x):
        return self.out(self.fc(self.trunk(x))).squeeze(-1)


def sine_positions(h: int, w: int, d: int) -> torch.Tensor:
    """DETR's and ACT's 2-D sine embedding of an h x w grid: (h w) x d, half of d for the row, half
    for the column (fixed, so a trunk of any input size gets one; constants in the exported graph)."""
    if d % 4:
        raise ValueError(f"d_model {d}: the 2-D sine embedding needs a multiple of 4")
    q = d // 4
    freq = 1.0 / (10000.0 ** (torch.arange(q, dtype=torch.float32) / q))
    ys = torch.arange(h, dtype=torch.float32)[:, None] * freq  # h x q
    xs = torch.arange(w, dtype=torch.float32)[:, None] * freq  # w x q
    row = torch.cat([ys.sin(), ys.cos()], 1)[:, None, :].expand(h, w, 2 * q)
    col = torch.cat([xs.sin(), xs.cos()], 1)[None, :, :].expand(h, w, 2 * q)
    return torch.cat([row, col], 2).reshape(h * w, d)


class ActNet(nn.Module):
    """ACT-style (Zhao et al. 2023; LeRobot's ``act`` without its CVAE, which the paper's single
    demonstrator style does not need): frame -> the tilts of the next ``chunk`` control steps.

    The trunk's last feature map, projected to ``d_model``, with a 2-D sine position embedding, is
    the encoder's tokens; the decoder's ``chunk`` learned queries attend to them, and a linear layer
    reads one tilt from each (scaled as BC's, THETA_SCALE). The tokens are the cells of the map, not
    a pooled vector: attention can look at the target's region of the frame rather than an average."""

    def __init__(self, trunk: FeatureTrunk, chunk: int = 20, d_model: int = 64, heads: int = 4,
                 encoder_layers: int = 1, decoder_layers: int = 1, feedforward: int = 128, dropout: float = 0.1):
        super().__init__()
        if chunk < 1 or d_model % heads:
            raise ValueError(f"ActNet: chunk {chunk} must be >= 1 and d_model {d_model} a multiple of heads {heads}")
        self.trunk = trunk
        self.chunk, self.d_model = int(chunk), int(d_model)
        self.project = nn.Conv2d(trunk.out_features, d_model, 1)
        self.encoder = nn.TransformerEncoder(
            nn.TransformerEncoderLayer(d_model, heads, feedforward, dropout, batch_first=True), encoder_layers,
            enable_nested_tensor=False)
        self.queries = nn.Parameter(torch.randn(chunk, d_model) * 0.02)  # ACT's query embedding, one per step
        self.decoder = nn.TransformerDecoder(
            nn.TransformerDecoderLayer(d_model, heads, feedforward, dropout, batch_first=True), decoder_layers)
        self.out = nn.Linear(d_model, 1)

    def forward(self, x):
        f = self.project(self.trunk.feature_map(x))  # B x d x h x w
        b, d, h, w = f.shape
        tokens = f.flatten(2).transpose(1, 2) + sine_positions(h, w, d).to(f.dtype)
        memory = self.encoder(tokens)
        steps = self.decoder(self.queries.unsqueeze(0).expand(b, -1, -1), memory)
        return self.out(steps).squeeze(-1)  # B x chunk
