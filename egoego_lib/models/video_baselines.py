"""The two video baselines of the paper's Table 1: full body straight from optical-flow features, no head
stage. Both are trained by the one loop on ARES sequences (video + ground-truth body), the data HeadNet
trains on (:mod:`egoego_lib.train.video_data`).

**Pose state.** Per frame t, in the *heading frame* of the root (world z up; the yaw ``psi_t`` removed;
origin below the pelvis)::

    body_t (133) = [ root height z (m) | 22 global joint rotations Rz(-psi_t) R_world_joint, 6D ]
    vel_t  (3)   = [ root velocity (p_{t+1} - p_t) in the heading frame of t, x y, m/s | psi rate, rad/s ]

``psi_t`` is the yaw of the rotation about z closest to ``R_world_root R_WORLD_REST^T`` (:func:`heading_yaw`:
exact for an upright body, continuous through cartwheels and flips, where the pelvis's left or forward
axis turns vertical). The state is PoseReg's "root translation, root orientation, joint rotations and
their velocities", made invariant to where the subject stands and faces: the world trajectory comes from
integrating ``vel`` from a start (x, y, psi) (:func:`decode_state`), the root height is regressed
absolutely (no vertical drift), joint positions are forward kinematics of the canonical body.

**PoseReg** (Yuan and Kitani, ECCV 2018/2019): per-pair flow features -> a Linear + ReLU -> a causal LSTM
-> an MLP -> the pose state. Output for pair t (frames t -> t + 1): ``vel_t`` and ``body_{t+1}``; frame 0
repeats frame 1's body. It never sees a pose.

**Kinpoly-OF** (Luo et al., NeurIPS 2021, its optical-flow-only variant, kinematics without the physics
controller): a per-step MLP of ``[body_t (standardised) | flow features of pair t (standardised)]`` ->
``(body_{t+1} - body_t, vel_t)``, rolled out from an initial body state and trained through the whole
rollout (back-propagation through time). The start is the ground-truth first frame (Kinpoly's evaluation
initialises from the GT pose) or, without ground truth, the training-mean state; training starts
``mean_start`` of its windows from that mean so both uses are in distribution.

Loss (both): L1 on ``body`` + ``vel_weight`` L1 on ``vel`` + ``joint_weight`` L1 on the root-relative joint
positions (metres, FK of the predicted and true rotations), averaged per frame pair.

Buffers set from the training data (saved with the weights): feature mean / std, body and velocity
mean / std (outputs are ``mean + std * network``; Kinpoly-OF's step is ``std * network``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import torch
from jaxtyping import Bool, Float
from torch import Tensor, nn

from egoego_lib.body.kinematics import joints_from_global
from egoego_lib.body.skeleton import canonical_skeleton
from egoego_lib.conventions import FPS, NUM_JOINTS, PELVIS, R_WORLD_REST
from egoego_lib.geometry.gravity import yaw_rotation
from egoego_lib.geometry.rotations import matrix_to_rot6d, orthonormalize, rot6d_to_matrix
from egoego_lib.geometry.torch_rotations import rot6d_to_matrix as rot6d_to_matrix_t
from egoego_lib.models.common import StepRandom
from egoego_lib.models.flow_encoder import FlowFeatureConfig

Array = np.ndarray
Preset = Literal["paper", "tiny"]

BODY_DIMS = 1 + 6 * NUM_JOINTS
"""Root height and 22 heading-frame 6D rotations per frame."""
VEL_DIMS = 3
"""Heading-frame root velocity (x, y, m/s) and heading rate (rad/s) per frame pair."""
VIDEO_BASELINE_KINDS: tuple[str, ...] = ("posereg", "kinpoly_of")


# --- the pose state (numpy) ------------------------------------------------------------------------------
def heading_yaw(R_world_root: Float[Array, "*T 3 3"]) -> Float[Array, "*T"]:
    """Yaw (rad) of the rotation about z closest to ``R_world_root R_WORLD_REST^T`` (0 = facing -y, as the
    rest pose; see the module docstring)."""
    M = np.asarray(R_world_root, dtype=np.float64) @ np.asarray(R_WORLD_REST).T
    return np.arctan2(M[..., 1, 0] - M[..., 0, 1], M[..., 0, 0] + M[..., 1, 1])


def wrap_angle(a: Array) -> Array:
    """Angles into [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def video_targets(
    joints: Float[Array, "T 22 3"], rotations: Float[Array, "T 22 3 3"], fps: float = FPS
) -> tuple[Float[Array, "T 133"], Float[Array, "N 3"]]:
    """The pose state of a motion: ``body`` per frame and ``vel`` per frame pair (N = T - 1)."""
    j = np.asarray(joints, dtype=np.float64)
    R = orthonormalize(np.asarray(rotations, dtype=np.float64))
    T = len(j)
    if j.shape != (T, NUM_JOINTS, 3) or R.shape != (T, NUM_JOINTS, 3, 3) or T < 2:
        raise ValueError(f"need (T >= 2, 22, 3) joints and (T, 22, 3, 3) rotations, got {j.shape}, {R.shape}")
    psi = heading_yaw(R[:, PELVIS])
    Rz_inv = yaw_rotation(-psi)  # (T, 3, 3)
    local = np.einsum("tij,tkjl->tkil", Rz_inv, R)
    body = np.concatenate([j[:, PELVIS, 2:3], matrix_to_rot6d(local).reshape(T, 6 * NUM_JOINTS)], axis=1)
    step = np.einsum("tij,tj->ti", Rz_inv[:-1], np.diff(j[:, PELVIS], axis=0))
    vel = np.concatenate([step[:, :2] * fps, wrap_angle(np.diff(psi))[:, None] * fps], axis=1)
    assert body.shape == (T, BODY_DIMS) and vel.shape == (T - 1, VEL_DIMS)
    return body, vel


def decode_state(
    body: Float[Array, "T 133"],
    vel: Float[Array, "N 3"],
    xy0: Float[Array, "2"] | tuple[float, float] = (0.0, 0.0),
    yaw0: float = 0.0,
    fps: float = FPS,
) -> tuple[Float[Array, "T 22 3"], Float[Array, "T 22 3 3"]]:
    """World joints and global rotations from a pose state: heading and root x, y integrated from
    ``(xy0, yaw0)`` at frame 0 by the per-pair velocities, root height as predicted, joints by FK."""
    body = np.asarray(body, dtype=np.float64)
    vel = np.asarray(vel, dtype=np.float64)
    T = len(body)
    if body.shape != (T, BODY_DIMS) or vel.shape != (T - 1, VEL_DIMS):
        raise ValueError(
            f"need body (T, {BODY_DIMS}) and vel (T - 1, {VEL_DIMS}), got {body.shape}, {vel.shape}"
        )
    psi = float(yaw0) + np.concatenate([[0.0], np.cumsum(vel[:, 2]) / fps])
    Rz = yaw_rotation(psi)
    steps = np.einsum("tij,tj->ti", Rz[:-1, :2, :2], vel[:, :2] / fps)
    root = np.zeros((T, 3))
    root[:, :2] = np.asarray(xy0, dtype=np.float64) + np.concatenate([np.zeros((1, 2)), np.cumsum(steps, 0)])
    root[:, 2] = body[:, 0]
    local = rot6d_to_matrix(body[:, 1:].reshape(T, NUM_JOINTS, 6))
    R = np.einsum("tij,tkjl->tkil", Rz, local)
    return joints_from_global(R, root), R


# --- shared torch pieces -----------------------------------------------------------------------------------
def _mlp(width: int, hidden: tuple[int, ...], out: int) -> nn.Sequential:
    layers: list[nn.Module] = []
    for h in hidden:
        layers += [nn.Linear(width, h), nn.ReLU()]
        width = h
    return nn.Sequential(*layers, nn.Linear(width, out))


class _VideoBaseline(nn.Module):
    """Buffers, FK loss and numpy inference shared by PoseReg and Kinpoly-OF."""

    config: PoseRegConfig | KinpolyOFConfig
    stochastic = False
    uses_start_body = False
    """Whether :meth:`sequence` starts from a given first-frame body (Kinpoly-OF) or ignores it (PoseReg)."""
    feat_mean: Tensor
    feat_std: Tensor
    body_mean: Tensor
    body_std: Tensor
    vel_mean: Tensor
    vel_std: Tensor
    offsets: Tensor

    def __init__(self, features: FlowFeatureConfig) -> None:
        super().__init__()
        D = features.dim
        self.register_buffer("feat_mean", torch.zeros(D))
        self.register_buffer("feat_std", torch.ones(D))
        self.register_buffer("body_mean", torch.zeros(BODY_DIMS))
        self.register_buffer("body_std", torch.ones(BODY_DIMS))
        self.register_buffer("vel_mean", torch.zeros(VEL_DIMS))
        self.register_buffer("vel_std", torch.ones(VEL_DIMS))
        skel = canonical_skeleton()
        self.parents = skel.parents
        self.register_buffer(
            "offsets", torch.tensor(np.asarray(skel.offsets), dtype=torch.float32), persistent=False
        )

    def set_statistics(
        self, features: Float[Array, "M D"], body: Float[Array, "K 133"], vel: Float[Array, "M 3"]
    ) -> None:
        """Store the standardisation of inputs and outputs (call once, before training)."""
        for name, x in (("feat", features), ("body", body), ("vel", vel)):
            a = np.asarray(x, dtype=np.float64)
            getattr(self, f"{name}_mean").copy_(torch.from_numpy(a.mean(0)).float())
            getattr(self, f"{name}_std").copy_(torch.from_numpy(np.maximum(a.std(0), 1e-3)).float())

    def standardized(self, features: Float[Tensor, "B N D"]) -> Float[Tensor, "B N D"]:
        if features.shape[-1] != self.feat_mean.shape[0]:
            raise ValueError(
                f"{type(self).__name__} takes {self.feat_mean.shape[0]}-d flow features, got {features.shape[-1]}"
                " (the model's FlowFeatureConfig must match the one that made them)"
            )
        return (features - self.feat_mean) / self.feat_std

    def joints_relative(self, body: Float[Tensor, "*B 133"]) -> Float[Tensor, "*B 22 3"]:
        """Root-relative joint positions (heading frame, metres) by FK of the 6D rotations."""
        R = rot6d_to_matrix_t(body[..., 1:].reshape(*body.shape[:-1], NUM_JOINTS, 6))
        out: list[Tensor] = [torch.zeros_like(R[..., 0, :, 0])]
        for j, p in enumerate(self.parents):
            if p >= 0:
                out.append(out[p] + (R[..., p, :, :] @ self.offsets[j].to(R.dtype)))
        return torch.stack(out, dim=-2)

    def sequence(
        self,
        features: Float[Tensor, "B N D"],
        valid: Bool[Tensor, "B N"],
        body0: Float[Tensor, "B 133"] | None,
    ) -> tuple[Float[Tensor, "B N 133"], Float[Tensor, "B N 3"]]:
        """``body_{t+1}`` and ``vel_t`` for every pair t (subclasses)."""
        raise NotImplementedError

    def state_loss(
        self, batch: dict[str, Tensor], body: Float[Tensor, "B N 133"], vel: Float[Tensor, "B N 3"]
    ) -> tuple[Tensor, Tensor]:
        c = self.config
        valid = batch["valid"]
        l_body = (body - batch["body"]).abs().mean(-1)
        l_vel = (vel - batch["vel"]).abs().mean(-1)
        l_joint = (self.joints_relative(body) - self.joints_relative(batch["body"])).abs().mean((-1, -2))
        total = ((l_body + c.vel_weight * l_vel + c.joint_weight * l_joint) * valid.float()).sum()
        return total, valid.sum().to(torch.float64)

    @torch.no_grad()
    def predict(
        self, features: Float[Array, "N D"], body0: Float[Array, "133"] | None = None
    ) -> tuple[Float[Array, "T 133"], Float[Array, "N 3"]]:
        """The pose state of a whole sequence (T = N + 1 frames) from its N per-pair features; ``body0``:
        the first frame's body state (Kinpoly-OF's start and frame 0; None = the training mean); PoseReg
        ignores it (its frame 0 repeats frame 1)."""
        f = np.asarray(features, dtype=np.float32)
        if f.ndim != 2 or len(f) < 1:
            raise ValueError(f"need (N >= 1, D) features, got {f.shape}")
        device = self.feat_mean.device
        x = torch.from_numpy(f)[None].to(device)
        valid = torch.ones(1, len(f), dtype=torch.bool, device=device)
        b0 = (
            None
            if body0 is None
            else torch.as_tensor(np.asarray(body0), dtype=torch.float32, device=device)[None]
        )
        was = self.training
        self.eval()
        body, vel = self.sequence(x, valid, b0)
        self.train(was)
        body = body[0].double().cpu().numpy()
        first = body[:1] if b0 is None or not self.uses_start_body else b0.double().cpu().numpy()
        return np.concatenate([first, body]), vel[0].double().cpu().numpy()


# --- PoseReg -----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PoseRegConfig:
    """PoseReg: a causal LSTM from flow features to the pose state (``paper``: EgoPose-like sizes)."""

    kind: Literal["posereg"] = "posereg"
    """Tag of the model in serialized configs."""
    features: FlowFeatureConfig = field(default_factory=FlowFeatureConfig)
    """How a video becomes the per-pair input features (HeadNet's, so their cache is shared)."""
    window: int = 120
    """Frame pairs per training window (inference runs the LSTM over the whole sequence)."""
    embed: int = 512
    """Width of the Linear + ReLU before the LSTM."""
    hidden: int = 512
    """LSTM hidden width."""
    n_layers: int = 2
    """LSTM layers."""
    mlp: tuple[int, ...] = (512, 256)
    """Hidden widths of the output MLP."""
    vel_weight: float = 1.0
    """Weight of the velocity term."""
    joint_weight: float = 1.0
    """Weight of the FK joint-position term."""

    @classmethod
    def preset(cls, name: Preset) -> PoseRegConfig:
        if name == "paper":
            return cls()
        return cls(window=60, embed=128, hidden=128, n_layers=1, mlp=(128,))


class PoseReg(_VideoBaseline):
    config: PoseRegConfig

    def __init__(self, config: PoseRegConfig) -> None:
        super().__init__(config.features)
        self.config = c = config
        self.embed = nn.Sequential(nn.Linear(c.features.dim, c.embed), nn.ReLU())
        self.lstm = nn.LSTM(c.embed, c.hidden, num_layers=c.n_layers, batch_first=True)
        self.head = _mlp(c.hidden, c.mlp, BODY_DIMS + VEL_DIMS)

    def sequence(self, features, valid, body0=None):
        del body0  # PoseReg regresses every frame; it takes no initial pose
        B, N, _ = features.shape
        h, _ = self.lstm(self.embed(self.standardized(features) * valid[..., None]))
        out = self.head(h)
        body = self.body_mean + self.body_std * out[..., :BODY_DIMS]
        vel = self.vel_mean + self.vel_std * out[..., BODY_DIMS:]
        assert body.shape == (B, N, BODY_DIMS) and vel.shape == (B, N, VEL_DIMS)
        return body, vel

    def loss_terms(self, batch: dict[str, Tensor], rng: StepRandom) -> tuple[Tensor, Tensor]:
        """Summed loss over the valid pairs and their count; batch: features, valid, body0, body, vel."""
        del rng
        body, vel = self.sequence(batch["features"], batch["valid"])
        return self.state_loss(batch, body.float(), vel.float())


# --- Kinpoly-OF --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class KinpolyOFConfig:
    """Kinpoly-OF: a per-step kinematic regressor driven by optical flow alone (EgoEgo Table 1)."""

    kind: Literal["kinpoly_of"] = "kinpoly_of"
    """Tag of the model in serialized configs."""
    features: FlowFeatureConfig = field(default_factory=FlowFeatureConfig)
    """How a video becomes the per-pair input features (HeadNet's, so their cache is shared)."""
    window: int = 120
    """Frame pairs per training rollout (back-propagation through time over all of them)."""
    hidden: int = 512
    """MLP hidden width."""
    n_layers: int = 3
    """MLP layers (Linear + ReLU), then the output Linear."""
    mean_start: float = 0.5
    """Fraction of training rollouts started from the training-mean body instead of the true first frame
    (the GT-free start)."""
    vel_weight: float = 1.0
    """Weight of the velocity term."""
    joint_weight: float = 1.0
    """Weight of the FK joint-position term."""

    @classmethod
    def preset(cls, name: Preset) -> KinpolyOFConfig:
        if name == "paper":
            return cls()
        return cls(window=60, hidden=256, n_layers=2)


class KinpolyOF(_VideoBaseline):
    config: KinpolyOFConfig
    uses_start_body = True

    def __init__(self, config: KinpolyOFConfig) -> None:
        super().__init__(config.features)
        self.config = c = config
        self.mlp = _mlp(BODY_DIMS + c.features.dim, (c.hidden,) * c.n_layers, BODY_DIMS + VEL_DIMS)
        out = self.mlp[-1]
        assert isinstance(out, nn.Linear)
        nn.init.zeros_(out.weight)  # start as "keep the pose, move at the mean velocity"
        nn.init.zeros_(out.bias)

    def sequence(self, features, valid, body0=None):
        B, N, _ = features.shape
        x = self.standardized(features) * valid[..., None]
        prev = self.body_mean.expand(B, BODY_DIMS) if body0 is None else body0
        bodies, vels = [], []
        for t in range(N):
            out = self.mlp(torch.cat([(prev - self.body_mean) / self.body_std, x[:, t]], dim=-1))
            prev = prev + self.body_std * out[:, :BODY_DIMS]
            bodies.append(prev)
            vels.append(self.vel_mean + self.vel_std * out[:, BODY_DIMS:])
        body, vel = torch.stack(bodies, 1), torch.stack(vels, 1)
        assert body.shape == (B, N, BODY_DIMS) and vel.shape == (B, N, VEL_DIMS)
        return body, vel

    def loss_terms(self, batch: dict[str, Tensor], rng: StepRandom) -> tuple[Tensor, Tensor]:
        """As PoseReg's; each rollout starts from the true first body or (``mean_start``) the mean."""
        body0 = batch["body0"]
        from_mean = (rng.randint(1_000_000) < int(self.config.mean_start * 1_000_000)).to(body0.device)
        body0 = torch.where(from_mean[:, None], self.body_mean.expand_as(body0), body0)
        body, vel = self.sequence(batch["features"], batch["valid"], body0)
        return self.state_loss(batch, body.float(), vel.float())


__all__ = [
    "BODY_DIMS",
    "VEL_DIMS",
    "VIDEO_BASELINE_KINDS",
    "KinpolyOF",
    "KinpolyOFConfig",
    "PoseReg",
    "PoseRegConfig",
    "decode_state",
    "heading_yaw",
    "video_targets",
    "wrap_angle",
]
