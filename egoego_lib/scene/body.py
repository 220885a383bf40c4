"""A body surface for penetration tests: points on capsules around the canonical bones.

SMPL's mesh is not available here, so the body is 23 capsules (torso chain, hips, collars, head,
limbs, hands, feet) on the canonical skeleton, each rigidly attached to one joint's frame, with
radii chosen to match the SMPL neutral mean body (about 1.70 m tall; the eyes of
:data:`~egoego_lib.conventions.EYE_OFFSET_HEAD` lie on the head capsule's surface). Points are
sampled deterministically on every capsule's surface (rings on the cylinder, a Fibonacci lattice on
the caps, spacing ``h``) and points hidden inside another capsule are dropped, so what remains is a
surface like SMPL's vertices.

Penetration threshold. The official filter cuts a clip when ``sum_i |min(d_i, 0)| > 2`` over
SMPL's 6890 vertices. That sum is ``rho * integral |d| dA`` over the penetrating surface, with
``rho`` the vertex density; equal physical penetration therefore needs a threshold proportional to
the density: ``threshold = 2 * (N / A) / (6890 / A_SMPL)``, with ``N`` points on a capsule
surface of area ``A`` and ``A_SMPL = 1.8 m^2`` (an adult's body surface area, Du Bois). If our
surface area equalled SMPL's this is the plain ``2 * N / 6890``. In physical terms the paper's
threshold is ``2 / 3828 m^-2 = 5.2e-4 m^3``, e.g. a 10 x 10 cm patch of skin 5 cm deep in a wall.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np
from jaxtyping import Float

from egoego_lib.body.skeleton import Skeleton, canonical_skeleton
from egoego_lib.conventions import NUM_JOINTS, assert_shape

Array = np.ndarray

SMPL_NUM_VERTICES: Final[int] = 6890
SMPL_SURFACE_AREA: Final[float] = 1.8
"""m^2: body surface area of an average adult (Du Bois formula), standing in for SMPL's mean body."""
OFFICIAL_PENETRATION_THRESHOLD: Final[float] = 2.0
"""The official ARES cut: sum of |negative SDF| over SMPL-H vertices above 2."""

# (start, end, frame joint, radius): start/end are a joint index or an offset (x, y, z) from the
# frame joint in its rest frame (+x left, +y up, +z forward). Both ends must be rigid in the frame
# joint's frame: the joint itself, one of its children, or a fixed offset.
_CAPSULES: Final = (
    (0, 3, 0, 0.11),  # pelvis - spine1
    (1, 2, 0, 0.095),  # hip - hip
    (3, 6, 3, 0.11),  # spine1 - spine2
    (6, 9, 6, 0.12),  # spine2 - spine3 (chest)
    (9, 12, 9, 0.10),  # spine3 - neck
    (13, 14, 9, 0.07),  # collar - collar (shoulder girdle)
    (12, 15, 12, 0.05),  # neck
    ((0.0, 0.03, 0.0), (0.0, 0.13, 0.0), 15, 0.095),  # head
    (1, 4, 1, 0.075),  # left thigh
    (4, 7, 4, 0.055),  # left shin
    (7, 10, 7, 0.04),  # left foot
    (2, 5, 2, 0.075),  # right thigh
    (5, 8, 5, 0.055),  # right shin
    (8, 11, 8, 0.04),  # right foot
    (13, 16, 13, 0.05),  # left shoulder
    (16, 18, 16, 0.05),  # left upper arm
    (18, 20, 18, 0.04),  # left forearm
    (20, (0.08, 0.0, 0.0), 20, 0.035),  # left hand
    (14, 17, 14, 0.05),  # right shoulder
    (17, 19, 17, 0.05),  # right upper arm
    (19, 21, 19, 0.04),  # right forearm
    (21, (-0.08, 0.0, 0.0), 21, 0.035),  # right hand
)


@dataclass(frozen=True, eq=False)
class BodyPoints:
    """Surface points, each fixed in one joint's rest frame."""

    joint: np.ndarray
    """(N,) index of the joint each point moves with."""
    local: np.ndarray
    """(N, 3) point in that joint's rest frame, relative to the joint."""
    area: float
    """m^2: area of the capsule surface the points cover (hidden parts excluded)."""
    spacing: float
    """Target distance between neighbouring points, metres."""

    @property
    def num_points(self) -> int:
        return len(self.joint)

    @property
    def density(self) -> float:
        """Points per m^2."""
        return self.num_points / self.area

    def penetration_threshold(self, smpl_threshold: float = OFFICIAL_PENETRATION_THRESHOLD) -> float:
        """The official threshold rescaled to this point density (module docstring)."""
        return float(smpl_threshold * self.density / (SMPL_NUM_VERTICES / SMPL_SURFACE_AREA))

    def world(
        self, joints: Float[Array, "T 22 3"], rotations: Float[Array, "T 22 3 3"]
    ) -> Float[Array, "T N 3"]:
        """Points in the world for every frame of a clip (joints + R_world_joint @ local)."""
        joints = np.asarray(joints, dtype=np.float64)
        rotations = np.asarray(rotations, dtype=np.float64)
        assert_shape("joints", joints, (None, NUM_JOINTS, 3))
        assert_shape("rotations", rotations, (len(joints), NUM_JOINTS, 3, 3))
        return joints[:, self.joint] + np.einsum("tnij,nj->tni", rotations[:, self.joint], self.local)


def _endpoint(spec: int | tuple[float, float, float], frame: int, skel: Skeleton) -> Array:
    """Rest-frame offset of a capsule end from its frame joint."""
    if isinstance(spec, int):
        if spec != frame and skel.parents[spec] != frame:
            raise ValueError(f"capsule end joint {spec} is not rigid in joint {frame}'s frame")
        return skel.rest_joints[spec] - skel.rest_joints[frame]
    return np.asarray(spec, dtype=np.float64)


def _fibonacci_sphere(n: int) -> Array:
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    phi = np.pi * (1 + 5**0.5) * i
    r = np.sqrt(1 - z**2)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def _capsule_points(a: Array, b: Array, radius: float, spacing: float) -> Array:
    """Deterministic points on the surface of the capsule around segment a-b."""
    axis = b - a
    length = float(np.linalg.norm(axis))
    u = axis / length if length > 1e-9 else np.array([0.0, 1.0, 0.0])
    helper = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    e1 = np.cross(u, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(u, e1)
    pts = []
    n_len = max(1, round(length / spacing)) if length > 1e-9 else 0
    n_around = max(6, round(2 * np.pi * radius / spacing))
    for k in range(n_len):
        t = (k + 0.5) / n_len
        ang = 2 * np.pi * (np.arange(n_around) + 0.5 * (k % 2)) / n_around
        ring = np.cos(ang)[:, None] * e1 + np.sin(ang)[:, None] * e2
        pts.append(a + t * axis + radius * ring)
    n_sphere = max(8, round(4 * np.pi * radius**2 / spacing**2))
    dirs = _fibonacci_sphere(n_sphere)
    along = dirs @ u
    pts.append(a + radius * dirs[along <= 0])
    pts.append(b + radius * dirs[along > 0])
    return np.concatenate(pts)


def _segment_distance(p: Array, a: Array, b: Array) -> Array:
    ab = b - a
    t = np.clip(((p - a) @ ab) / max(float(ab @ ab), 1e-12), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


def capsule_body(spacing: float = 0.03, skeleton: Skeleton | None = None) -> BodyPoints:
    """The capsule body of the canonical skeleton, points about ``spacing`` metres apart."""
    skel = skeleton or canonical_skeleton()
    caps = []
    for start, end, frame, radius in _CAPSULES:
        a, b = _endpoint(start, frame, skel), _endpoint(end, frame, skel)
        caps.append((a, b, frame, radius))
    joints, locals_, area = [], [], 0.0
    for i, (a, b, frame, radius) in enumerate(caps):
        pts = _capsule_points(a, b, radius, spacing)
        model = pts + skel.rest_joints[frame]
        keep = np.ones(len(pts), bool)
        for j, (a2, b2, frame2, r2) in enumerate(caps):
            if j != i:
                origin = skel.rest_joints[frame2]
                keep &= _segment_distance(model, a2 + origin, b2 + origin) > r2 - 1e-6
        length = float(np.linalg.norm(b - a))
        area += (2 * np.pi * radius * length + 4 * np.pi * radius**2) * keep.mean()
        joints.append(np.full(int(keep.sum()), frame))
        locals_.append(pts[keep])
    return BodyPoints(
        joint=np.concatenate(joints), local=np.concatenate(locals_), area=float(area), spacing=spacing
    )


def capsule_specs(skeleton: Skeleton | None = None) -> tuple[tuple[Array, Array, int, float], ...]:
    """Every body capsule as ``(a, b, frame, radius)``: its end points in the rest frame of the joint
    ``frame`` it is rigidly attached to, relative to that joint (metres), and its radius."""
    skel = skeleton or canonical_skeleton()
    return tuple(
        (_endpoint(start, frame, skel), _endpoint(end, frame, skel), frame, radius)
        for start, end, frame, radius in _CAPSULES
    )


def capsule_segments(
    joints: Float[Array, "*B 22 3"], rotations: Float[Array, "*B 22 3 3"], skeleton: Skeleton | None = None
) -> tuple[Float[Array, "*B C 2 3"], Float[Array, " C"]]:
    """World end points of every body capsule and their radii (for drawing the body)."""
    skel = skeleton or canonical_skeleton()
    joints = np.asarray(joints, dtype=np.float64)
    rotations = np.asarray(rotations, dtype=np.float64)
    ends, radii = [], []
    for start, end, frame, radius in _CAPSULES:
        a, b = _endpoint(start, frame, skel), _endpoint(end, frame, skel)
        R = rotations[..., frame, :, :]
        p = joints[..., frame, :]
        ends.append(np.stack([p + R @ a, p + R @ b], axis=-2))
        radii.append(radius)
    return np.stack(ends, axis=-3), np.array(radii)
