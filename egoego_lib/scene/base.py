"""The scene container every stage uses: renderable mesh, signed distance, walkable floor, bounds.

World frame as in :mod:`egoego_lib.conventions`: z up, floor at z = 0, metres. A scene from a file
is moved there on load (its floor height becomes 0).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from jaxtyping import Float

from egoego_lib.conventions import assert_shape
from egoego_lib.scene.sdf import SignedDistance

Array = np.ndarray


class SceneError(ValueError):
    """A scene (or the file it came from) cannot be used; the message names the file and the fix."""


@dataclass(frozen=True, eq=False)
class SceneMesh:
    """Indexed triangles with per-vertex attributes and one texture atlas.

    The fragment colour is ``texture(atlas, uv).rgb * color.rgb``, blended towards a solid 3D noise
    (evaluated at the world position) by ``color.a``: 0 for textured surfaces, 1 for untextured
    file geometry that would otherwise be a flat colour with nothing for feature trackers.
    """

    positions: np.ndarray
    """(V, 3) float32 world positions."""
    normals: np.ndarray
    """(V, 3) float32 unit normals (the front side faces free space)."""
    uvs: np.ndarray
    """(V, 2) float32 atlas coordinates (v indexes atlas rows, row 0 first)."""
    colors: np.ndarray
    """(V, 4) float32: rgb multiplier and solid-noise weight."""
    faces: np.ndarray
    """(F, 3) int32 counter-clockwise (seen from the front) triangles."""
    atlas: np.ndarray
    """(S, S, 3) uint8 texture atlas."""
    double_sided: bool = False
    """Draw back faces too (file scenes: scans do not have a reliable winding)."""

    def __post_init__(self) -> None:
        for name, dtype in (("positions", np.float32), ("normals", np.float32), ("uvs", np.float32)):
            object.__setattr__(self, name, np.ascontiguousarray(getattr(self, name), dtype=dtype))
        object.__setattr__(self, "colors", np.ascontiguousarray(self.colors, dtype=np.float32))
        object.__setattr__(self, "faces", np.ascontiguousarray(self.faces, dtype=np.int32))
        object.__setattr__(self, "atlas", np.ascontiguousarray(self.atlas, dtype=np.uint8))
        v = len(self.positions)
        assert_shape("positions", self.positions, (v, 3))
        assert_shape("normals", self.normals, (v, 3))
        assert_shape("uvs", self.uvs, (v, 2))
        assert_shape("colors", self.colors, (v, 4))
        assert_shape("faces", self.faces, (None, 3))
        assert_shape("atlas", self.atlas, (None, None, 3))
        if len(self.faces) and (self.faces.min() < 0 or self.faces.max() >= v):
            raise ValueError("faces index vertices that do not exist")

    @property
    def num_triangles(self) -> int:
        return len(self.faces)

    def vertex_data(self) -> Float[Array, "V 12"]:
        """Interleaved ``position, normal, uv, colour`` rows (the renderer's vertex format)."""
        return np.concatenate([self.positions, self.normals, self.uvs, self.colors], axis=1)

    @staticmethod
    def concatenate(meshes: list[SceneMesh], atlas: np.ndarray, double_sided: bool = False) -> SceneMesh:
        """Join meshes that already index the same ``atlas``."""
        offsets = np.cumsum([0] + [len(m.positions) for m in meshes[:-1]])
        return SceneMesh(
            positions=np.concatenate([m.positions for m in meshes]),
            normals=np.concatenate([m.normals for m in meshes]),
            uvs=np.concatenate([m.uvs for m in meshes]),
            colors=np.concatenate([m.colors for m in meshes]),
            faces=np.concatenate([m.faces + o for m, o in zip(meshes, offsets, strict=True)]),
            atlas=atlas,
            double_sided=double_sided,
        )


@dataclass(frozen=True, eq=False)
class FloorGrid:
    """The walkable floor as a 2D occupancy grid on z = 0 (cell [row, col] covers y, x)."""

    origin: np.ndarray
    """(2,) world xy of the lower-left corner of cell [0, 0]."""
    cell: float
    """Cell size, metres."""
    walkable: np.ndarray
    """(rows, cols) bool: where a sequence may start (floor, away from walls and furniture)."""
    support: np.ndarray
    """(rows, cols) bool: where there is floor at all (a walk must stay above it)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "origin", np.asarray(self.origin, dtype=np.float64).reshape(2))
        object.__setattr__(self, "walkable", np.asarray(self.walkable, dtype=bool))
        object.__setattr__(self, "support", np.asarray(self.support, dtype=bool))
        if self.walkable.ndim != 2 or self.walkable.shape != self.support.shape:
            raise ValueError(
                f"walkable and support must be 2D of one shape, got {self.walkable.shape}, {self.support.shape}"
            )
        if np.any(self.walkable & ~self.support):
            raise ValueError("walkable cells must have floor support")

    @property
    def area(self) -> float:
        """Walkable area, m^2."""
        return float(self.walkable.sum() * self.cell**2)

    def cell_centers(self) -> Float[Array, "M 2"]:
        """World xy of every walkable cell's centre."""
        rows, cols = np.nonzero(self.walkable)
        return self.origin + (np.stack([cols, rows], axis=1) + 0.5) * self.cell

    def _lookup(self, grid: Array, xy: Float[Array, "*B 2"]) -> Array:
        xy = np.asarray(xy, dtype=np.float64)
        ij = np.floor((xy - self.origin) / self.cell).astype(np.int64)
        col, row = ij[..., 0], ij[..., 1]
        rows, cols = grid.shape
        ok = (row >= 0) & (row < rows) & (col >= 0) & (col < cols)
        out = np.zeros(xy.shape[:-1], dtype=bool)
        out[ok] = grid[row[ok], col[ok]]
        return out

    def contains(self, xy: Float[Array, "*B 2"]) -> Array:
        """(*B,) bool: is each xy in a walkable cell (False outside the grid)."""
        return self._lookup(self.walkable, xy)

    def on_floor(self, xy: Float[Array, "*B 2"]) -> Array:
        """(*B,) bool: is there floor under each xy (False outside the grid)."""
        return self._lookup(self.support, xy)

    def sample(self, rng: np.random.Generator, n: int = 1) -> Float[Array, "n 2"]:
        """``n`` points uniformly distributed over the walkable area."""
        centers = self.cell_centers()
        if len(centers) == 0:
            raise SceneError("the scene has no walkable floor")
        pick = rng.integers(0, len(centers), n)
        return centers[pick] + (rng.random((n, 2)) - 0.5) * self.cell


@dataclass(frozen=True, eq=False)
class Scene:
    """A scene in the world frame (z up, floor at z = 0)."""

    scene_id: str
    mesh: SceneMesh
    sdf: SignedDistance
    floor: FloorGrid
    bounds: np.ndarray
    """(2, 3) min and max corner of the scene, metres."""
    kind: Literal["procedural", "file"]
    source: str
    """``"procedural"`` or the path of the file the scene came from."""
    seed: int | None = None
    description: dict[str, Any] = field(default_factory=dict)
    """JSON-able facts about the scene (room shape, furniture, floor rule, ...)."""

    def __post_init__(self) -> None:
        b = np.asarray(self.bounds, dtype=np.float64)
        assert_shape("bounds", b, (2, 3))
        object.__setattr__(self, "bounds", b)

    def inside_bounds(self, points: Float[Array, "*B 3"]) -> Array:
        p = np.asarray(points)
        return np.all((p >= self.bounds[0]) & (p <= self.bounds[1]), axis=-1)

    def summary(self) -> dict[str, Any]:
        """What scene.json records about the scene."""
        return {
            "scene_id": self.scene_id,
            "kind": self.kind,
            "source": self.source,
            "seed": self.seed,
            "bounds": self.bounds.tolist(),
            "walkable_area_m2": round(self.floor.area, 3),
            "triangles": self.mesh.num_triangles,
            **self.description,
        }
