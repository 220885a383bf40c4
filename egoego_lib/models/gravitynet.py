"""GravityNet: the up direction of a SLAM trajectory's frame from its poses (official
``egoego/model/head_normal_estimation_transformer.py`` ``HeadNormalFormer``;
``reference/EGOEGO_OFFICIAL.md`` section 6).

Input: ``L`` head poses in an unknown similarity gauge (rotations ``R_t`` = head -> SLAM frame, positions
``p_t`` in SLAM units), ``L`` up to ``window + 1`` (official 121). Per step t = 0 .. L-2 an 18-d feature
(official order) ``6D(R_t) | p_t - p_0 | 6D(R_{t+1} R_t^T) | p_{t+1} - p_t``; a Linear to ``d_model``,
fixed sinusoidal positions, the release's full-attention stack (2 layers, 4 heads, d_k 256, d_model 256),
an MLP ([512, 256], ReLU) on **token 0**, 3 outputs: the up vector (world +z) in the input frame. Loss:
L1 on the raw output against the unit target (official).

Two options, both on in the tiny preset: ``normalize_scale`` divides the position features by the
window's mean step length, so the input is exactly invariant to the gauge's scale (pycolmap's gauges on
ARES-tiny are 3.7-24 SLAM units per metre, partly outside the official [0.1, 10] augmentation);
``canonical`` expresses the poses in the first head pose's frame and rotates the prediction back, so
the output is exactly equivariant to the gauge's rotation (the release learns both from augmentation).
Shorter windows (ARES sequences have 70-140 frames) are padded and masked.

Which positions: SLAM tracks the *camera*; the positions fed here are the camera's (eye point), the
rotations the head's (``R_slam_cam @ R_HEAD_CAM^T``), so no metric scale is needed to prepare the input
(moving the camera to the head joint would need it). Training (``egoego_lib.train.gravity_data``)
prepares its simulated tracks the same way.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import torch
from jaxtyping import Bool, Float
from torch import Tensor, nn

from egoego_lib.geometry.torch_rotations import matrix_to_rot6d
from egoego_lib.models.common import StepRandom, sinusoidal_embedding
from egoego_lib.models.transformer import SelfAttentionStack

GravityMode = Literal["first", "average", "ensemble"]
"""How :meth:`GravityNet.predict_up` reads a track: ``first`` (the release), ``average``, ``ensemble``."""
GRAVITY_MODES: tuple[str, ...] = ("first", "average", "ensemble")

Preset = Literal["paper", "tiny"]
GRAVITY_FEATURES = 18


@dataclass(frozen=True)
class GravityNetConfig:
    """GravityNet's sizes and options (``paper``: the official sizes; ``tiny``: seconds per epoch on a CPU)."""

    kind: Literal["gravitynet"] = "gravitynet"
    """Tag of the model in serialized configs."""
    window: int = 120
    """Steps per input (official ``normal_window`` 120: 121 poses)."""
    n_layers: int = 2
    """Self-attention layers (official 2)."""
    n_heads: int = 4
    """Attention heads (official 4)."""
    d_k: int = 256
    """Per-head query/key/value width (official 256)."""
    d_model: int = 256
    """Token width (official 256)."""
    d_ff: int = 512
    """Feed-forward hidden width."""
    dropout: float = 0.1
    """Dropout in attention and feed-forward (official 0.1)."""
    mlp: tuple[int, ...] = (512, 256)
    """Hidden widths of the output MLP on token 0 (official [512, 256])."""
    normalize_scale: bool = False
    """Divide position features by the window's mean step length (exact scale invariance; not official)."""
    canonical: bool = False
    """Express the poses in the first head pose's frame and rotate the prediction back (exact invariance
    to the gauge rotation; not official: the release learns it from its SO(3) augmentation)."""

    @classmethod
    def preset(cls, name: Preset) -> GravityNetConfig:
        if name == "paper":
            return cls()
        return cls(
            d_k=16, d_model=64, d_ff=128, dropout=0.0, mlp=(128, 64), normalize_scale=True, canonical=True
        )


def gravity_features(
    R: Float[Tensor, "B L 3 3"], p: Float[Tensor, "B L 3"], valid: Bool[Tensor, "B L"], normalize_scale: bool
) -> tuple[Float[Tensor, "B N 18"], Bool[Tensor, "B N"]]:
    """The official 18-d step features of L poses (N = L - 1 steps) and the valid mask of the steps.

    Rotation difference ``R_{t+1} R_t^T`` and translations as the release; with ``normalize_scale`` the
    three translation parts are divided by the mean step length over the valid steps.
    """
    B, L = p.shape[:2]
    step_valid = valid[:, 1:] & valid[:, :-1]
    rel = R[:, 1:] @ R[:, :-1].transpose(-1, -2)
    dp = p[:, 1:] - p[:, :-1]
    p0 = p - p[:, :1]
    if normalize_scale:
        norms = dp.norm(dim=-1) * step_valid
        mean = norms.sum(1) / step_valid.sum(1).clamp(min=1)
        scale = mean.clamp(min=1e-9)[:, None, None]
        dp, p0 = dp / scale, p0 / scale
    feats = torch.cat([matrix_to_rot6d(R[:, :-1]), p0[:, :-1], matrix_to_rot6d(rel), dp], dim=-1)
    feats = feats * step_valid[..., None]
    assert feats.shape == (B, L - 1, GRAVITY_FEATURES)
    return feats, step_valid


class GravityNet(nn.Module):
    positions: Tensor

    def __init__(self, config: GravityNetConfig) -> None:
        super().__init__()
        self.config = c = config
        self.input = nn.Linear(GRAVITY_FEATURES, c.d_model)
        self.register_buffer(
            "positions", sinusoidal_embedding(torch.arange(c.window + 2), c.d_model), persistent=False
        )
        self.stack = SelfAttentionStack(c.n_layers, c.d_model, c.n_heads, c.d_k, c.d_ff, c.dropout)
        layers: list[nn.Module] = []
        width = c.d_model
        for h in c.mlp:
            layers += [nn.Linear(width, h), nn.ReLU()]
            width = h
        self.head = nn.Sequential(*layers, nn.Linear(width, 3))

    def forward(
        self, R: Float[Tensor, "B L 3 3"], p: Float[Tensor, "B L 3"], valid: Bool[Tensor, "B L"]
    ) -> Float[Tensor, "B 3"]:
        """Raw up-vector prediction (not normalised) for poses ``R``, ``p`` (L <= window + 1)."""
        B, L = p.shape[:2]
        if L - 1 > self.config.window or L < 2:
            raise ValueError(f"GravityNet takes 2 .. {self.config.window + 1} poses, got {L}")
        if self.config.canonical:
            R0t = R[:, 0].transpose(-1, -2)
            R = R0t[:, None] @ R
            p = torch.einsum("bij,btj->bti", R0t, p - p[:, :1])
        feats, step_valid = gravity_features(R, p, valid, self.config.normalize_scale)
        x = self.input(feats) + self.positions[1:L].to(feats.dtype)
        h = self.stack(x, step_valid)
        out = self.head(h[:, 0])
        assert out.shape == (B, 3)
        if self.config.canonical:
            out = torch.einsum("bij,bj->bi", R0t.transpose(-1, -2), out)
        return out

    def loss_terms(self, batch: dict[str, Tensor], rng: StepRandom) -> tuple[Tensor, Tensor]:
        """L1 between the raw prediction and the unit up target, summed (and the element count)."""
        pred = self(batch["R"], batch["p"], batch["valid"]).float()
        err = (pred - batch["target"]).abs().sum()
        return err, torch.tensor(float(pred.numel()), dtype=torch.float64)

    @torch.no_grad()
    def predict_up(
        self,
        R: Float[np.ndarray, "T 3 3"],
        p: Float[np.ndarray, "T 3"],
        mode: GravityMode = "first",
        stride: int = 30,
    ) -> Float[np.ndarray, "3"]:
        """Unit up vector in the frame of a pose track (T >= 2; NaN poses are not allowed).

        ``first``: the first ``window + 1`` poses only (official; longer inputs are truncated).
        ``average``: every window of ``window + 1`` poses starting each ``stride`` frames (the last one
        flush with the end), predictions normalised and averaged (not in the release).
        ``ensemble``: those windows each read forwards and backwards in time (the up of a track played
        backwards is the same; the model, trained on both, sees two different inputs), all averaged (not
        in the release). Measured with the tiny run on pycolmap SLAM of the 12 ARES-tiny sequences whose
        motions it never trained on (the 4 test ones and 8 training-room ones showing test motions): median
        error 17.3 (first), 14.4 (average), 12.6 degrees (ensemble), mean 35.1, 31.5, 24.7 (level prior
        17.4 / 25.6). Notebook 30 reports each mode.
        """
        R = np.asarray(R, dtype=np.float64)
        p = np.asarray(p, dtype=np.float64)
        T = len(p)
        if T < 2 or R.shape != (T, 3, 3) or not (np.isfinite(R).all() and np.isfinite(p).all()):
            raise ValueError(f"GravityNet needs >= 2 finite poses, got R {R.shape}, p {p.shape}")
        L = min(T, self.config.window + 1)
        starts = [0]
        if mode not in GRAVITY_MODES:
            raise ValueError(f"gravity mode must be one of {GRAVITY_MODES}, got {mode!r}")
        if mode != "first" and T > L:
            starts = sorted({*range(0, T - L + 1, stride), T - L})
        windows = [(R[s : s + L], p[s : s + L]) for s in starts]
        if mode == "ensemble":
            windows += [(r[::-1], q[::-1]) for r, q in windows]
        param = next(self.parameters())
        Rw = torch.from_numpy(np.stack([r for r, _ in windows])).to(param.device, param.dtype)
        pw = torch.from_numpy(np.stack([q for _, q in windows])).to(param.device, param.dtype)
        valid = torch.ones(len(windows), L, dtype=torch.bool, device=param.device)
        was = self.training
        self.eval()
        up = torch.nn.functional.normalize(self(Rw, pw, valid).double(), dim=-1)
        self.train(was)
        mean = up.mean(0)
        return (mean / mean.norm().clamp(min=1e-9)).cpu().double().numpy()
