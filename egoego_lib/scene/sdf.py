"""Signed distance to a scene: negative inside solid matter, positive in free space.

Sign convention (the EgoEgo one): a body point with ``d < 0`` penetrates the scene, and the
per-frame penetration is ``L_pen = sum_i |min(d_i, 0)|``.

Two implementations share the :class:`SignedDistance` protocol:

* :class:`BoxRoomSDF` (procedural scenes): exact and analytic. The free space is the interior of a
  union of axis-aligned room boxes minus a set of solid boxes (furniture parts, optionally rotated
  about z). For a box with centre c and half-size h, ``q = |p - c| - h`` and
  ``d_box = |max(q, 0)| + min(max_k q_k, 0)``. Then ``d_free = min(-min_i d_room_i, min_k d_solid_k)``.
  Negative values (penetrations) are exact; positive values inside a non-convex room are a lower
  bound on the distance to the nearest wall (a union of boxes has interior faces), which never flips
  a sign.
* :class:`MeshSDF` (scene meshes from files, which are usually open, non-watertight shells): the
  surface is sampled densely (spacing ``h``, default 1.5 cm) with per-sample normals; for a query p
  with nearest sample s of normal n the sign is that of ``sum_k n_k . (p - s_k)`` over the 8 nearest
  samples (front side of the surface = free space; room shells face inward, objects outward, as
  scanned meshes are; near edges and corners every face meeting there votes) and the magnitude is
  ``max(|n . (p - s)|, |p - s| - h)``: exact point-to-plane depth near flat surfaces, Euclidean
  within ``h`` elsewhere. No watertightness is needed, unlike ray containment. Points farther
  than 0.5 m from the surface are answered from a 10 cm subset of the samples (error up to
  about 17 cm there; such points never penetrate anything), which keeps queries fast.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from jaxtyping import Float
from scipy.spatial import KDTree

Array = np.ndarray


class SignedDistance(Protocol):
    """Signed distance to a scene (metres, negative = inside matter)."""

    def __call__(self, points: Float[Array, "*B 3"]) -> Float[Array, "*B"]: ...

    def penetration(self, points: Float[Array, "*B 3"]) -> Float[Array, "*B"]:
        """``max(-d, 0)``: how deep each point is inside matter (0 in free space)."""
        ...


def box_sdf(
    points: Float[Array, "N 3"],
    center: Float[Array, "K 3"],
    half: Float[Array, "K 3"],
    yaw: Float[Array, " K"],
) -> Float[Array, "N K"]:
    """Exact signed distance of N points to K boxes rotated by ``yaw`` about world z (negative inside)."""
    points = np.asarray(points, dtype=np.float64)
    local = points[:, None, :] - np.asarray(center, dtype=np.float64)[None]
    c, s = np.cos(yaw)[None], np.sin(yaw)[None]
    # world -> box frame: rotate by -yaw about z
    x = c * local[..., 0] + s * local[..., 1]
    y = -s * local[..., 0] + c * local[..., 1]
    q = np.abs(np.stack([x, y, local[..., 2]], axis=-1)) - np.asarray(half)[None]
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
    inside = np.minimum(q.max(axis=-1), 0.0)
    return outside + inside


@dataclass(frozen=True, eq=False)
class BoxRoomSDF:
    """Free space = inside the union of ``room`` boxes and outside every ``solid`` box."""

    room_center: np.ndarray
    """(R, 3) centres of the axis-aligned boxes whose union is the room's interior."""
    room_half: np.ndarray
    """(R, 3) half-sizes of the room boxes."""
    solid_center: np.ndarray
    """(K, 3) centres of solid boxes (furniture parts)."""
    solid_half: np.ndarray
    """(K, 3) half-sizes of the solid boxes (in each box's own frame)."""
    solid_yaw: np.ndarray
    """(K,) rotation of each solid box about world z, radians."""

    def __post_init__(self) -> None:
        for name in ("room_center", "room_half", "solid_center", "solid_half"):
            a = np.asarray(getattr(self, name), dtype=np.float64).reshape(-1, 3)
            object.__setattr__(self, name, a)
        object.__setattr__(self, "solid_yaw", np.asarray(self.solid_yaw, dtype=np.float64).reshape(-1))
        if len(self.room_center) == 0:
            raise ValueError("BoxRoomSDF needs at least one room box")
        if not len(self.solid_center) == len(self.solid_half) == len(self.solid_yaw):
            raise ValueError("solid_center, solid_half and solid_yaw must have the same length")

    def _room_outside(self, flat: Array) -> Array:
        """Signed distance to the room union (positive outside the room, i.e. inside walls)."""
        return box_sdf(flat, self.room_center, self.room_half, np.zeros(len(self.room_center))).min(axis=1)

    def __call__(self, points: Float[Array, "*B 3"]) -> Float[Array, "*B"]:
        points = np.asarray(points, dtype=np.float64)
        flat = points.reshape(-1, 3)
        d = -self._room_outside(flat)
        if len(self.solid_center):
            d = np.minimum(d, box_sdf(flat, self.solid_center, self.solid_half, self.solid_yaw).min(axis=1))
        return d.reshape(points.shape[:-1])

    def solid_aabb(self) -> tuple[Array, Array]:
        """(K, 3) lower and upper corners of every solid box's axis-aligned bounding box."""
        c, s = np.abs(np.cos(self.solid_yaw)), np.abs(np.sin(self.solid_yaw))
        hx = c * self.solid_half[:, 0] + s * self.solid_half[:, 1]
        hy = s * self.solid_half[:, 0] + c * self.solid_half[:, 1]
        ext = np.stack([hx, hy, self.solid_half[:, 2]], axis=1)
        return self.solid_center - ext, self.solid_center + ext

    def penetration(self, points: Float[Array, "*B 3"]) -> Float[Array, "*B"]:
        """Exact depth inside matter. Solid boxes are only tested against the points inside
        their bounding boxes, so the cost grows with the furniture near the body, not in the room."""
        points = np.asarray(points, dtype=np.float64)
        flat = points.reshape(-1, 3)
        depth = np.maximum(self._room_outside(flat), 0.0)
        if len(flat) and len(self.solid_center):
            lo, hi = self.solid_aabb()
            p_lo, p_hi = flat.min(axis=0), flat.max(axis=0)
            for k in np.nonzero(np.all((lo <= p_hi) & (hi >= p_lo), axis=1))[0]:
                near = np.all((flat >= lo[k]) & (flat <= hi[k]), axis=1)
                if near.any():
                    dk = box_sdf(
                        flat[near],
                        self.solid_center[k : k + 1],
                        self.solid_half[k : k + 1],
                        self.solid_yaw[k : k + 1],
                    )
                    depth[near] = np.maximum(depth[near], -dk[:, 0])
        return depth.reshape(points.shape[:-1])


class MeshSDF:
    """Signed distance to a (possibly open) triangle mesh from dense oriented surface samples.

    Args:
        vertices: (V, 3) mesh vertices, metres.
        faces: (F, 3) triangle indices; the front side (counter-clockwise winding) is free space.
        spacing: target distance between surface samples (m); also the error bound away from planes.
        seed: sampling seed (the samples, hence the distances, are deterministic).
    """

    def __init__(
        self, vertices: Float[Array, "V 3"], faces: Array, spacing: float = 0.015, seed: int = 0
    ) -> None:
        vertices = np.asarray(vertices, dtype=np.float64)
        faces = np.asarray(faces, dtype=np.int64)
        if len(faces) == 0:
            raise ValueError("MeshSDF needs at least one triangle")
        tri = vertices[faces]
        cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        area2 = np.linalg.norm(cross, axis=1)
        ok = area2 > 1e-12
        tri, cross, area2 = tri[ok], cross[ok], area2[ok]
        normals = cross / area2[:, None]
        area = area2 / 2
        rng = np.random.default_rng(seed)
        # Every triangle gets its centroid plus a number of uniform samples proportional to its area.
        counts = np.floor(area / spacing**2 + rng.random(len(area))).astype(np.int64)
        idx = np.repeat(np.arange(len(tri)), counts)
        r1, r2 = rng.random((2, len(idx)))
        flip = r1 + r2 > 1
        r1[flip], r2[flip] = 1 - r1[flip], 1 - r2[flip]
        t = tri[idx]
        samples = t[:, 0] + r1[:, None] * (t[:, 1] - t[:, 0]) + r2[:, None] * (t[:, 2] - t[:, 0])
        self.samples = np.concatenate([tri.mean(axis=1), samples])
        self.normals = np.concatenate([normals, normals[idx]])
        self.spacing = float(spacing)
        self.tree = KDTree(self.samples)
        # A coarse subset (one sample per coarse voxel) answers queries far from the surface:
        # nearest-neighbour search in the fine tree is slow for points far from dense samples.
        keys = np.floor(self.samples / self.coarse_spacing).astype(np.int64)
        _, first = np.unique(keys, axis=0, return_index=True)
        first.sort()
        self._coarse_idx = first
        self._coarse_tree = KDTree(self.samples[first])

    k: int = 8
    """Nearest samples whose signed plane offsets vote on the sign."""
    coarse_spacing: float = 0.1
    """Voxel size of the coarse sample subset, metres."""
    near_band: float = 0.5
    """Points whose coarse distance is below this get the fine (exact) answer, metres."""

    def _query(self, flat: Array, near_band: float) -> Array:
        dist, cidx = self._coarse_tree.query(flat, k=self.k, workers=-1)
        dist, idx = np.asarray(dist), self._coarse_idx[np.asarray(cidx)]
        h = np.full(len(flat), self.coarse_spacing * np.sqrt(3.0))
        near = dist[:, 0] < near_band
        if near.any():
            d_f, i_f = self.tree.query(
                flat[near], k=self.k, distance_upper_bound=near_band + 1e-6, workers=-1
            )
            d_f, i_f = np.asarray(d_f), np.asarray(i_f)
            # coarse samples are a subset of the fine ones, so the fine search finds the nearest one
            ok = np.isfinite(d_f[:, 0])
            sel = np.nonzero(near)[0][ok]
            i_f = np.where(np.isfinite(d_f[ok]), i_f[ok], i_f[ok][:, :1])
            dist[sel], idx[sel], h[sel] = d_f[ok], i_f, self.spacing
        # signed point-to-plane offsets from the k nearest samples; their sum decides the side
        # (near an edge or corner the samples of every face that meets there vote)
        offsets = np.einsum("ikj,ikj->ik", flat[:, None, :] - self.samples[idx], self.normals[idx])
        along = offsets[:, 0]
        side = offsets.sum(axis=1)
        magnitude = np.maximum(np.abs(along), dist[:, 0] - h)
        return np.where(side < 0, -magnitude, magnitude)

    def __call__(self, points: Float[Array, "*B 3"]) -> Float[Array, "*B"]:
        points = np.asarray(points, dtype=np.float64)
        return self._query(points.reshape(-1, 3), self.near_band).reshape(points.shape[:-1])

    def penetration(self, points: Float[Array, "*B 3"]) -> Float[Array, "*B"]:
        """Depth inside matter; exact (to the sample spacing) within 20 cm of the surface."""
        points = np.asarray(points, dtype=np.float64)
        d = self._query(points.reshape(-1, 3), 0.2)
        return np.maximum(-d, 0.0).reshape(points.shape[:-1])
