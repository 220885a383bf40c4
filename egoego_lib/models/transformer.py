"""The official release's self-attention stack (egoego/model/transformer_module.py, the "Decoder" with
``use_full_attention=True``): post-LayerNorm layers of multi-head attention with a per-head width
``d_k`` independent of ``d_model``, then a position-wise feed-forward (kernel-1 Conv1d == Linear),
outputs multiplied by the padding mask after each sub-layer.

One deliberate difference: the official attention is unmasked (padded frames are attended to, as zeros);
here padded keys are masked out, so a window's output does not depend on what its padding holds.
"""

from __future__ import annotations

import torch.nn.functional as F
from jaxtyping import Bool, Float
from torch import Tensor, nn


class MultiHeadSelfAttention(nn.Module):
    def __init__(self, d_model: int, n_heads: int, d_k: int, dropout: float) -> None:
        super().__init__()
        self.n_heads, self.d_k = n_heads, d_k
        self.q = nn.Linear(d_model, n_heads * d_k)
        self.k = nn.Linear(d_model, n_heads * d_k)
        self.v = nn.Linear(d_model, n_heads * d_k)
        self.out = nn.Linear(n_heads * d_k, d_model)
        self.attn_dropout = dropout
        self.dropout = nn.Dropout(dropout)
        self.norm = nn.LayerNorm(d_model)

    def forward(
        self, x: Float[Tensor, "B N D"], attn_mask: Bool[Tensor, "B 1 N N"] | None
    ) -> Float[Tensor, "B N D"]:
        B, N, _ = x.shape

        def heads(t: Tensor) -> Tensor:
            return t.view(B, N, self.n_heads, self.d_k).transpose(1, 2)

        q, k, v = heads(self.q(x)), heads(self.k(x)), heads(self.v(x))
        a = F.scaled_dot_product_attention(
            q, k, v, attn_mask=attn_mask, dropout_p=self.attn_dropout if self.training else 0.0
        )
        assert a.shape == (B, self.n_heads, N, self.d_k)
        a = a.transpose(1, 2).reshape(B, N, self.n_heads * self.d_k)
        return self.norm(x + self.dropout(self.out(a)))


class FeedForward(nn.Module):
    def __init__(self, d_model: int, d_ff: int, dropout: float) -> None:
        super().__init__()
        self.fc1, self.fc2 = nn.Linear(d_model, d_ff), nn.Linear(d_ff, d_model)
        self.dropout = nn.Dropout(dropout)
        self.norm = nn.LayerNorm(d_model)

    def forward(self, x: Float[Tensor, "B N D"]) -> Float[Tensor, "B N D"]:
        return self.norm(x + self.dropout(self.fc2(F.relu(self.fc1(x)))))


class SelfAttentionStack(nn.Module):
    """``n_layers`` post-LN (attention, feed-forward) layers with full (bidirectional) attention over the
    valid tokens, or, with ``attn_mask``, any mask the caller builds (e.g. a causal band)."""

    def __init__(
        self, n_layers: int, d_model: int, n_heads: int, d_k: int, d_ff: int, dropout: float
    ) -> None:
        super().__init__()
        self.layers = nn.ModuleList(
            nn.ModuleList(
                [MultiHeadSelfAttention(d_model, n_heads, d_k, dropout), FeedForward(d_model, d_ff, dropout)]
            )
            for _ in range(n_layers)
        )

    def forward(
        self,
        x: Float[Tensor, "B N D"],
        valid: Bool[Tensor, "B N"],
        attn_mask: Bool[Tensor, "B 1 N N"] | Bool[Tensor, "N N"] | None = None,
    ) -> Float[Tensor, "B N D"]:
        keys = valid[:, None, None, :]
        mask = keys if attn_mask is None else keys & attn_mask
        keep = valid[..., None].to(x.dtype)
        for attn, ff in self.layers:  # type: ignore[misc]
            x = attn(x, mask) * keep
            x = ff(x) * keep
        return x
