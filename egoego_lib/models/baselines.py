"""The two baselines of the paper's Table 3, as EgoEgo modified them (full body from the head alone),
in the same representation (canonical 120-frame windows, 198-d vectors) and trained by the same loop.

**AvatarPoser (head only).** AvatarPoser (Jiang et al., ECCV 2022) embeds per-frame tracker features
(6D rotation, 6D rotation velocity, position, velocity: 18 dims per tracker) with a Linear, runs a
transformer encoder over the last 40 frames and regresses the current pose. With the head as the only
tracker: 18-d features, the 40-frame causal context done as a banded attention mask over the window (each
frame sees itself and the 39 before it), encoder 3 layers x 8 heads x d_model 256 (AvatarPoser's), an MLP
head to the 198-d vector. Differences from AvatarPoser: no separate global-orientation stabilizer and no
FK layer (it regresses the same 198-d vector as the diffusion model, L1 loss).

**Kinpoly-Head.** Kinpoly's kinematic policy (Luo et al., NeurIPS 2021) predicts the next pose from the
current pose and the egocentric/head observation, step by step. Here: an MLP that maps
``[previous pose (198) | head features at t (18)]`` to a residual added to the previous pose, rolled out
over the window from a learned initial pose (or, when stitching windows, from the last known frame), and
trained through the whole 120-step rollout (back-propagation through time). No physics simulation
(Kinpoly's dynamics controller and MuJoCo are not used; EgoEgo compares with the kinematic output).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import torch
from jaxtyping import Bool, Float
from torch import Tensor, nn

from egoego_lib.conventions import POSE_DIMS, WINDOW
from egoego_lib.models.common import StepRandom, add_velocity_terms, head_features, sinusoidal_embedding
from egoego_lib.models.transformer import SelfAttentionStack

HEAD_FEATURES = 18
"""Per-frame head input of both baselines: normalized position (3), 6D (6), and their frame differences."""


def baseline_features(cond: Float[Tensor, "B T C"], cond_dims: int) -> Float[Tensor, "B T F"]:
    """Per-frame head input of a baseline: the release's 198-d condition -> :func:`head_track_features`
    (18); a head-relative condition (15: displacement, height, velocity, 6D, angular velocity) as it is."""
    if cond.shape[-1] != cond_dims:
        raise ValueError(
            f"condition has {cond.shape[-1]} dims per frame, the model was built for {cond_dims}"
        )
    return head_track_features(cond) if cond_dims == POSE_DIMS else cond


def feature_dims(cond_dims: int) -> int:
    return HEAD_FEATURES if cond_dims == POSE_DIMS else cond_dims


def head_track_features(cond: Float[Tensor, "B T 198"]) -> Float[Tensor, "B T 18"]:
    """Head position + 6D and their frame-to-frame differences (AvatarPoser's tracker features; the first
    frame's difference is 0). Positions are the normalized ones, so differences are scaled alike."""
    h = head_features(cond)
    vel = torch.cat([torch.zeros_like(h[:, :1]), h[:, 1:] - h[:, :-1]], dim=1)
    out = torch.cat([h, vel], dim=-1)
    assert out.shape == (*cond.shape[:2], HEAD_FEATURES)
    return out


def _cond_of(x0: Tensor, cond: Tensor | None, cond_dims: int) -> Tensor:
    """The training condition: the window itself (official: its head dims are read) or the separate one."""
    if cond_dims == POSE_DIMS:
        return x0
    if cond is None:
        raise ValueError("a head-relative model trains on a separate condition (cond=None)")
    return cond


def _loss(pred: Tensor, x0: Tensor, kind: str) -> Tensor:
    diff = pred.float() - x0
    return diff.abs() if kind == "l1" else diff.square()


@dataclass(frozen=True)
class AvatarPoserConfig:
    """AvatarPoser reduced to the head tracker (EgoEgo Table 3)."""

    kind: Literal["avatarposer"] = "avatarposer"
    """Tag of the model in serialized configs."""
    d_model: int = 256
    """Token width (AvatarPoser 256)."""
    n_layers: int = 3
    """Encoder layers (AvatarPoser 3)."""
    n_heads: int = 8
    """Attention heads (AvatarPoser 8)."""
    d_ff: int = 512
    """Feed-forward hidden width."""
    context: int = 40
    """Frames each output sees: itself and the ``context - 1`` before it (AvatarPoser's 40-frame input)."""
    dropout: float = 0.0
    """Dropout (0 on CPU; see TOOLCHAIN.md)."""
    loss: Literal["l1", "l2"] = "l1"
    """Element-wise loss on the 198-d vector."""
    cond_dims: int = POSE_DIMS
    """Per-frame condition width: 198 (the release's layout, head features derived from it) or 15
    (head-relative)."""
    velocity_weight: float = 0.0
    """Weight of the loss on frame-to-frame differences (as the diffusion model's; 0 = none)."""

    @classmethod
    def preset(cls, name: Literal["paper", "tiny"]) -> AvatarPoserConfig:
        # tiny: about as many parameters as the tiny diffusion denoiser (0.68 M vs 0.72 M), so that the
        # comparison is between methods, not sizes
        return cls() if name == "paper" else cls(d_model=160, n_layers=3, n_heads=4, d_ff=320)


class AvatarPoserHead(nn.Module):
    stochastic = False
    positions: Tensor

    def __init__(self, config: AvatarPoserConfig) -> None:
        super().__init__()
        self.config = c = config
        self.embed = nn.Linear(feature_dims(c.cond_dims), c.d_model)
        self.register_buffer(
            "positions", sinusoidal_embedding(torch.arange(WINDOW + 1), c.d_model), persistent=False
        )
        self.stack = SelfAttentionStack(
            c.n_layers, c.d_model, c.n_heads, c.d_model // c.n_heads, c.d_ff, c.dropout
        )
        self.head = nn.Sequential(nn.Linear(c.d_model, c.d_model), nn.ReLU(), nn.Linear(c.d_model, POSE_DIMS))

    def forward(self, cond: Float[Tensor, "B T C"], valid: Bool[Tensor, "B T"]) -> Float[Tensor, "B T 198"]:
        B, T, _ = cond.shape
        i = torch.arange(T, device=cond.device)
        band = (i[None, :] <= i[:, None]) & (i[None, :] > i[:, None] - self.config.context)
        h = self.embed(baseline_features(cond, self.config.cond_dims)) + self.positions[1 : T + 1]
        out = self.head(self.stack(h, valid, band))
        assert out.shape == (B, T, POSE_DIMS)
        return out

    def loss_terms(
        self,
        x0: Float[Tensor, "B T 198"],
        valid: Bool[Tensor, "B T"],
        rng: StepRandom,
        cond: Float[Tensor, "B T C"] | None = None,
    ) -> Float[Tensor, "B T 198"]:
        del rng
        pred = self(_cond_of(x0, cond, self.config.cond_dims), valid)
        c = self.config
        return add_velocity_terms(_loss(pred, x0, c.loss), pred, x0, c.velocity_weight, c.loss)

    @torch.no_grad()
    def predict(
        self,
        cond: Float[Tensor, "B T C"],
        valid: Bool[Tensor, "B T"],
        prefix: Float[Tensor, "B K 198"] | None = None,
        generator: torch.Generator | None = None,
    ) -> Float[Tensor, "B T 198"]:
        del generator
        out = self(cond, valid)
        if prefix is not None:
            out[:, : prefix.shape[1]] = prefix
        return out


@dataclass(frozen=True)
class KinpolyHeadConfig:
    """A Kinpoly-style per-step kinematic regressor driven by the head alone (EgoEgo Table 3)."""

    kind: Literal["kinpoly_head"] = "kinpoly_head"
    """Tag of the model in serialized configs."""
    hidden: int = 512
    """MLP hidden width."""
    n_layers: int = 3
    """MLP layers (Linear + ReLU), then the output Linear."""
    loss: Literal["l1", "l2"] = "l1"
    """Element-wise loss on every step of the rollout."""
    cond_dims: int = POSE_DIMS
    """Per-frame condition width: 198 (the release's layout) or 15 (head-relative)."""
    velocity_weight: float = 0.0
    """Weight of the loss on frame-to-frame differences (as the diffusion model's; 0 = none)."""

    @classmethod
    def preset(cls, name: Literal["paper", "tiny"]) -> KinpolyHeadConfig:
        # tiny: about as many parameters as the tiny diffusion denoiser (0.59 M vs 0.72 M)
        return cls() if name == "paper" else cls(hidden=448, n_layers=3)


class KinpolyHead(nn.Module):
    stochastic = False

    def __init__(self, config: KinpolyHeadConfig) -> None:
        super().__init__()
        self.config = c = config
        layers: list[nn.Module] = []
        width = POSE_DIMS + feature_dims(c.cond_dims)
        for _ in range(c.n_layers):
            layers += [nn.Linear(width, c.hidden), nn.ReLU()]
            width = c.hidden
        out = nn.Linear(width, POSE_DIMS)
        nn.init.zeros_(out.weight)  # start as "keep the previous pose"
        nn.init.zeros_(out.bias)
        self.mlp = nn.Sequential(*layers, out)
        self.initial_pose = nn.Parameter(torch.zeros(POSE_DIMS))

    def rollout(
        self, cond: Float[Tensor, "B T C"], prefix: Float[Tensor, "B K 198"] | None = None
    ) -> Float[Tensor, "B T 198"]:
        B, T, _ = cond.shape
        feats = baseline_features(cond, self.config.cond_dims)
        K = 0 if prefix is None else prefix.shape[1]
        poses = [] if prefix is None else list(prefix.unbind(1))
        prev = self.initial_pose.expand(B, POSE_DIMS) if prefix is None else prefix[:, -1]
        for t in range(K, T):
            prev = prev + self.mlp(torch.cat([prev, feats[:, t]], dim=-1))
            poses.append(prev)
        out = torch.stack(poses, dim=1)
        assert out.shape == (B, T, POSE_DIMS)
        return out

    def loss_terms(
        self,
        x0: Float[Tensor, "B T 198"],
        valid: Bool[Tensor, "B T"],
        rng: StepRandom,
        cond: Float[Tensor, "B T C"] | None = None,
    ) -> Float[Tensor, "B T 198"]:
        del rng, valid
        pred = self.rollout(_cond_of(x0, cond, self.config.cond_dims))
        c = self.config
        return add_velocity_terms(_loss(pred, x0, c.loss), pred, x0, c.velocity_weight, c.loss)

    @torch.no_grad()
    def predict(
        self,
        cond: Float[Tensor, "B T C"],
        valid: Bool[Tensor, "B T"],
        prefix: Float[Tensor, "B K 198"] | None = None,
        generator: torch.Generator | None = None,
    ) -> Float[Tensor, "B T 198"]:
        del valid, generator
        return self.rollout(cond, prefix)


__all__ = [
    "HEAD_FEATURES",
    "AvatarPoserConfig",
    "AvatarPoserHead",
    "KinpolyHead",
    "KinpolyHeadConfig",
    "baseline_features",
    "head_track_features",
]
