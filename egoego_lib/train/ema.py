"""Exponential moving average of a model's weights (the semantics of ``ema-pytorch==0.0.10`` as the release
uses it: copy until ``update_after``, then ``ema = beta * ema + (1 - beta) * weights`` every
``update_every`` steps; buffers are copied)."""

from __future__ import annotations

import copy

import torch
from torch import nn


class EMA:
    def __init__(self, model: nn.Module, beta: float, update_every: int, update_after: int) -> None:
        if not 0.0 <= beta < 1.0 or update_every < 1:
            raise ValueError(f"EMA needs 0 <= beta < 1 and update_every >= 1, got {beta}, {update_every}")
        self.beta, self.update_every, self.update_after = beta, update_every, update_after
        self.model = copy.deepcopy(model).eval()
        self.model.requires_grad_(False)

    @torch.no_grad()
    def update(self, model: nn.Module, step: int) -> None:
        """Call after optimiser step ``step`` (0-based)."""
        copy_now = step < self.update_after
        if not copy_now and step % self.update_every:
            return
        for e, p in zip(self.model.parameters(), model.parameters(), strict=True):
            if copy_now:
                e.copy_(p)
            else:
                e.lerp_(p, 1.0 - self.beta)
        for e, b in zip(self.model.buffers(), model.buffers(), strict=True):
            e.copy_(b)

    def state_dict(self) -> dict[str, torch.Tensor]:
        return self.model.state_dict()
