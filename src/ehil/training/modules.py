"""LightningModules: cross-entropy for F1 and F2, mean squared error for F3 and BC (paper Eqs. 1-2), Adam;
weighted mean squared error for the fill network (method ehil_fill_stop, not the paper's)."""

from __future__ import annotations

import lightning as L
import torch
from torch import nn
from torch.nn import functional as F


def adam(module: L.LightningModule):
    """Adam (the paper's optimiser); with ``schedule='cosine'`` the rate decays to zero over max_epochs."""
    opt = torch.optim.Adam(module.parameters(), lr=module.lr, weight_decay=module.weight_decay)
    if getattr(module, "schedule", "constant") != "cosine":
        return opt
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=max(1, int(module.trainer.max_epochs)))
    return {"optimizer": opt, "lr_scheduler": {"scheduler": sched, "interval": "epoch"}}


class _SupervisedModule(L.LightningModule):
    """One network, one loss (``_step``), Adam; train and val steps log per epoch."""

    def __init__(self, net: nn.Module, lr: float = 1e-4, weight_decay: float = 0.0, schedule: str = "constant"):
        super().__init__()
        self.net = net
        self.lr, self.weight_decay, self.schedule = lr, weight_decay, schedule

    # The layout of image batches; ehil.training.stages.fit sets channels_last where train.memory_format says so.
    memory_format = torch.contiguous_format

    def _formatted(self, batch):
        x, y = batch
        if x.dim() == 4 and self.memory_format is not torch.contiguous_format:
            x = x.contiguous(memory_format=self.memory_format)
        return x, y

    def _log(self, name: str, value, n: int, prog_bar: bool = True) -> None:
        self.log(name, value, on_step=False, on_epoch=True, prog_bar=prog_bar, batch_size=n)

    def training_step(self, batch, _):
        return self._step(self._formatted(batch), "train")

    def validation_step(self, batch, _):
        self._step(self._formatted(batch), "val")

    def configure_optimizers(self):
        return adam(self)


class ClassifierModule(_SupervisedModule):
    """F1 (phases) or F2 (states): cross-entropy."""

    def forward(self, x):
        return self.net(x)

    def _step(self, batch, split: str):
        x, y = batch
        logits = self(x)
        loss = F.cross_entropy(logits, y)
        self._log(f"{split}_loss", loss, len(y))
        self._log(f"{split}_acc", (logits.argmax(1) == y).float().mean(), len(y))
        return loss


class RegressionModule(_SupervisedModule):
    """F3 (omega from f(.) features), BC (angle from pixels) or the ACT-style baseline (a chunk of
    angles): MSE, or L1 (``loss``). ``scale`` makes the target O(1); ``*_mse`` is logged in SI units."""

    LOSSES = {"mse": F.mse_loss, "l1": F.l1_loss}  # l1: ACT's (Zhao et al. 2023: sharper chunks than the L2)

    def __init__(self, net: nn.Module, lr: float = 1e-4, scale: float = 1.0, weight_decay: float = 0.0,
                 schedule: str = "constant", loss: str = "mse"):
        super().__init__(net, lr, weight_decay, schedule)
        if loss not in self.LOSSES:
            raise ValueError(f"loss {loss!r}: expected one of {sorted(self.LOSSES)}")
        self.scale = scale
        self.loss = self.LOSSES[loss]

    def forward(self, x):
        return self.net(x) * self.scale

    def _step(self, batch, split: str):
        x, y = batch
        pred = self.net(x)
        loss = self.loss(pred, y / self.scale)
        self._log(f"{split}_loss", loss, len(y))
        self._log(f"{split}_mse", F.mse_loss(pred * self.scale, y), len(y), prog_bar=False)
        return loss


class FillModule(_SupervisedModule):
    """The fill network: MSE on V / V_all, the frames at least ``top_fill`` full weighted ``top_weight``
    times (the stop is decided up there, where a bowl's last tenth is a pixel or two)."""

    def __init__(self, net: nn.Module, lr: float = 1e-4, weight_decay: float = 0.0, schedule: str = "constant",
                 top_fill: float = 0.8, top_weight: float = 1.0):
        super().__init__(net, lr, weight_decay, schedule)
        self.top_fill, self.top_weight = float(top_fill), float(top_weight)

    def forward(self, x):
        return self.net(x)

    def _step(self, batch, split: str):
        x, y = batch
        pred = self.net(x)
        w = torch.where(y >= self.top_fill, self.top_weight, 1.0)
        loss = (w * (pred - y) ** 2).mean()
        self._log(f"{split}_loss", loss, len(y))
        self._log(f"{split}_mae", (pred - y).abs().mean(), len(y), prog_bar=False)
        top = y >= self.top_fill
        if bool(top.any()):
            self._log(f"{split}_mae_top", (pred - y)[top].abs().mean(), int(top.sum()), prog_bar=False)
        return loss
