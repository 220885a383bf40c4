"""Procedural indoor scenes from a seed: rooms of varied size and shape, furniture, unique textures.

A room's footprint is a union of axis-aligned rectangles (``rectangle``, ``l_shape``, ``u_shape``, or a
``suite``: two or three rooms in a row joined by corridors, for walks longer than one room) extruded to a
random height; walls, floor and ceiling are quads facing inward. Furniture is made of
boxes (tables, chairs, shelves, sofas, cabinets, crates), each rotated about z; wall-bound pieces
stand with their back to a wall. Every visible face gets its own cell of a texture atlas (see
:mod:`egoego_lib.scene.texture`). The signed distance is analytic (:class:`BoxRoomSDF`) and the
walkable floor is the footprint minus a wall margin minus the furniture footprints grown by a
furniture margin, on a grid.

Everything is a pure function of the seed and the config.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from egoego_lib.scene.base import FloorGrid, Scene, SceneMesh
from egoego_lib.scene.sdf import BoxRoomSDF
from egoego_lib.scene.texture import Material, Textures, build_atlas, check_textures

RoomShape = Literal["rectangle", "l_shape", "u_shape", "suite"]
FurnitureKind = Literal["table", "chair", "shelf", "sofa", "cabinet", "crate"]
_WALL_BOUND: tuple[FurnitureKind, ...] = ("shelf", "sofa", "cabinet")
_MATERIAL: dict[FurnitureKind, tuple[Material, ...]] = {
    "table": ("wood", "painted"),
    "chair": ("wood", "painted"),
    "shelf": ("wood", "painted"),
    "sofa": ("fabric",),
    "cabinet": ("painted", "wood"),
    "crate": ("wood", "painted", "fabric"),
}


@dataclass(frozen=True)
class ProceduralSceneConfig:
    """How procedural rooms are drawn."""

    shapes: tuple[RoomShape, ...] = ("rectangle", "l_shape", "u_shape")
    """Room footprint shapes to choose from (uniformly). ``suite`` (not among the defaults, which ARES-tiny
    was made with): 2-3 rooms of ``size_range`` x (0.55-0.9) joined by 1-3 m corridors 1.3-2 m wide, kept
    free of furniture; up to about 30 m long."""
    size_range: tuple[float, float] = (4.5, 9.0)
    """Side lengths of the footprint's bounding rectangle, metres."""
    height_range: tuple[float, float] = (2.5, 3.1)
    """Ceiling height, metres."""
    furniture_per_10m2: tuple[float, float] = (1.5, 3.0)
    """Furniture pieces per 10 m^2 of floor (uniform in this range)."""
    furniture_kinds: tuple[FurnitureKind, ...] = ("table", "chair", "shelf", "sofa", "cabinet", "crate")
    wall_margin: float = 0.3
    """Walkable cells keep this far from walls (m): about a body's half-width."""
    furniture_margin: float = 0.25
    """Walkable cells keep this far from furniture footprints (m)."""
    grid_cell: float = 0.05
    """Walkable-grid cell size, metres."""
    atlas_size: int = 2048
    """Texture atlas side, texels (one atlas per scene)."""
    texels_per_metre: float = 256.0
    """Requested texel density (lowered automatically until every surface fits the atlas)."""
    plain_walls: float = 0.8
    """Share of walls and ceilings painted plain (one colour, a few posters), as most real rooms are; the rest
    keeps its noise texture. 0: every surface textured, trackable everywhere (ARES-tiny before issue 19: on
    it pycolmap lost no frame; with 0.8 a walk that ends facing a plain wall loses a fifth of its frames)."""
    textures: Textures = "noise"
    """``noise`` (random value noise and shapes) or ``photos`` (walls, floors and fabric from real photographs
    that ship with scikit-image, framed pictures on the walls; :mod:`egoego_lib.scene.texture`). The room's
    geometry is the same for both (textures are drawn last from the seed)."""

    def __post_init__(self) -> None:
        check_textures(self.textures)


@dataclass
class _Part:
    """One box of a furniture piece, in the world."""

    center: np.ndarray
    half: np.ndarray
    yaw: float
    material: Material
    obj: int


@dataclass
class _Builder:
    """Collects textured quads; each quad is one atlas cell."""

    corners: list[np.ndarray] = field(default_factory=list)  # (4, 3) counter-clockwise from the front
    normals: list[np.ndarray] = field(default_factory=list)
    extents: list[tuple[float, float]] = field(default_factory=list)
    materials: list[Material] = field(default_factory=list)

    def quad(
        self, p0: np.ndarray, du: np.ndarray, dv: np.ndarray, normal: np.ndarray, material: Material
    ) -> None:
        if np.dot(np.cross(du, dv), normal) < 0:
            du, dv = dv, du
        self.corners.append(np.stack([p0, p0 + du, p0 + du + dv, p0 + dv]))
        self.normals.append(normal / np.linalg.norm(normal))
        self.extents.append((float(np.linalg.norm(du)), float(np.linalg.norm(dv))))
        self.materials.append(material)

    def box(self, part: _Part, skip_bottom: bool) -> None:
        c, s = np.cos(part.yaw), np.sin(part.yaw)
        axes = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]) * part.half[:, None]  # rows: half-axes
        for k in range(3):
            for sign in (1.0, -1.0):
                if k == 2 and sign < 0 and skip_bottom:
                    continue
                a, b = [i for i in range(3) if i != k]
                p0 = part.center + sign * axes[k] - axes[a] - axes[b]
                self.quad(p0, 2 * axes[a], 2 * axes[b], sign * axes[k], part.material)

    def drop_hidden(self, sdf: BoxRoomSDF) -> int:
        """Remove quads whose front side is inside matter everywhere (faces buried in other parts)."""
        st = np.array([[0.5, 0.5], [0.05, 0.05], [0.95, 0.05], [0.95, 0.95], [0.05, 0.95]])
        keep = []
        for c, n in zip(self.corners, self.normals, strict=True):
            pts = c[0] + st[:, :1] * (c[1] - c[0]) + st[:, 1:] * (c[3] - c[0]) + 0.005 * n
            keep.append(bool(np.any(sdf(pts) > 0)))
        for name in ("corners", "normals", "extents", "materials"):
            setattr(self, name, [x for x, k in zip(getattr(self, name), keep, strict=True) if k])
        return len(keep) - sum(keep)

    def mesh(self, rng: np.random.Generator, config: ProceduralSceneConfig) -> tuple[SceneMesh, float]:
        """The textured mesh and the texel density that fitted the atlas."""
        atlas = build_atlas(
            rng,
            np.array(self.extents),
            self.materials,
            atlas_size=config.atlas_size,
            texels_per_metre=config.texels_per_metre,
            plain_walls=config.plain_walls,
            textures=config.textures,
        )
        n = len(self.corners)
        positions = np.concatenate(self.corners)
        normals = np.repeat(np.stack(self.normals), 4, axis=0)
        st = np.tile(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]), (n, 1))
        cells = [cell for cell in atlas.cells for _ in range(4)]
        uvs = np.stack([cell.uv(s, t, atlas.size) for cell, (s, t) in zip(cells, st, strict=True)])
        base = np.arange(n)[:, None] * 4
        faces = np.concatenate([base + np.array([0, 1, 2]), base + np.array([0, 2, 3])])
        mesh = SceneMesh(
            positions=positions,
            normals=normals,
            uvs=uvs,
            colors=np.tile([1.0, 1.0, 1.0, 0.0], (len(positions), 1)),
            faces=faces,
            atlas=atlas.image,
        )
        return mesh, atlas.texels_per_metre


def _suite(
    rng: np.random.Generator, w: float, d: float
) -> tuple[list[list[float]], list[list[float]], float]:
    """(rooms, corridors, total length): 2-3 rooms in a row along x, neighbours overlapping by at least 2 m
    in y, each pair joined by a corridor inside that overlap."""
    n = int(rng.integers(2, 4))
    rooms: list[list[float]] = []
    for _ in range(n):
        rw, rd = w * rng.uniform(0.55, 0.9), d * rng.uniform(0.6, 1.0)
        y0 = rng.uniform(0.0, d - rd)
        if rooms:  # overlap the previous room by >= 2 m so that a corridor fits
            p0, p1 = rooms[-1][1], rooms[-1][3]
            y0 = float(np.clip(y0, p0 + 2.0 - rd, p1 - 2.0))
            y0 = float(np.clip(y0, 0.0, d - rd))
        rooms.append([0.0, y0, rw, y0 + rd])
    corridors: list[list[float]] = []
    x = 0.0
    for k, room in enumerate(rooms):
        rw = room[2]
        room[0], room[2] = x, x + rw
        x += rw
        if k == n - 1:
            break
        length = rng.uniform(1.0, 3.0)
        lo = max(room[1], rooms[k + 1][1]) + 0.3
        hi = min(room[3], rooms[k + 1][3]) - 0.3
        width = min(rng.uniform(1.3, 2.0), hi - lo)
        c = rng.uniform(lo + width / 2, hi - width / 2)
        corridors.append([x, c - width / 2, x + length, c + width / 2])
        x += length
    return rooms, corridors, x


def _footprint(
    rng: np.random.Generator, shape: RoomShape, config: ProceduralSceneConfig
) -> tuple[np.ndarray, np.ndarray]:
    """((R, 4) rectangles ``x0, y0, x1, y1`` whose union is the floor, inside [0, W] x [0, D]; (C, 4) the
    corridors among them, to keep free of furniture)."""
    w, d = rng.uniform(*config.size_range, 2)
    corridors: list[list[float]] = []
    if shape == "suite":
        rooms, corridors, w = _suite(rng, w, d)
        rects = rooms + corridors
    elif shape == "rectangle":
        rects = [[0, 0, w, d]]
    elif shape == "l_shape":
        a, b = w * rng.uniform(0.35, 0.6), d * rng.uniform(0.35, 0.6)
        rects = [[0, 0, w, d - b], [0, d - b, w - a, d]]
    else:  # u_shape: two arms joined by a base, the notch between the arms is missing
        base = d * rng.uniform(0.4, 0.6)
        arm = w * rng.uniform(0.3, 0.4)
        rects = [[0, 0, w, base], [0, base, arm, d], [w - arm, base, w, d]]
    both = np.array(rects + corridors, dtype=np.float64).reshape(-1, 4)  # the corridors move with the floor
    # random mirror / quarter turn so the notch is anywhere
    if rng.random() < 0.5:
        both[:, [0, 2]] = w - both[:, [2, 0]]
    if rng.random() < 0.5:
        both[:, [1, 3]] = d - both[:, [3, 1]]
    if rng.random() < 0.5:
        both = both[:, [1, 0, 3, 2]]
    return both[: len(rects)], both[len(rects) :]


def _rect_sdf2(xy: np.ndarray, rects: np.ndarray) -> np.ndarray:
    """Signed 2D distance of (N, 2) points to the union of rectangles (negative inside)."""
    c = (rects[:, :2] + rects[:, 2:]) / 2
    h = (rects[:, 2:] - rects[:, :2]) / 2
    q = np.abs(xy[:, None, :] - c[None]) - h[None]
    d = np.linalg.norm(np.maximum(q, 0.0), axis=-1) + np.minimum(q.max(-1), 0.0)
    return d.min(axis=1)


def _segments_sdf2(
    xy: np.ndarray, rects: np.ndarray, walls: list[tuple[np.ndarray, np.ndarray, np.ndarray]]
) -> np.ndarray:
    """Exact signed 2D distance to the union's boundary walls (negative inside). :func:`_rect_sdf2`'s
    minimum over rectangles is exact outside but, inside, only a lower bound near the seams between
    rectangles (where no wall is)."""
    d = np.full(len(xy), np.inf)
    for a, b, _ in walls:
        ab = b - a
        t = np.clip(((xy - a) @ ab) / max(float(ab @ ab), 1e-12), 0.0, 1.0)
        d = np.minimum(d, np.linalg.norm(xy - (a + t[:, None] * ab), axis=1))
    return np.where(_rect_sdf2(xy, rects) < 0, -d, d)


def _oriented_sdf2(xy: np.ndarray, center: np.ndarray, half: np.ndarray, yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    rel = xy - center
    local = np.stack([c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1]], axis=1)
    q = np.abs(local) - half
    return np.linalg.norm(np.maximum(q, 0.0), axis=-1) + np.minimum(q.max(-1), 0.0)


def _walls(rects: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Boundary segments of the union: (start xy, end xy, inward normal xy), merged along lines."""
    xs, ys = np.unique(rects[:, [0, 2]]), np.unique(rects[:, [1, 3]])
    cx, cy = (xs[:-1] + xs[1:]) / 2, (ys[:-1] + ys[1:]) / 2
    gx, gy = np.meshgrid(cx, cy, indexing="ij")
    inside = (_rect_sdf2(np.stack([gx.ravel(), gy.ravel()], 1), rects) < 0).reshape(len(cx), len(cy))
    pad = np.zeros((len(cx) + 2, len(cy) + 2), bool)
    pad[1:-1, 1:-1] = inside
    segments = []
    # vertical lines x = xs[i]: between cell columns i-1 and i
    for i, x in enumerate(xs):
        for sign in (1.0, -1.0):  # +1: the inside is at +x
            run = None
            for j in range(len(cy)):
                left, right = pad[i, j + 1], pad[i + 1, j + 1]
                wall = (right and not left) if sign > 0 else (left and not right)
                if wall and run is None:
                    run = ys[j]
                if (not wall or j == len(cy) - 1) and run is not None:
                    end = ys[j + 1] if wall else ys[j]
                    segments.append((np.array([x, run]), np.array([x, end]), np.array([sign, 0.0])))
                    run = None
    for j, y in enumerate(ys):
        for sign in (1.0, -1.0):
            run = None
            for i in range(len(cx)):
                below, above = pad[i + 1, j], pad[i + 1, j + 1]
                wall = (above and not below) if sign > 0 else (below and not above)
                if wall and run is None:
                    run = xs[i]
                if (not wall or i == len(cx) - 1) and run is not None:
                    end = xs[i + 1] if wall else xs[i]
                    segments.append((np.array([run, y]), np.array([end, y]), np.array([0.0, sign])))
                    run = None
    return segments


def _floor_cells(rects: np.ndarray) -> list[np.ndarray]:
    """Non-overlapping rectangles covering the union (the grid cells of all rectangle edges)."""
    xs, ys = np.unique(rects[:, [0, 2]]), np.unique(rects[:, [1, 3]])
    out = []
    for i in range(len(xs) - 1):
        for j in range(len(ys) - 1):
            c = np.array([[(xs[i] + xs[i + 1]) / 2, (ys[j] + ys[j + 1]) / 2]])
            if _rect_sdf2(c, rects)[0] < 0:
                out.append(np.array([xs[i], ys[j], xs[i + 1], ys[j + 1]]))
    return out


def _furniture_parts(rng: np.random.Generator, kind: FurnitureKind) -> tuple[np.ndarray, list[np.ndarray]]:
    """Footprint half-size (2,) and boxes ``[cx, cy, cz, hx, hy, hz]`` in the piece's frame.

    The frame's origin is the footprint centre on the floor; the back of wall-bound pieces is +y.
    """
    boxes: list[list[float]] = []
    if kind == "table":
        w, d, h = rng.uniform(0.8, 1.8), rng.uniform(0.6, 1.0), rng.uniform(0.7, 0.78)
        boxes.append([0, 0, h - 0.02, w / 2, d / 2, 0.02])
        for sx in (-1, 1):
            for sy in (-1, 1):
                boxes.append(
                    [sx * (w / 2 - 0.06), sy * (d / 2 - 0.06), (h - 0.04) / 2, 0.025, 0.025, (h - 0.04) / 2]
                )
    elif kind == "chair":
        w = rng.uniform(0.4, 0.5)
        seat = rng.uniform(0.42, 0.48)
        boxes.append([0, 0, seat - 0.02, w / 2, w / 2, 0.02])
        boxes.append([0, w / 2 - 0.02, seat + 0.22, w / 2, 0.02, 0.22])
        for sx in (-1, 1):
            for sy in (-1, 1):
                boxes.append(
                    [
                        sx * (w / 2 - 0.03),
                        sy * (w / 2 - 0.03),
                        (seat - 0.04) / 2,
                        0.02,
                        0.02,
                        (seat - 0.04) / 2,
                    ]
                )
        d = w
    elif kind == "shelf":
        w, d, h = rng.uniform(0.6, 1.6), rng.uniform(0.28, 0.45), rng.uniform(1.2, 2.1)
        t = 0.02
        boxes.append([0, d / 2 - t / 2, h / 2, w / 2, t / 2, h / 2])  # back
        for sx in (-1, 1):
            boxes.append([sx * (w / 2 - t / 2), 0, h / 2, t / 2, d / 2, h / 2])
        n_boards = int(rng.integers(3, 6))
        for z in np.linspace(t / 2, h - t / 2, n_boards):
            boxes.append([0, -t / 2, z, w / 2 - t, d / 2 - t / 2, t / 2])  # between the sides, up to the back
    elif kind == "sofa":
        w, d = rng.uniform(1.4, 2.4), rng.uniform(0.8, 1.0)
        boxes.append([0, -0.1, 0.21, w / 2 - 0.18, d / 2 - 0.1, 0.21])  # seat
        boxes.append([0, d / 2 - 0.1, 0.42, w / 2, 0.1, 0.42])  # back
        for sx in (-1, 1):
            boxes.append([sx * (w / 2 - 0.09), -0.1, 0.31, 0.09, d / 2 - 0.1, 0.31])
    elif kind == "cabinet":
        w, d, h = rng.uniform(0.5, 1.4), rng.uniform(0.4, 0.6), rng.uniform(0.5, 1.1)
        boxes.append([0, 0, h / 2, w / 2, d / 2, h / 2])
    else:  # crate, sometimes a second one on top
        w, d, h = rng.uniform(0.3, 0.8), rng.uniform(0.3, 0.8), rng.uniform(0.25, 0.8)
        boxes.append([0, 0, h / 2, w / 2, d / 2, h / 2])
        if rng.random() < 0.4:
            w2, d2, h2 = w * rng.uniform(0.5, 0.9), d * rng.uniform(0.5, 0.9), rng.uniform(0.2, 0.5)
            boxes.append(
                [rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05), h + h2 / 2, w2 / 2, d2 / 2, h2 / 2]
            )
    return np.array([w / 2, d / 2]), [np.array(b, dtype=np.float64) for b in boxes]


def make_procedural_scene(
    seed: int, config: ProceduralSceneConfig | None = None, scene_id: str | None = None
) -> Scene:
    """A random furnished room; the same seed and config give the same scene, texel for texel."""
    config = config or ProceduralSceneConfig()
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x5CE7E]))
    shape: RoomShape = config.shapes[int(rng.integers(0, len(config.shapes)))]
    rects, corridors = _footprint(rng, shape, config)
    height = float(rng.uniform(*config.height_range))
    walls = _walls(rects)
    floor_cells = _floor_cells(rects)

    # --- furniture, by rejection sampling on an occupancy grid -------------------------------
    lo, hi = rects[:, :2].min(0), rects[:, 2:].max(0)
    cell = config.grid_cell
    ncols, nrows = int(np.ceil((hi[0] - lo[0]) / cell)), int(np.ceil((hi[1] - lo[1]) / cell))
    gx, gy = np.meshgrid(lo[0] + (np.arange(ncols) + 0.5) * cell, lo[1] + (np.arange(nrows) + 0.5) * cell)
    grid_xy = np.stack([gx.ravel(), gy.ravel()], 1)
    # The default shapes keep the rectangles' lower bound inside (a band of wall_margin along an L or U
    # room's internal seam where no sequence starts), so that ARES-tiny's rooms stay as they were made; a
    # suite's corridors meet its rooms at such seams, so it needs the exact distance to be walked through.
    room_d = _segments_sdf2(grid_xy, rects, walls) if shape == "suite" else _rect_sdf2(grid_xy, rects)
    corridor = _rect_sdf2(grid_xy, corridors) < 0 if len(corridors) else np.zeros(len(grid_xy), bool)
    floor_area = float((room_d < 0).sum() * cell**2)
    n_target = round(rng.uniform(*config.furniture_per_10m2) * floor_area / 10.0)
    occupied = np.zeros(len(grid_xy), bool)
    parts: list[_Part] = []
    pieces: list[dict] = []
    footprints: list[tuple[np.ndarray, np.ndarray, float]] = []
    for _ in range(n_target * 20):
        if len(pieces) >= n_target:
            break
        kind: FurnitureKind = config.furniture_kinds[int(rng.integers(0, len(config.furniture_kinds)))]
        half2, boxes = _furniture_parts(rng, kind)
        if kind in _WALL_BOUND:
            a, b, n = walls[int(rng.integers(0, len(walls)))]
            length = float(np.linalg.norm(b - a))
            if length < 2 * half2[0] + 0.1:
                continue
            along = (b - a) / length
            pos = a + along * rng.uniform(half2[0] + 0.02, length - half2[0] - 0.02) + n * (half2[1] + 0.01)
            yaw = float(np.arctan2(-n[1], -n[0]) - np.pi / 2)  # local +y (back) points away from the room
        else:
            pos = lo + rng.random(2) * (hi - lo)
            yaw = float(rng.uniform(-np.pi, np.pi))
        foot = _oriented_sdf2(grid_xy, pos, half2, yaw)
        if (_rect_sdf2(pos[None], rects)[0] > -0.1) or np.any(foot[room_d >= -0.005] < 0):
            continue  # outside, or crossing a wall
        if np.any((occupied | corridor) & (foot < 0.35)):
            continue  # too close to another piece or in a corridor: leave room to walk
        occupied |= foot < 0
        material: Material = _MATERIAL[kind][int(rng.integers(0, len(_MATERIAL[kind])))]
        c, s = np.cos(yaw), np.sin(yaw)
        R2 = np.array([[c, -s], [s, c]])
        for bx in boxes:
            center = np.concatenate([pos + R2 @ bx[:2], bx[2:3]])
            parts.append(_Part(center, bx[3:].copy(), yaw, material, len(pieces)))
        footprints.append((pos, half2, yaw))
        pieces.append(
            {
                "kind": kind,
                "xy": pos.round(3).tolist(),
                "yaw": round(yaw, 4),
                "half_xy": half2.round(3).tolist(),
            }
        )

    # --- walkable floor ----------------------------------------------------------------------
    walkable = room_d < -config.wall_margin
    for pos, half2, yaw in footprints:
        walkable &= _oriented_sdf2(grid_xy, pos, half2, yaw) > config.furniture_margin
    floor = FloorGrid(
        origin=lo,
        cell=cell,
        walkable=walkable.reshape(nrows, ncols),
        support=(room_d < 0).reshape(nrows, ncols),
    )

    room_center = np.concatenate([(rects[:, :2] + rects[:, 2:]) / 2, np.full((len(rects), 1), height / 2)], 1)
    room_half = np.concatenate([(rects[:, 2:] - rects[:, :2]) / 2, np.full((len(rects), 1), height / 2)], 1)
    sdf = BoxRoomSDF(
        room_center=room_center,
        room_half=room_half,
        solid_center=np.array([p.center for p in parts]).reshape(-1, 3),
        solid_half=np.array([p.half for p in parts]).reshape(-1, 3),
        solid_yaw=np.array([p.yaw for p in parts]),
    )

    # --- mesh --------------------------------------------------------------------------------
    builder = _Builder()
    for x0, y0, x1, y1 in floor_cells:
        builder.quad(
            np.array([x0, y0, 0.0]),
            np.array([x1 - x0, 0, 0]),
            np.array([0, y1 - y0, 0]),
            np.array([0, 0, 1.0]),
            "floor",
        )
        builder.quad(
            np.array([x0, y0, height]),
            np.array([x1 - x0, 0, 0]),
            np.array([0, y1 - y0, 0]),
            np.array([0, 0, -1.0]),
            "ceiling",
        )
    for a, b, n in walls:
        builder.quad(
            np.array([a[0], a[1], 0.0]),
            np.append(b - a, 0.0),
            np.array([0, 0, height]),
            np.append(n, 0.0),
            "wall",
        )
    for part in parts:
        builder.box(part, skip_bottom=part.center[2] - part.half[2] < 1e-3)
    hidden = builder.drop_hidden(sdf)
    mesh, texels_per_metre = builder.mesh(rng, config)

    return Scene(
        scene_id=scene_id or f"proc-{int(seed)}",
        mesh=mesh,
        sdf=sdf,
        floor=floor,
        bounds=np.array([[lo[0], lo[1], 0.0], [hi[0], hi[1], height]]),
        kind="procedural",
        source="procedural",
        seed=int(seed),
        description={
            "shape": shape,
            "height": round(height, 3),
            "footprint_rects": rects.round(3).tolist(),
            "floor_area_m2": round(floor_area, 3),
            "furniture": pieces,
            "surfaces": len(builder.corners),
            "hidden_surfaces_dropped": hidden,
            "texels_per_metre": round(texels_per_metre, 1),
        },
    )
