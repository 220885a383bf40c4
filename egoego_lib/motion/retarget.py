"""Retargeting a source skeleton's motion onto the canonical SMPL-22 body.

Every importer first expresses its motion as a :class:`SourceTrack`: for each of the 22 SMPL
joints, a world position (z up, metres) and the world rotation of the source joint that drives the
bone leaving it, plus the same quantities in the source's rest pose. :func:`retarget` then

1. finds per joint a constant rotation ``M_j`` from the source joint's frame to the canonical joint's,
   so that the canonical global rotation is predicted as ``F_j M_j`` (``F_j`` the source joint's global
   rotation). Normally ``M_j = F_j(rest)ᵀ K_j R_WORLD_REST`` with a *rest correction* ``K_j`` turning the
   canonical rest bone directions into the source's zero-pose ones (e.g. DeepMimic's hanging arms vs
   SMPL's T-pose). Where a zero-pose bone points more than :data:`FLIPPED_DEG` away from the canonical
   one (the Reallusion CC rig's legs point up at zero rotation), that rotation's twist is undefined, so
   ``M_j`` is fitted to the whole motion instead (one Wahba problem over all frames, parents first): the
   bones must point along the source's, and the joint's rotation relative to its parent is closest to
   the rest relation (identity) on average, which fixes the twist one bone leaves open. Leaves below
   such a joint (wrists, toes) are fitted the same way;
2. predicts each canonical global rotation as ``F_j M_j``;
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
        """Mean hip->knee->ankle length of the source (metres): median joint distances over the frames,
        which a zero pose that is not a T-pose does not change."""
        p = self.positions

        def bone(a: int, b: int) -> float:
            return float(np.median(np.linalg.norm(p[:, b] - p[:, a], axis=-1)))

        return float(np.mean([bone(c[0], c[1]) + bone(c[1], c[2]) for c in (LEFT_LEG, RIGHT_LEG)]))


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


FLIPPED_DEG = 120.0
"""A zero-pose bone this far from the canonical rest bone is flipped: its rest correction is undefined."""


def _rest_corrections(track: SourceTrack, skel: Skeleton) -> tuple[np.ndarray, np.ndarray]:
    """``K_j`` (22, 3, 3) with ``K_j R_WORLD_REST o_c`` along the source rest bone j -> c, and which joints
    (22,) bool have a flipped zero-pose bone (module docstring: they are fitted to the motion)."""
    K = np.broadcast_to(np.eye(3), (NUM_JOINTS, 3, 3)).copy()
    flipped = np.zeros(NUM_JOINTS, dtype=bool)
    for j in range(NUM_JOINTS):
        kids = skel.children[j]
        if not kids:
            continue
        u, _ = _unit_or_zero(skel.offsets[list(kids)] @ R_WORLD_REST.T)
        v, ok = _unit_or_zero(track.rest_positions[list(kids)] - track.rest_positions[j])
        K[j] = wahba(u[None], v[None], ok[None], TWIST_WEIGHT)[0]
        cos = (u * v).sum(-1)[ok > 0]
        flipped[j] = bool(len(cos)) and float(cos.min()) < np.cos(np.deg2rad(FLIPPED_DEG))
    for j in range(NUM_JOINTS):
        if not skel.children[j] and j != HEAD:  # wrists and toes continue their parent's correction
            K[j] = K[skel.parents[j]]
            flipped[j] = flipped[skel.parents[j]]
    return K, flipped


PARENT_WEIGHT = 0.05
"""Weight of the "relative to the parent as at rest" term when fitting ``M_j`` to the motion, per frame,
relative to a bone direction (weight 1)."""


def _fit_constant_rotation(
    F: np.ndarray,
    bones_local: np.ndarray,
    bones_ok: np.ndarray,
    offsets: np.ndarray,
    parent: np.ndarray | None,
) -> np.ndarray:
    """``M`` (3, 3) minimising ``Σ_t Σ_c ok |M o_c - F_tᵀ v_tc|² + w Σ_t |F_t M - R_parent,t|²``.

    ``F``: (T, 3, 3) source rotations; ``bones_local``: (T, K, 3) unit source bones in world axes;
    ``offsets``: (K, 3) canonical rest bones (model frame); ``parent``: (T, 3, 3) or None (the root)."""
    u, _ = _unit_or_zero(offsets)
    v_local = np.einsum("tji,tkj->tki", F, bones_local)  # F_tᵀ v_tc
    prof = np.einsum("tk,tki,kj->ij", bones_ok, v_local, u)
    if parent is not None:
        prof = prof + PARENT_WEIGHT * np.einsum("tji,tjk->ik", F, parent)
    U, _, Vt = np.linalg.svd(prof)
    d = np.sign(np.linalg.det(U @ Vt)) or 1.0
    U[:, 2] *= d
    return U @ Vt


def fitted_joints(track: SourceTrack, skeleton: Skeleton | None = None) -> list[str]:
    """Names of the joints whose source-to-canonical rotation :func:`retarget` fits to the motion."""
    from egoego_lib.conventions import JOINT_NAMES

    _, flipped = _rest_corrections(track, skeleton or canonical_skeleton())
    return [n for n, f in zip(JOINT_NAMES, flipped, strict=True) if f]


def retarget(track: SourceTrack, skeleton: Skeleton | None = None) -> tuple[np.ndarray, np.ndarray, float]:
    """Canonical ``(joints (T,22,3), rotations (T,22,3,3), root_scale)`` for a source track.

    ``root_scale`` = canonical leg length / source leg length, applied to the root trajectory.
    The floor is not touched here (see :mod:`egoego_lib.motion.floor`).
    """
    skel = skeleton or canonical_skeleton()
    T = track.positions.shape[0]
    K, flipped = _rest_corrections(track, skel)
    M = np.swapaxes(track.rest_frames, -1, -2) @ K @ R_WORLD_REST
    rot = np.zeros((T, NUM_JOINTS, 3, 3))
    for j in range(NUM_JOINTS):  # parents first (SMPL order)
        kids = list(skel.children[j])
        v, ok = (
            _unit_or_zero(track.positions[:, kids] - track.positions[:, j : j + 1])
            if kids
            else (np.zeros((T, 0, 3)), np.zeros((T, 0)))
        )
        if flipped[j]:
            parent = rot[:, skel.parents[j]] if skel.parents[j] >= 0 else None
            M_j = _fit_constant_rotation(track.frames[:, j], v, ok, skel.offsets[kids], parent)
        else:
            M_j = M[j]
        pred = track.frames[:, j] @ M_j
        if not kids:
            rot[:, j] = pred
            continue
        u, _ = _unit_or_zero(np.einsum("tij,kj->tki", pred, skel.offsets[kids]))
        fix = wahba(u, v, ok, TWIST_WEIGHT)
        rot[:, j] = fix @ pred
    src_leg = track.leg_length
    if not src_leg > 0.05:
        raise ClipError(f"source leg length {src_leg:.3f} m is implausible: wrong units or joint map?")
    scale = skel.leg_length / src_leg
    joints = joints_from_global(rot, track.positions[:, 0] * scale, skel)
    assert joints.shape == (T, NUM_JOINTS, 3)
    return joints, rot, float(scale)
