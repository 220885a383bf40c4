"""A body-motion video panel: the capsule body (:func:`egoego_lib.scene.body.capsule_segments`) on a
checkered floor, seen by a third-person camera that follows the pelvis, rendered headless (moderngl).

Made for ``egoego infer``'s side-by-side video, so it is built for speed on a CPU: one capsule template
(a UV sphere whose two halves are pushed apart along its axis, so any bone length is one vertex
transform), every frame's vertices computed at once in numpy, one draw call for the body and two for
the floor per frame (llvmpipe: 150 frames at 224 x 224 in about 0.7 s, meshes included).

The camera: fixed direction in the world (``azimuth_deg`` about +z from +x, ``elevation_deg`` above
the horizon), ``distance`` metres from a target that follows the pelvis's x, y (a moving average over
``follow_frames`` frames, so the walk does not shake the view) at ``target_height``.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from jaxtyping import Float, UInt8

from egoego_lib.conventions import NUM_JOINTS, assert_shape
from egoego_lib.render.camera import HeadCamera, look_at
from egoego_lib.render.gl import Renderer
from egoego_lib.scene.body import capsule_segments

Array = np.ndarray


@dataclass(frozen=True)
class BodyViewConfig:
    """How the body panel is drawn."""

    width: int = 224
    """Panel width, pixels."""
    height: int = 224
    """Panel height, pixels."""
    fov_y_deg: float = 45.0
    """Vertical field of view of the viewing camera, degrees."""
    distance: float = 3.6
    """Camera distance from the target, metres."""
    elevation_deg: float = 18.0
    """Camera elevation above the horizon, degrees."""
    azimuth_deg: float = -60.0
    """Camera direction from the target, degrees about +z from +x (-60: in front-left of a body facing -y,
    the ``gt_free`` heading)."""
    target_height: float = 0.85
    """Height of the point the camera looks at, metres."""
    follow_frames: int = 31
    """Moving-average window of the pelvis track the camera follows, frames."""
    tile: float = 0.5
    """Floor checker size, metres."""
    color: tuple[float, float, float] = (0.86, 0.24, 0.2)
    """Body colour (RGB in [0, 1])."""
    background: tuple[float, float, float] = (0.93, 0.95, 0.98)

    def __post_init__(self) -> None:
        if self.width < 8 or self.height < 8:
            raise ValueError(f"panel must be at least 8x8 pixels, got {self.width}x{self.height}")
        if self.distance <= 0 or self.follow_frames < 1 or self.tile <= 0:
            raise ValueError("distance and tile must be positive, follow_frames >= 1")


def capsule_template(rings: int = 8, sections: int = 12) -> tuple[Array, Array, Array]:
    """A unit sphere split at its equator: unit directions (V, 3), the side of each vertex (V,) (+1 upper
    half, -1 lower), and outward-wound faces (F, 3). A capsule of radius r from a to b is
    ``r * dirs + side * |b - a| / 2 * axis`` turned onto the bone; the faces between the two copies of the
    equator ring are the cylinder."""
    if rings % 2:
        raise ValueError(f"rings must be even (a ring on the equator), got {rings}")
    theta = np.linspace(0.0, np.pi, rings + 1)
    half = rings // 2
    rows = [*theta[: half + 1], *theta[half:]]  # the equator twice: upper copy, lower copy
    sides = [1.0] * (half + 1) + [-1.0] * (half + 1)
    phi = np.linspace(0.0, 2 * np.pi, sections, endpoint=False)
    dirs = np.array([[np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)] for t in rows for p in phi])
    side = np.repeat(sides, sections)
    faces = []
    for i in range(len(rows) - 1):
        for j in range(sections):
            a, b = i * sections + j, i * sections + (j + 1) % sections
            c, d = a + sections, b + sections
            faces += [(a, c, b), (b, c, d)]
    faces = np.array(faces, dtype=np.int32)
    # orient outwards: at the cylinder band (no degenerate triangles) the winding must follow the normal
    pos = dirs + side[:, None] * np.array([0.0, 0.0, 0.5])
    k = half * 2 * sections  # first face of the band between the equator copies
    n = np.cross(pos[faces[k, 1]] - pos[faces[k, 0]], pos[faces[k, 2]] - pos[faces[k, 0]])
    if n @ dirs[faces[k]].mean(0) < 0:
        faces = faces[:, ::-1].copy()
    return dirs, side, faces


def _frames_from_axes(axis: Float[Array, "*B 3"]) -> Float[Array, "*B 3 3"]:
    """Rotations whose third column is the unit ``axis`` (any roll)."""
    helper = np.where(np.abs(axis[..., :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    x = np.cross(helper, axis)
    x /= np.linalg.norm(x, axis=-1, keepdims=True)
    return np.stack([x, np.cross(axis, x), axis], axis=-1)


def body_meshes(
    joints: Float[Array, "T 22 3"], rotations: Float[Array, "T 22 3 3"], rings: int = 8, sections: int = 12
) -> tuple[Float[Array, "T V 3"], Float[Array, "T V 3"], Array]:
    """Every frame's capsule body as one mesh: positions and normals (T, V, 3), shared faces (F, 3)."""
    joints = np.asarray(joints, np.float64)
    rotations = np.asarray(rotations, np.float64)
    assert_shape("joints", joints, (None, NUM_JOINTS, 3))
    assert_shape("rotations", rotations, (joints.shape[0], NUM_JOINTS, 3, 3))
    ends, radii = capsule_segments(joints, rotations)  # (T, C, 2, 3), (C,)
    dirs, side, faces = capsule_template(rings, sections)
    a, b = ends[:, :, 0], ends[:, :, 1]
    d = b - a
    length = np.linalg.norm(d, axis=-1, keepdims=True)  # (T, C, 1)
    axis = np.where(length > 1e-9, d / np.maximum(length, 1e-9), [0.0, 0.0, 1.0])
    R = _frames_from_axes(axis)  # (T, C, 3, 3)
    local = radii[None, :, None, None] * dirs[None, None] + (side[:, None] * [0.0, 0.0, 1.0])[None, None] * (
        length[..., None] / 2
    )  # (T, C, V, 3)
    pos = np.einsum("tcij,tcvj->tcvi", R, local) + ((a + b) / 2)[:, :, None]
    nrm = np.einsum("tcij,vj->tcvi", R, dirs)
    C, V = ends.shape[1], len(dirs)
    all_faces = (faces[None] + (np.arange(C) * V)[:, None, None]).reshape(-1, 3)
    T = len(joints)
    return pos.reshape(T, C * V, 3), nrm.reshape(T, C * V, 3), all_faces


def follow_targets(pelvis: Float[Array, "T 3"], window: int, height: float) -> Float[Array, "T 3"]:
    """The camera target per frame: the pelvis x, y smoothed by a centred moving average, at ``height``."""
    T = len(pelvis)
    h = max(0, min(window, T) // 2)
    padded = np.concatenate(
        [np.repeat(pelvis[:1, :2], h, 0), pelvis[:, :2], np.repeat(pelvis[-1:, :2], h, 0)]
    )
    kernel = np.ones(2 * h + 1) / (2 * h + 1)
    xy = np.stack([np.convolve(padded[:, k], kernel, mode="valid") for k in range(2)], axis=1)
    return np.concatenate([xy, np.full((T, 1), height)], axis=1)


def _floor(
    lo: Array, hi: Array, tile: float
) -> tuple[tuple[Array, Array, Array], tuple[Array, Array, Array]]:
    """Two up-facing meshes (light and dark checkers) covering [lo, hi] in x, y at z = 0."""
    ix = np.arange(np.floor(lo[0] / tile), np.ceil(hi[0] / tile)).astype(int)
    iy = np.arange(np.floor(lo[1] / tile), np.ceil(hi[1] / tile)).astype(int)
    gx, gy = (g.ravel() for g in np.meshgrid(ix, iy, indexing="ij"))
    corners = np.array([(0, 0), (1, 0), (1, 1), (0, 1)], dtype=np.float64)
    meshes = []
    for parity in (0, 1):
        cells = np.stack([gx, gy], axis=1)[(gx + gy) % 2 == parity].astype(np.float64)
        xy = (cells[:, None] + corners[None]) * tile  # (n, 4, 2), counter-clockwise seen from above
        pos = np.concatenate([xy, np.zeros((*xy.shape[:2], 1))], axis=2).reshape(-1, 3)
        k = 4 * np.arange(len(cells))[:, None]
        faces = (
            np.concatenate([k + np.array([0, 1, 2]), k + np.array([0, 2, 3])], axis=1)
            .reshape(-1, 3)
            .astype(np.int32)
        )
        meshes.append((pos, np.tile([0.0, 0.0, 1.0], (len(pos), 1)), faces))
    return meshes[0], meshes[1]


def render_body_frames(
    joints: Float[Array, "T 22 3"], rotations: Float[Array, "T 22 3 3"], config: BodyViewConfig | None = None
) -> Iterator[UInt8[Array, "H W 3"]]:
    """Yield one (height, width, 3) uint8 RGB frame per motion frame (see the module docstring)."""
    c = config or BodyViewConfig()
    joints = np.asarray(joints, np.float64)
    rotations = np.asarray(rotations)
    targets = follow_targets(joints[:, 0], c.follow_frames, c.target_height)
    el, az = np.radians(c.elevation_deg), np.radians(c.azimuth_deg)
    offset = c.distance * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    reach = c.distance * 2.5  # floor: as far as the camera can see across the path
    lo, hi = joints[:, 0, :2].min(0) - reach, joints[:, 0, :2].max(0) + reach
    light, dark = _floor(lo, hi, c.tile)
    camera = HeadCamera(c.width, c.height, c.fov_y_deg, near=0.05, far=100.0)
    with Renderer(camera, tiles=1) as r:
        r.background = c.background
        block = 128  # meshes of a block of frames at a time: a 4-minute body would be 0.7 GB of vertices
        for a in range(0, len(joints), block):
            positions, normals, faces = body_meshes(joints[a : a + block], rotations[a : a + block])
            for k in range(len(positions)):
                t = a + k
                mvp = r.mvp(look_at(targets[t] + offset, targets[t]))
                r.begin()
                for (p, n, f), shade in ((light, (0.82, 0.82, 0.8)), (dark, (0.62, 0.63, 0.62))):
                    if len(f):
                        r.draw_mesh(p, n, f, shade, mvp)
                r.draw_mesh(positions[k], normals[k], faces, c.color, mvp)
                rgb, _ = r.read(1)
                yield np.ascontiguousarray(rgb[0])


__all__ = ["BodyViewConfig", "body_meshes", "capsule_template", "follow_targets", "render_body_frames"]
