"""HeadNet: head angular velocity and per-frame step length from optical-flow features (official
``egoego/model/head_estimation_transformer.py`` ``HeadFormer`` and ``trainer_head_estimation.py``;
``reference/EGOEGO_OFFICIAL.md`` section 6; paper Sec. 3.1).

Input: ``window`` (official 60) consecutive per-pair flow features (:mod:`egoego_lib.models.flow_encoder`;
the release: 512-d ResNet-18 features of RAFT flow), standardised by training statistics stored in the
model, encoded per pair to ``d_model`` (``encoder``, below) plus sinusoidal positions, the release's
full-attention stack (2 layers, 4 heads, d_k 256, d_model 256), two ReLU MLP heads (official [1024, 512,
256]):

* ``omega`` (3): the head's angular velocity in its own (local) frame, rad/s, pair t = frame t -> t + 1,
  so ``R_{t+1} = R_t exp(omega_t dt)``, dt = 1/30 s (official ``va2rot``, written in the local frame);
* ``step`` (1): the per-frame step length x ``dist_scale`` (10, official). Deviation: the step of the
  **camera** (eye point), not of head joint 15, because the scale divides it by SLAM's *camera*
  increments (the lever arm between eye and head joint moves the camera on every head turn).

Rotations are integrated from an initial rotation (:func:`integrate_rotations`); the official release
starts from the ground-truth first head rotation, the GT-free pipeline from the gravity-aligned SLAM one.

Loss (``loss``): ``paper`` = L1 distance + L1 angular velocity + ``|R_pred R_gt^T - I|_1`` on the
integrated rotations (paper Sec. 3.1); ``release`` = squared L2 + squared L2 + quaternion loss
``sum((|q_gt* q_pred| - [1, 0, 0, 0])^2)`` (official code). All terms are averaged per frame pair, weights 1.

Per-pair encoders (``encoder``; issue 19 item 4): ``features`` (default) a Linear over the hand-made
features; ``cnn`` a small CNN trained end to end over the dense flow field (``features.dense`` cells per
side, normalized image-plane units, plus two coordinate channels, :class:`FlowCNN`): the paper's learned
flow encoder (RAFT -> ResNet-18) in small, without the hand-made features; ``cnn+features`` the sum of
both encodings.

Buffers set from the training data (saved with the weights): feature mean / std, and ``height_prior``, the
median first-frame head height of the training sequences (the GT-free pipeline's initial height).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
import torch
from jaxtyping import Bool, Float
from torch import Tensor, nn

from egoego_lib.conventions import FPS, R_HEAD_CAM
from egoego_lib.geometry.torch_rotations import axis_angle_to_quat, quat_multiply, quat_to_matrix
from egoego_lib.models.common import StepRandom, sinusoidal_embedding
from egoego_lib.models.flow_encoder import FlowFeatureConfig, split_dense
from egoego_lib.models.transformer import SelfAttentionStack

Preset = Literal["paper", "tiny"]
Encoder = Literal["features", "cnn", "cnn+features"]
DENSE_CELLS = 28
"""Cells per side of the dense flow field the CNN encoders get by default (4 x 4 pixels of the 112-px flow)."""


@dataclass(frozen=True)
class HeadNetConfig:
    """HeadNet's features, sizes and loss (``paper``: the official sizes; ``tiny``: minutes on a CPU)."""

    kind: Literal["headnet"] = "headnet"
    """Tag of the model in serialized configs."""
    features: FlowFeatureConfig = field(default_factory=FlowFeatureConfig)
    """How a video becomes the per-pair input features (part of the model: inference must match)."""
    window: int = 60
    """Frame pairs per input (official 60)."""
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
    mlp: tuple[int, ...] = (1024, 512, 256)
    """Hidden widths of both output heads (official [1024, 512, 256])."""
    dist_scale: float = 10.0
    """The step head predicts step length x this (official 10)."""
    loss: Literal["paper", "release"] = "paper"
    """paper: L1 terms + |R R_gt^T - I|_1; release: squared L2 terms + quaternion loss."""
    rot_weight: float = 1.0
    """Weight of the integrated-rotation term (official 1)."""
    residual: bool = False
    """Predict the angular velocity as a correction of the features' analytic rotation fit (needs
    ``features.rigid_fit``; not in the release). Off by default: on a validation split of held-out clips
    it was no better than the plain head (O_head 0.561 vs 0.556), though it fits the training data better."""
    inference: Literal["blocks", "overlap"] = "overlap"
    """Long inputs: non-overlapping windows (official) or windows every window/2 pairs with the
    predictions of overlapping windows averaged (not in the release)."""
    encoder: Encoder = "features"
    """Per-pair encoder (module docstring): ``features`` (hand-made, Linear), ``cnn`` (learned over the dense
    flow field; needs ``features.dense``), ``cnn+features`` (both, summed)."""
    cnn_channels: tuple[int, ...] = (32, 64, 64)
    """Channels of the CNN encoder's stride-2 3x3 convolutions."""

    def __post_init__(self) -> None:
        if self.encoder not in ("features", "cnn", "cnn+features"):
            raise ValueError(f"HeadNet encoder must be features, cnn or cnn+features, got {self.encoder!r}")
        if self.encoder != "features" and not self.features.dense:
            raise ValueError(
                f"HeadNet encoder {self.encoder!r} needs features with a dense flow field (dense > 0)"
            )
        if self.residual and not self.features.rigid_fit:
            raise ValueError("residual HeadNet needs features with rigid_fit=True")

    @classmethod
    def preset(cls, name: Preset, encoder: Encoder = "features") -> HeadNetConfig:
        """The ``paper`` or ``tiny`` sizes, with the given per-pair encoder (:func:`headnet_with_encoder`)."""
        base = cls() if name == "paper" else cls(d_k=32, d_model=128, d_ff=256, dropout=0.0, mlp=(256, 128))
        return headnet_with_encoder(base, encoder)


def headnet_with_encoder(config: HeadNetConfig, encoder: Encoder) -> HeadNetConfig:
    """``config`` with another per-pair encoder: a CNN one adds the dense flow field (:data:`DENSE_CELLS`
    per side) to the features, ``features`` removes it."""
    dense = 0 if encoder == "features" else (config.features.dense or DENSE_CELLS)
    return replace(config, encoder=encoder, features=replace(config.features, dense=dense))


def integrate_rotations(
    R0: Float[Tensor, "B 3 3"] | None,
    q0: Float[Tensor, "B 4"] | None,
    omega: Float[Tensor, "B N 3"],
    dt: float,
) -> Float[Tensor, "B N 4"]:
    """Quaternions (wxyz) after each pair: ``q_{t+1} = q_t ⊗ exp(omega_t dt)`` (local angular velocity;
    the same as the release's ``exp(R_t omega dt) ⊗ q_t``); give ``q0`` or ``R0``.

    The products ``exp(w_0 dt) ⊗ ... ⊗ exp(w_t dt)`` are formed by a parallel prefix scan (log2 N batched
    steps instead of N sequential ones; quaternion multiplication is associative), then renormalised.
    """
    if q0 is None:
        assert R0 is not None
        q0 = _matrix_to_quat(R0)
    N = omega.shape[1]
    if N == 0:
        return q0.new_zeros((q0.shape[0], 0, 4))
    P = axis_angle_to_quat(omega * dt)
    k = 1
    while k < N:  # Hillis-Steele: P_t <- P_{t-k} ⊗ P_t for t >= k
        P = torch.cat([P[:, :k], quat_multiply(P[:, :-k], P[:, k:])], dim=1)
        k *= 2
    q = quat_multiply(q0[:, None].expand_as(P), P)
    return torch.nn.functional.normalize(q, dim=-1)


def _matrix_to_quat(R: Float[Tensor, "B 3 3"]) -> Float[Tensor, "B 4"]:
    """wxyz from rotation matrices (no gradient needed: initial rotations are data)."""
    from egoego_lib.geometry.rotations import matrix_to_quat

    q = matrix_to_quat(R.detach().double().cpu().numpy())
    return torch.from_numpy(q).to(R.device, torch.float32)


def _mlp(width: int, hidden: tuple[int, ...], out: int) -> nn.Sequential:
    layers: list[nn.Module] = []
    for h in hidden:
        layers += [nn.Linear(width, h), nn.ReLU()]
        width = h
    return nn.Sequential(*layers, nn.Linear(width, out))


class FlowCNN(nn.Module):
    """Encoder of a dense flow field (``cells x cells`` x (u, v), standardised) and the cells' normalized
    coordinates: stride-2 3x3 convolutions with ReLU over 4 channels (u, v, x, y), flattened (where a flow
    is in the image tells rotation from translation), a Linear to ``d_model``."""

    def __init__(self, cells: int, channels: tuple[int, ...], d_model: int) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        c_in, side = 4, cells
        for c_out in channels:
            layers += [nn.Conv2d(c_in, c_out, 3, stride=2, padding=1), nn.ReLU()]
            c_in, side = c_out, (side + 1) // 2
        self.conv = nn.Sequential(*layers)
        self.out = nn.Linear(c_in * side * side, d_model)
        self.cells = cells

    def forward(
        self, field: Float[Tensor, "M C C 2"], xs: Float[Tensor, "M C"], ys: Float[Tensor, "M C"]
    ) -> Float[Tensor, "M D"]:
        M, C = xs.shape
        assert C == self.cells and field.shape == (M, C, C, 2), (field.shape, xs.shape)
        grid_x = xs[:, None, None, :].expand(M, 1, C, C)
        grid_y = ys[:, None, :, None].expand(M, 1, C, C)
        x = torch.cat([field.movedim(-1, 1), grid_x, grid_y], dim=1)
        return self.out(self.conv(x).flatten(1))


class HeadNet(nn.Module):
    positions: Tensor
    feat_mean: Tensor
    feat_std: Tensor
    height_prior: Tensor

    def __init__(self, config: HeadNetConfig) -> None:
        super().__init__()
        self.config = c = config
        D = c.features.dim
        self.register_buffer("feat_mean", torch.zeros(D))
        self.register_buffer("feat_std", torch.ones(D))
        self.register_buffer("height_prior", torch.tensor(1.5))
        if c.encoder != "cnn":
            self.input = nn.Linear(D if c.encoder == "features" else c.features.handmade_dim, c.d_model)
        if c.encoder != "features":
            self.cnn = FlowCNN(c.features.dense, c.cnn_channels, c.d_model)
        self.register_buffer(
            "positions", sinusoidal_embedding(torch.arange(c.window + 2), c.d_model), persistent=False
        )
        self.stack = SelfAttentionStack(c.n_layers, c.d_model, c.n_heads, c.d_k, c.d_ff, c.dropout)
        self.omega_head = _mlp(c.d_model, c.mlp, 3)
        self.step_head = _mlp(c.d_model, c.mlp, 1)

    def set_statistics(self, features: Float[np.ndarray, "M D"], height_prior: float) -> None:
        """Store the feature standardisation and the height prior (call once, before training)."""
        f = np.asarray(features, dtype=np.float64)
        mean, std = f.mean(0), np.maximum(f.std(0), 1e-6)
        fc = self.config.features
        # the dense field: one scale per flow channel (no per-cell centring), coordinates as they are
        if fc.dense:
            h, n = fc.handmade_dim, fc.dense * fc.dense
            mean[h:] = 0.0
            std[h:] = 1.0
            for ch in range(2):
                cells = f[:, h + ch * n : h + (ch + 1) * n]
                std[h + ch * n : h + (ch + 1) * n] = max(float(np.sqrt(np.mean(cells**2))), 1e-6)
        self.feat_mean.copy_(torch.from_numpy(mean).float())
        self.feat_std.copy_(torch.from_numpy(std).float())
        self.height_prior.fill_(float(height_prior))

    def forward(
        self, features: Float[Tensor, "B N D"], valid: Bool[Tensor, "B N"]
    ) -> tuple[Float[Tensor, "B N 3"], Float[Tensor, "B N"]]:
        """(angular velocity rad/s, step length x dist_scale) per pair, from raw (unstandardised) features."""
        B, N, D = features.shape
        if N > self.config.window or D != self.config.features.dim:
            raise ValueError(
                f"HeadNet takes up to {self.config.window} pairs of {self.config.features.dim}-d features, "
                f"got {N} x {D}"
            )
        h = self.stack(self.encode(features, valid) + self.positions[1 : N + 1].to(features.dtype), valid)
        omega, step = self.omega_head(h), self.step_head(h)[..., 0]
        if self.config.residual:
            omega = omega + self.analytic_omega(features)
        assert omega.shape == (B, N, 3) and step.shape == (B, N)
        return omega, step

    def encode(self, features: Float[Tensor, "B N D"], valid: Bool[Tensor, "B N"]) -> Float[Tensor, "B N E"]:
        """Per-pair tokens (``d_model``) from raw features (``encoder``); invalid pairs' features are zeroed
        first, and their CNN encoding too."""
        c = self.config
        B, N, _ = features.shape
        x = (features - self.feat_mean) / self.feat_std * valid[..., None]
        if c.encoder == "features":
            return self.input(x)
        field, xs, ys = split_dense(x.reshape(B * N, -1), c.features)
        tokens = self.cnn(field, xs, ys).reshape(B, N, c.d_model) * valid[..., None]
        if c.encoder == "cnn+features":
            tokens = tokens + self.input(x[..., : c.features.handmade_dim])
        return tokens

    def analytic_omega(self, features: Float[Tensor, "B N D"]) -> Float[Tensor, "B N 3"]:
        """The features' least-squares rotation fit (camera frame, rad per frame) as the head's local
        angular velocity in rad/s: ``R_HEAD_CAM w * fps``."""
        start = self.config.features.handmade_dim - 9  # HeadNetConfig: residual needs rigid_fit
        R = torch.as_tensor(R_HEAD_CAM, dtype=features.dtype, device=features.device)
        return features[..., start : start + 3] @ R.T * float(FPS)

    def loss_terms(self, batch: dict[str, Tensor], rng: StepRandom) -> tuple[Tensor, Tensor]:
        """Summed loss over the valid pairs (and their count); batch: features, valid, omega, step
        (metres per frame), q0 (wxyz rotation at the window's first frame), q (rotations after each pair)."""
        c = self.config
        valid = batch["valid"]
        omega, step = self(batch["features"], valid)
        omega, step = omega.float(), step.float()
        m = valid.float()
        d_omega = omega - batch["omega"]
        d_step = step - c.dist_scale * batch["step"]
        q = integrate_rotations(None, batch["q0"], omega, 1.0 / FPS)
        if c.loss == "paper":
            l_vel = d_omega.abs().mean(-1)
            l_dist = d_step.abs()
            R_err = quat_to_matrix(q) @ quat_to_matrix(batch["q"]).transpose(-1, -2)
            l_rot = (R_err - torch.eye(3, device=R_err.device)).abs().mean((-1, -2))
        else:
            l_vel = d_omega.square().mean(-1)
            l_dist = d_step.square()
            conj = batch["q"] * torch.tensor([1.0, -1.0, -1.0, -1.0], device=q.device)
            rel = quat_multiply(conj, q).abs()
            l_rot = (rel - torch.tensor([1.0, 0.0, 0.0, 0.0], device=q.device)).square().sum(-1)
        total = ((l_vel + l_dist + c.rot_weight * l_rot) * m).sum()
        return total, valid.sum().to(torch.float64)

    @torch.no_grad()
    def predict(
        self, features: Float[np.ndarray, "N D"]
    ) -> tuple[Float[np.ndarray, "N 3"], Float[np.ndarray, " N"]]:
        """Angular velocity (rad/s, local frame) and step length (metres per frame) for every pair of a
        sequence of any length, by windows of ``window`` pairs (see ``HeadNetConfig.inference``)."""
        f = np.asarray(features, dtype=np.float32)
        N, W = len(f), self.config.window
        if N < 1 or f.ndim != 2:
            raise ValueError(f"HeadNet needs (N >= 1, D) features, got {f.shape}")
        if N <= W:
            starts = [0]
        elif self.config.inference == "blocks":
            starts = list(range(0, N, W))
        else:
            starts = sorted({*range(0, N - W + 1, W // 2), N - W})
        device = next(self.parameters()).device
        omega_sum, step_sum, count = np.zeros((N, 3)), np.zeros(N), np.zeros(N)
        was = self.training
        self.eval()
        for s in starts:
            e = min(s + W, N)
            x = torch.from_numpy(f[s:e])[None].to(device)
            valid = torch.ones(1, e - s, dtype=torch.bool, device=device)
            om, st = self(x, valid)
            omega_sum[s:e] += om[0].double().cpu().numpy()
            step_sum[s:e] += st[0].double().cpu().numpy()
            count[s:e] += 1
        self.train(was)
        step = np.maximum(step_sum / count, 0.0) / self.config.dist_scale
        return omega_sum / count[:, None], step


def integrate_numpy(R0: Float[np.ndarray, "3 3"], omega: Float[np.ndarray, "N 3"], fps: float = FPS):
    """(N + 1, 3, 3) rotations ``R_0 .. R_N`` from an initial rotation and local angular velocities."""
    from egoego_lib.geometry.rotations import matrix_to_quat
    from egoego_lib.geometry.rotations import quat_to_matrix as q2m

    q = integrate_rotations(
        None,
        torch.from_numpy(matrix_to_quat(np.asarray(R0, dtype=np.float64)))[None].double(),
        torch.from_numpy(np.asarray(omega, dtype=np.float64))[None],
        1.0 / fps,
    )[0].numpy()
    return np.concatenate([np.asarray(R0, dtype=np.float64)[None], q2m(q).reshape(-1, 3, 3)], axis=0)
