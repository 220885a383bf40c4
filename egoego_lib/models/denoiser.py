"""The head-conditioned denoiser of the official release (egoego/model/transformer_cond_diffusion_model.py,
``TransformerDiffusionModel``; ``reference/EGOEGO_OFFICIAL.md`` section 3).

Input per frame: ``[x_t (198) | x_cond (198)]`` (or, head-relative, ``[x_t | the 15-d head condition]``)
through a kernel-1 convolution (a Linear) to ``d_model``;
the diffusion step goes through sinusoid(64) -> Linear -> GELU -> Linear and is **prepended as an extra
token**; fixed sinusoidal positions 1 .. T+1 (0 is the official padding index); a bidirectional
self-attention stack; token 0 dropped; Linear ``d_model -> 198``. The network predicts x0.

Not in the release: ``DenoiserConfig.context`` restricts each frame to a look-back band (the head-relative
default, :data:`egoego_lib.models.configs.HEAD_RELATIVE_CONTEXT`), the step token staying global.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import torch
from jaxtyping import Bool, Float, Int
from torch import Tensor, nn

from egoego_lib.conventions import POSE_DIMS, WINDOW
from egoego_lib.models.common import sinusoidal_embedding
from egoego_lib.models.transformer import SelfAttentionStack

Preset = Literal["paper", "tiny"]


@dataclass(frozen=True)
class DenoiserConfig:
    """Sizes of the denoiser. ``paper`` is the official default (~11.0 M parameters); ``tiny`` trains in
    minutes on 2 CPU cores."""

    n_layers: int = 4
    """Self-attention layers (official 4)."""
    n_heads: int = 4
    """Attention heads (official 4)."""
    d_k: int = 256
    """Width of each head's queries/keys/values (official 256, so attention runs at n_heads * d_k)."""
    d_model: int = 512
    """Token width (official 512)."""
    d_ff: int = 512
    """Hidden width of the position-wise feed-forward (official d_inner 512)."""
    dropout: float = 0.1
    """Dropout in attention and feed-forward (official 0.1; its RNG costs ~40 % of a CPU step)."""
    time_embed_dim: int = 64
    """Sinusoid width of the diffusion-step embedding (official 64)."""
    time_hidden: int = 256
    """Hidden width of the step-embedding MLP (official 256)."""
    max_frames: int = WINDOW
    """Longest window the positional table covers (official max_timesteps 120, table of 122)."""
    cond_dims: int = POSE_DIMS
    """Width of the per-frame condition concatenated to x_t: 198 (official: the head dims, noise elsewhere)
    or the head-relative representation's 15."""
    cond_encoder: bool = False
    """Also pass the condition through its own two-layer MLP (GELU) added to every frame token, so that the
    head reaches the network undiluted by the 198 noisy dims it is concatenated with (not in the release)."""
    context: int = 0
    """0: every token attends to every frame (the release). ``k > 0``: each frame token attends to itself,
    the ``k - 1`` frames before it and the step token, which attends to every frame, so what a frame gets
    from later frames comes only through that one global token (a look-back band as AvatarPoser's 40-frame
    input, plus one global token as Longformer's; not in the release)."""
    prior_input: bool = False
    """One more 198-d input per frame: the model's own answer from the head alone (``DiffusionConfig.prior``;
    not in the release)."""

    @classmethod
    def preset(cls, name: Preset) -> DenoiserConfig:
        if name == "paper":
            return cls()
        # tiny: d_model must exceed the 198 + condition dims a frame token carries in, or the network cannot
        # even pass its noisy input through (d_model 192 left a floor on the error at every noise level).
        # Depth for width at the same ~1.15 M parameters does not pay (benchmark recipe, 6000 steps, CMU
        # subjects 05/06/08 held out, first 120 frames, 2 draws, MPJPE mm of DDIM-50 / of one DDIM step):
        # 2 x 240 (this) 133.9 / 131.6, 3 x 200 148.8 / 134.5, 4 x 176 139.1 / 130.6; nor does a local
        # attention band (each frame sees +-8 / +-20 frames and the step token): 133.6 / 130.4, 139.0 / 131.4.
        # Nor does the release's dropout 0.1 (and it slows each step): 137.0 after DDIM-50 (FS 7.3); on the
        # tiny profile 217.7 against 216.4 mm (data_tiny test); AvatarPoser-head with it: 123.5 against 121.9.
        return cls(n_layers=2, n_heads=4, d_k=60, d_model=240, d_ff=480, dropout=0.0, time_hidden=240)

    @property
    def attention_width(self) -> int:
        return self.n_heads * self.d_k


def look_back_mask(tokens: int, context: int, device: torch.device) -> Bool[Tensor, "N N"] | None:
    """Who attends to whom (``DenoiserConfig.context``) among the step token (0) and the frame tokens:
    None (everyone) for ``context`` 0; else frame token ``a`` sees frame tokens ``b`` with
    ``a - context < b <= a`` and the step token, and the step token sees all."""
    if context < 0:
        raise ValueError(f"context must be >= 0 frames, got {context}")
    if context == 0:
        return None
    i = torch.arange(tokens, device=device)
    mask = (i[None, :] <= i[:, None]) & (i[None, :] > i[:, None] - context)
    mask[:, 0] = True
    mask[0, :] = True
    return mask


class HeadConditionedDenoiser(nn.Module):
    positions: Tensor

    def __init__(self, config: DenoiserConfig) -> None:
        super().__init__()
        self.config = c = config
        self.input = nn.Linear(POSE_DIMS * (2 if c.prior_input else 1) + c.cond_dims, c.d_model)
        self.cond_mlp = (
            nn.Sequential(nn.Linear(c.cond_dims, c.d_model), nn.GELU(), nn.Linear(c.d_model, c.d_model))
            if c.cond_encoder
            else None
        )
        self.time_mlp = nn.Sequential(
            nn.Linear(c.time_embed_dim, c.time_hidden), nn.GELU(), nn.Linear(c.time_hidden, c.d_model)
        )
        # Fixed table, positions 0 .. max_frames + 1 (index 0 = padding, as the official table).
        self.register_buffer(
            "positions", sinusoidal_embedding(torch.arange(c.max_frames + 2), c.d_model), persistent=False
        )
        self.stack = SelfAttentionStack(c.n_layers, c.d_model, c.n_heads, c.d_k, c.d_ff, c.dropout)
        self.output = nn.Linear(c.d_model, POSE_DIMS)

    def forward(
        self,
        x_t: Float[Tensor, "B T 198"],
        t: Int[Tensor, " B"],
        x_cond: Float[Tensor, "B T C"],
        valid: Bool[Tensor, "B T"],
        prior: Float[Tensor, "B T 198"] | None = None,
    ) -> Float[Tensor, "B T 198"]:
        B, T, D = x_t.shape
        if D != POSE_DIMS or x_cond.shape != (B, T, self.config.cond_dims) or valid.shape != (B, T):
            raise ValueError(f"denoiser inputs: x_t {x_t.shape}, x_cond {x_cond.shape}, valid {valid.shape}")
        if T > self.config.max_frames:
            raise ValueError(f"window of {T} frames exceeds max_frames={self.config.max_frames}")
        if (prior is not None) != self.config.prior_input or (prior is not None and prior.shape != x_t.shape):
            raise ValueError(
                f"this denoiser {'needs' if self.config.prior_input else 'takes no'} a prior input of "
                f"x_t's shape, got {None if prior is None else tuple(prior.shape)}"
            )
        parts = [x_t, x_cond] if prior is None else [x_t, x_cond, prior.to(x_t.dtype)]
        frames = self.input(torch.cat(parts, dim=-1))
        if self.cond_mlp is not None:
            frames = frames + self.cond_mlp(x_cond)
        step = self.time_mlp(sinusoidal_embedding(t, self.config.time_embed_dim))[:, None]
        tokens = torch.cat([step.to(frames.dtype), frames], dim=1) + self.positions[1 : T + 2].to(
            frames.dtype
        )
        assert tokens.shape == (B, T + 1, self.config.d_model)
        token_valid = torch.cat([torch.ones(B, 1, dtype=torch.bool, device=valid.device), valid], dim=1)
        h = self.stack(tokens, token_valid, look_back_mask(T + 1, self.config.context, valid.device))
        out = self.output(h[:, 1:])
        assert out.shape == (B, T, POSE_DIMS)
        return out
