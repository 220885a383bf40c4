"""Foot locking: keep a foot still while it rests on the floor, by two-bone IK of the leg.

A generated or regressed body rarely stops its feet dead when they bear weight; foot skating (FS) counts
exactly that. Post-processing that many motion generators use (not in the EgoEgo release):

1. the body's own floor (:func:`~egoego_lib.motion.floor.estimate_floor_height`, so a body generated a
   few centimetres too tall or too short is judged against its own floor);
2. per ankle and toe, *contact* frames: lower than :attr:`FootLockConfig.ankle_height` /
   :attr:`~FootLockConfig.toe_height` above that floor and slower than :attr:`~FootLockConfig.speed`;
   runs shorter than :attr:`~FootLockConfig.min_frames` are dropped;
3. during a contact run the joint's target is its median x, y over the run (its own height kept), eased in
   and out over :attr:`~FootLockConfig.ease` frames;
4. each leg is re-posed by analytic two-bone IK (hip fixed, the knee kept in the plane of the predicted
   knee, lengths canonical), then the foot is turned to its toe target; every rotation changes by the
   smallest rotation that moves its bone, so twists are kept; joints are recomputed by FK from the pelvis.

With FK-consistent input (joints = FK of the rotations) the output is FK-consistent too; with a model's
predicted positions (``fk=False``) only the legs' positions and rotations change. The upper body and the
head never move.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from jaxtyping import Bool, Float

from egoego_lib.body.kinematics import joints_from_global
from egoego_lib.body.skeleton import canonical_skeleton
from egoego_lib.conventions import FPS
from egoego_lib.geometry.rotations import axis_angle_to_matrix
from egoego_lib.motion.floor import estimate_floor_height

Array = np.ndarray
LEGS = {"left": (1, 4, 7, 10), "right": (2, 5, 8, 11)}
"""hip, knee, ankle, toe per side."""


@dataclass(frozen=True)
class FootLockConfig:
    ankle_height: float = 0.10
    """Metres above the body's floor under which an ankle can be in contact (the FS threshold is 0.08)."""
    toe_height: float = 0.05
    """Metres above the body's floor under which a toe can be in contact (the FS threshold is 0.04)."""
    speed: float = 0.4
    """m/s; a joint faster than this is not resting."""
    min_frames: int = 3
    """Shortest contact run that is locked."""
    ease: int = 3
    """Frames over which a lock is blended in before and out after its run."""


def _runs(mask: Bool[Array, " T"]) -> list[tuple[int, int]]:
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True))


def contact_targets(
    joints: Float[Array, "T 22 3"], fps: float = FPS, config: FootLockConfig = FootLockConfig()
) -> tuple[Float[Array, "T 4 3"], Float[Array, "T 4"], Bool[Array, "T 4"]]:
    """Targets (T, 4, 3), blend weights (T, 4) and contacts (T, 4) for ankle L, toe L, ankle R, toe R."""
    T = len(joints)
    idx = [LEGS["left"][2], LEGS["left"][3], LEGS["right"][2], LEGS["right"][3]]
    heights = [config.ankle_height, config.toe_height] * 2
    floor = estimate_floor_height(joints, fps)
    feet = joints[:, idx]
    speed = np.linalg.norm(np.gradient(feet, axis=0), axis=-1) * fps if T > 1 else np.zeros((T, 4))
    target = feet.copy()
    weight = np.zeros((T, 4))
    contact = np.zeros((T, 4), dtype=bool)
    for k in range(4):
        mask = (feet[:, k, 2] - floor < heights[k]) & (speed[:, k] < config.speed)
        for a, b in _runs(mask):
            if b - a < config.min_frames:
                continue
            contact[a:b, k] = True
            xy = np.median(feet[a:b, k, :2], axis=0)
            lo, hi = max(0, a - config.ease), min(T, b + config.ease)
            for t in range(lo, hi):
                w = 1.0 if a <= t < b else 1.0 - (a - t if t < a else t - b + 1) / (config.ease + 1)
                if w > weight[t, k]:
                    weight[t, k] = w
                    target[t, k, :2] = xy
    return target, weight, contact


def _min_rotation(u: Float[Array, "T 3"], v: Float[Array, "T 3"]) -> Float[Array, "T 3 3"]:
    """The smallest rotations taking directions u to v (frame by frame)."""
    u = u / np.maximum(np.linalg.norm(u, axis=-1, keepdims=True), 1e-12)
    v = v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)
    axis = np.cross(u, v)
    s = np.linalg.norm(axis, axis=-1, keepdims=True)
    angle = np.arctan2(s[..., 0], (u * v).sum(-1))
    return axis_angle_to_matrix(axis / np.maximum(s, 1e-12) * angle[..., None])


def foot_lock(
    joints: Float[Array, "T 22 3"],
    rotations: Float[Array, "T 22 3 3"],
    fps: float = FPS,
    config: FootLockConfig = FootLockConfig(),
    fk: bool = True,
) -> tuple[Float[Array, "T 22 3"], Float[Array, "T 22 3 3"], Bool[Array, "T 4"]]:
    """Locked joints, rotations and the contacts found (module docstring). ``fk=False``: the joints need
    not be FK of the rotations (a model's predicted positions): the IK works on the given positions with
    the legs' own mean bone lengths, the knee, ankle and toe are replaced by the IK's, and the leg
    rotations are turned so that their bones point along the new legs."""
    j = np.asarray(joints, dtype=np.float64)
    R = np.asarray(rotations, dtype=np.float64).copy()
    T = len(j)
    out_j = j.copy()
    skel_offsets = canonical_skeleton().offsets
    target, weight, contact = contact_targets(j, fps, config)
    blended = weight[..., None] * target + (1 - weight[..., None]) * j[:, [7, 10, 8, 11]]
    for k, (hip, knee, ankle, toe) in enumerate(LEGS.values()):
        H, K, A, F = j[:, hip], j[:, knee], j[:, ankle], j[:, toe]
        L1 = np.linalg.norm(K - H, axis=-1).mean()
        L2 = np.linalg.norm(A - K, axis=-1).mean()
        L3 = np.linalg.norm(F - A, axis=-1).mean()
        a_t, f_t = blended[:, 2 * k], blended[:, 2 * k + 1]
        w_a, w_f = weight[:, 2 * k], weight[:, 2 * k + 1]
        if not (w_a.any() or w_f.any()):
            continue
        # where only the toe is held (toe-off), the ankle swings about it at its bone length
        toe_only = (w_f > 0) & (w_a == 0)
        dirs = A - f_t
        a_t = np.where(
            toe_only[:, None],
            f_t + L3 * dirs / np.maximum(np.linalg.norm(dirs, axis=-1, keepdims=True), 1e-9),
            a_t,
        )
        # two-bone IK: the knee on the circle of the hip and ankle spheres, on the predicted knee's side
        d_vec = a_t - H
        d = np.linalg.norm(d_vec, axis=-1)
        d_c = np.clip(d, abs(L1 - L2) + 1e-4, L1 + L2 - 1e-4)
        a_t = H + d_vec / np.maximum(d, 1e-9)[:, None] * d_c[:, None]
        e = d_vec / np.maximum(d, 1e-9)[:, None]
        pole = (K - H) - ((K - H) * e).sum(-1, keepdims=True) * e
        pole /= np.maximum(np.linalg.norm(pole, axis=-1, keepdims=True), 1e-9)
        along = (L1**2 - L2**2 + d_c**2) / (2 * d_c)
        K_new = H + e * along[:, None] + pole * np.sqrt(np.maximum(L1**2 - along**2, 0.0))[:, None]
        toe_dir = np.where(((w_f > 0) | (w_a > 0))[:, None], f_t - a_t, F - A)
        F_new = a_t + L3 * toe_dir / np.maximum(np.linalg.norm(toe_dir, axis=-1, keepdims=True), 1e-9)
        moved = (w_a > 0) | (w_f > 0)

        def bone(r: Array, child: int) -> Array:  # the rotation's own bone direction
            return np.einsum("tij,j->ti", r, skel_offsets[child])

        D1 = _min_rotation(bone(R[:, hip], knee), K_new - H)
        D2 = _min_rotation(bone(R[:, knee], ankle), a_t - K_new)
        D3 = _min_rotation(bone(R[:, ankle], toe), F_new - a_t)
        eye = np.eye(3)
        D1[~moved], D2[~moved], D3[~moved] = eye, eye, eye
        R[:, hip] = D1 @ R[:, hip]
        R[:, knee] = D2 @ R[:, knee]
        R[:, ankle] = D3 @ R[:, ankle]
        R[:, toe] = D3 @ R[:, toe]
        out_j[moved, knee], out_j[moved, ankle], out_j[moved, toe] = K_new[moved], a_t[moved], F_new[moved]
    out = joints_from_global(R, j[:, 0]) if fk else out_j
    assert out.shape == (T, 22, 3)
    return out, R, contact
