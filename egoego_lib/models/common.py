"""Pieces every stage-2 model shares: the batch-aligned random source, the head-condition layout, the
sinusoidal tables and the interface the training loop and the pipeline call.

Tensors are in the model space of the official release: canonicalized windows, positions min-max
normalized to [-1, 1] (the 66 position dims), 6D rotations raw; ``(batch, frames, 198)``.
"""

from __future__ import annotations

import math
from typing import Protocol

import torch
from jaxtyping import Bool, Float, Int
from torch import Tensor

from egoego_lib.conventions import HEAD_POS_SLICE, HEAD_ROT6D_SLICE, POSE_DIMS

HEAD_DIMS = (
    *range(HEAD_POS_SLICE.start, HEAD_POS_SLICE.stop),
    *range(HEAD_ROT6D_SLICE.start, HEAD_ROT6D_SLICE.stop),
)
"""The 9 condition dims of the 198-d vector (head position 45:48, head 6D 156:162)."""


def head_mask(device: torch.device | None = None) -> Float[Tensor, "198"]:
    """1.0 on the 9 head-condition dims, 0.0 elsewhere."""
    m = torch.zeros(POSE_DIMS, device=device)
    m[list(HEAD_DIMS)] = 1.0
    return m


def head_features(cond: Float[Tensor, "B T 198"]) -> Float[Tensor, "B T 9"]:
    """The 9 head dims of a condition tensor (normalized head position, head 6D)."""
    out = cond[..., list(HEAD_DIMS)]
    assert out.shape == (*cond.shape[:-1], 9)
    return out


class StepRandom:
    """Random numbers for one optimiser step that do not depend on how the batch is split.

    Draws are made for the **global** batch from a generator seeded by ``(seed, step)`` and each process
    keeps the rows of its own samples, so a run under DDP with 2 processes sees exactly the noise that a
    single process with the same global batch sees, and a resumed run sees exactly the noise of an
    uninterrupted one (no generator state to carry across a restart).
    """

    def __init__(
        self, seed: int, step: int, global_batch: int, rows: Int[Tensor, " b"] | None = None
    ) -> None:
        self.generator = torch.Generator().manual_seed(_mix(seed, step))
        self.global_batch = global_batch
        self.rows = torch.arange(global_batch) if rows is None else rows

    def randn(self, *shape: int) -> Float[Tensor, "b ..."]:
        return torch.randn((self.global_batch, *shape), generator=self.generator)[self.rows]

    def randint(self, high: int) -> Int[Tensor, " b"]:
        return torch.randint(0, high, (self.global_batch,), generator=self.generator)[self.rows]


def _mix(seed: int, step: int) -> int:
    """A 63-bit seed from (seed, step) (splitmix64 finaliser), so nearby steps get unrelated streams."""
    z = (seed * 0x9E3779B97F4A7C15 + step + 1) & 0xFFFFFFFFFFFFFFFF
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & 0xFFFFFFFFFFFFFFFF
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & 0xFFFFFFFFFFFFFFFF
    return (z ^ (z >> 31)) & 0x7FFFFFFFFFFFFFFF


def sinusoidal_embedding(positions: Float[Tensor, " N"], dim: int) -> Float[Tensor, "N dim"]:
    """The transformer sinusoid table (sin on even, cos on odd channels) at real-valued positions."""
    half = torch.arange(dim // 2, dtype=torch.float32, device=positions.device)
    freq = torch.exp(-math.log(10000.0) * 2.0 * half / dim)
    angle = positions.float()[:, None] * freq[None]
    out = torch.zeros(len(positions), dim, device=positions.device)
    out[:, 0::2] = torch.sin(angle)
    out[:, 1::2] = torch.cos(angle)[:, : dim // 2]
    return out


class Stage2Model(Protocol):
    """What the training loop and the stage-2 pipeline need from a model."""

    stochastic: bool
    """True if :meth:`predict` draws different motions for different random sources."""

    def loss_terms(
        self, x0: Float[Tensor, "B T 198"], valid: Bool[Tensor, "B T"], rng: StepRandom
    ) -> Float[Tensor, "B T 198"]:
        """Element-wise training loss (the loop masks padding and reduces)."""
        ...

    def predict(
        self,
        cond: Float[Tensor, "B T 198"],
        valid: Bool[Tensor, "B T"],
        prefix: Float[Tensor, "B K 198"] | None,
        generator: torch.Generator | None,
    ) -> Float[Tensor, "B T 198"]:
        """Motions whose head dims follow ``cond`` (other dims of ``cond`` are ignored). ``prefix`` holds
        the first K frames already decided (sliding-window stitching); the output keeps them."""
        ...


def add_velocity_terms(
    terms: Float[Tensor, "B T D"],
    pred: Float[Tensor, "B T D"],
    x0: Float[Tensor, "B T D"],
    weight: float,
    kind: str,
) -> Float[Tensor, "B T D"]:
    """Element-wise losses plus ``weight`` times the same loss on frame-to-frame differences (prediction's
    against the data's), added at the later frame of each pair (the caller masks padding; a pair with a
    padded frame only ever lands on a padded frame). Not in the release: it asks for the data's motion,
    not only its poses, which is what keeps a planted foot still."""
    if weight == 0:
        return terms
    d = (pred[:, 1:] - pred[:, :-1]).float() - (x0[:, 1:] - x0[:, :-1])
    vel = d.abs() if kind == "l1" else d.square()
    out = terms.clone()
    out[:, 1:] = out[:, 1:] + weight * vel
    return out
