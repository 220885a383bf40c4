"""Retargeting a source skeleton's motion onto the canonical SMPL-22 body.

Every importer first expresses its motion as a :class:`SourceTrack`: for each of the 22 SMPL
joints, a world position (z up, metres) and the world rotation of the source joint that drives the
bone leaving it, plus the same quantities in the source's rest pose. :func:`retarget` then

1. finds per joint a *rest correction* ``K_j`` that turns the canonical rest bone directions into the
   source's rest bone directions (e.g. DeepMimic's hanging arms vs SMPL's T-pose);
2. predicts each canonical global rotation as ``Q_j K_j R_WORLD_REST``, with ``Q_j`` the source
   joint's rotation relative to its rest;
3. corrects that prediction so that the canonical bones point exactly along the source's bones
   (a weighted Wahba problem, with a weak pull towards the prediction that fixes the twist when
   the bones alone do not: a single child, collinear children, zero-length source bones);
4. scales the root trajectory by the leg-length ratio (one body for everybody, as the official
   release) and runs canonical FK.

Leaves (head, wrists, toes) have no bone to follow: their rotation is the source joint's, with the
head kept upright-in-rest (``K = I``) and wrists/toes continuing their parent's correction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from egoego_lib.body.kinematics import joints_from_global
from egoego_lib.body.skeleton import Skeleton, canonical_skeleton
from egoego_lib.conventions import HEAD, LEFT_LEG, NUM_JOINTS, R_WORLD_REST, RIGHT_LEG
from egoego_lib.motion.clip import ClipError

MIN_BONE = 1e-3
"""Metres; source bones shorter than this carry no direction."""
TWIST_WEIGHT = 1e-3
"""Weight of the pull towards the predicted rotation, relative to a bone direction (weight 1)."""


@dataclass(frozen=True, eq=False)
class SourceTrack:
    """A source motion mapped onto the 22 SMPL joints, in the z-up world, metres."""

    positions: np.ndarray
    """(T, 22, 3) world positions of the mapped (or virtual) source joints."""
    frames: np.ndarray
    """(T, 22, 3, 3) world rotation of the source joint driving each SMPL joint's outgoing bones."""
    rest_positions: np.ndarray
    """(22, 3) the same joints in the source's rest pose (all local rotations zero), world axes."""
    rest_frames: np.ndarray
    """(22, 3, 3) the source joints' rest rotations in world axes."""
    fps: float
    virtual: np.ndarray
    """(22,) True where the SMPL joint is synthesized (interpolated), not a measured source joint."""

    def __post_init__(self) -> None:
        T = self.positions.shape[0]
        shapes = {
            "positions": (self.positions.shape, (T, NUM_JOINTS, 3)),
            "frames": (self.frames.shape, (T, NUM_JOINTS, 3, 3)),
            "rest_positions": (self.rest_positions.shape, (NUM_JOINTS, 3)),
            "rest_frames": (self.rest_frames.shape, (NUM_JOINTS, 3, 3)),
            "virtual": (self.virtual.shape, (NUM_JOINTS,)),
        }
        for name, (got, want) in shapes.items():
            if got != want:
                raise ClipError(f"source track {name}: expected {want}, got {got}")
        if T == 0:
            raise ClipError("zero-length clip")
        if not (np.isfinite(self.positions).all() and np.isfinite(self.frames).all()):
            raise ClipError("source motion contains NaN or Inf")

    @property
    def leg_length(self) -> float:
        """Mean rest hip->knee->ankle length of the source (metres)."""
        p = self.rest_positions
        legs = [
            np.linalg.norm(p[c[1]] - p[c[0]]) + np.linalg.norm(p[c[2]] - p[c[1]])
            for c in (LEFT_LEG, RIGHT_LEG)
        ]
        return float(np.mean(legs))


def wahba(u: np.ndarray, v: np.ndarray, w: np.ndarray, anchor: float) -> np.ndarray:
    """Rotations ``R`` (B, 3, 3) minimising ``Σ_k w_k |R u_k - v_k|² + anchor · |R - I|²_F``.

    ``u, v``: (B, K, 3) unit vectors; ``w``: (B, K) weights (0 = ignore). Solved by SVD of the
    attitude profile matrix ``B = Σ w v uᵀ + anchor · I`` with the determinant fixed to +1.
    """
    prof = np.einsum("bk,bki,bkj->bij", w, v, u) + anchor * np.eye(3)
    U, _, Vt = np.linalg.svd(prof)
    d = np.sign(np.linalg.det(U @ Vt))
    U[:, :, 2] *= d[:, None]
    return U @ Vt


def _unit_or_zero(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = np.linalg.norm(x, axis=-1, keepdims=True)
    ok = n[..., 0] > MIN_BONE
    return np.where(ok[..., None], x / np.maximum(n, 1e-12), 0.0), ok.astype(np.float64)


def _rest_corrections(track: SourceTrack, skel: Skeleton) -> np.ndarray:
    """``K_j`` (22, 3, 3) with ``K_j R_WORLD_REST o_c`` along the source rest bone j -> c."""
    K = np.broadcast_to(np.eye(3), (NUM_JOINTS, 3, 3)).copy()
    for j in range(NUM_JOINTS):
        kids = skel.children[j]
        if not kids:
            continue
        u, _ = _unit_or_zero(skel.offsets[list(kids)] @ R_WORLD_REST.T)
        v, ok = _unit_or_zero(track.rest_positions[list(kids)] - track.rest_positions[j])
        K[j] = wahba(u[None], v[None], ok[None], TWIST_WEIGHT)[0]
    for j in range(NUM_JOINTS):
        if not skel.children[j] and j != HEAD:  # wrists and toes continue their parent's correction
            K[j] = K[skel.parents[j]]
    return K


def retarget(track: SourceTrack, skeleton: Skeleton | None = None) -> tuple[np.ndarray, np.ndarray, float]:
    """Canonical ``(joints (T,22,3), rotations (T,22,3,3), root_scale)`` for a source track.

    ``root_scale`` = canonical leg length / source leg length, applied to the root trajectory.
    The floor is not touched here (see :mod:`egoego_lib.motion.floor`).
    """
    skel = skeleton or canonical_skeleton()
    T = track.positions.shape[0]
    K = _rest_corrections(track, skel)
    # Q_j: source joint rotation relative to its rest, in world axes.
    Q = track.frames @ np.swapaxes(track.rest_frames, -1, -2)[None]
    pred = Q @ (K @ R_WORLD_REST)[None]
    rot = pred.copy()
    for j in range(NUM_JOINTS):
        kids = list(skel.children[j])
        if not kids:
            continue
        u, _ = _unit_or_zero(np.einsum("tij,kj->tki", pred[:, j], skel.offsets[kids]))
        v, ok = _unit_or_zero(track.positions[:, kids] - track.positions[:, j : j + 1])
        fix = wahba(u, v, ok, TWIST_WEIGHT)
        rot[:, j] = fix @ pred[:, j]
    src_leg = track.leg_length
    if not src_leg > 0.05:
        raise ClipError(f"source leg length {src_leg:.3f} m is implausible: wrong units or joint map?")
    scale = skel.leg_length / src_leg
    joints = joints_from_global(rot, track.positions[:, 0] * scale, skel)
    assert joints.shape == (T, NUM_JOINTS, 3)
    return joints, rot, float(scale)
