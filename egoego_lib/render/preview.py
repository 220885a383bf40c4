"""Third-person preview for figures: the scene cut away, the body as capsules, the camera frustum and path.

The room is seen from above and outside. Procedural rooms face inward, so back-face culling
removes the ceiling and the near walls by itself; file scenes (drawn double-sided) are cut at
``clip_z`` instead. Bodies are drawn as their capsules (:func:`egoego_lib.scene.body.capsule_segments`)
at a few frames; the head camera's path and frustums are drawn over the image.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
from jaxtyping import Float

from egoego_lib.geometry.transforms import apply_transform, invert_transform
from egoego_lib.motion.clip import MotionClip
from egoego_lib.render.camera import HeadCamera, camera_poses, look_at
from egoego_lib.render.gl import Renderer
from egoego_lib.scene.base import Scene
from egoego_lib.scene.body import capsule_segments

Array = np.ndarray

_BODY_COLORS = ((0.95, 0.45, 0.2), (0.9, 0.75, 0.2), (0.3, 0.75, 0.95))


def capsule_mesh(a: Array, b: Array, radius: float, sections: int = 10) -> tuple[Array, Array, Array]:
    """Triangle mesh (positions, normals, faces) of the capsule around segment a-b."""
    import trimesh

    axis = b - a
    length = float(np.linalg.norm(axis))
    mesh = trimesh.creation.capsule(height=max(length, 1e-6), radius=radius, count=[sections, sections])
    z = axis / length if length > 1e-9 else np.array([0.0, 0.0, 1.0])
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    R = np.stack([x, np.cross(z, x), z], axis=1)
    positions = np.asarray(mesh.vertices) @ R.T + (a + b) / 2
    normals = np.asarray(mesh.vertex_normals) @ R.T
    return positions, normals, np.asarray(mesh.faces)


def preview_pose(scene: Scene, camera: HeadCamera, elevation_deg: float, azimuth_deg: float) -> Array:
    """``T_world_cam`` of a camera above and outside the room that sees the whole floor."""
    lo, hi = scene.bounds
    target = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, 0.0])
    radius = 0.5 * float(np.linalg.norm(hi[:2] - lo[:2]))
    dist = 1.15 * radius / np.tan(np.radians(camera.fov_y_deg) / 2)
    el, az = np.radians(elevation_deg), np.radians(azimuth_deg)
    eye = target + dist * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    return look_at(eye, target)


def _frustum_world(T_world_cam: Array, ego: HeadCamera, depth: float) -> Array:
    """(5, 3): camera centre and the 4 image corners at ``depth`` (top-left, top-right, bottom-right, bottom-left)."""
    w, h = ego.width - 1, ego.height - 1
    uv = np.array([[0, 0], [w, 0], [w, h], [0, h]], dtype=np.float64)
    corners = np.stack(
        [(uv[:, 0] - ego.cx) / ego.fx * depth, (uv[:, 1] - ego.cy) / ego.fy * depth, np.full(4, depth)], 1
    )
    return apply_transform(T_world_cam, np.concatenate([np.zeros((1, 3)), corners]))


def render_preview(
    scene: Scene,
    clip: MotionClip | None = None,
    frames: tuple[int, ...] | None = None,
    ego_camera: HeadCamera | None = None,
    width: int = 800,
    height: int = 600,
    elevation_deg: float = 62.0,
    azimuth_deg: float = -115.0,
    clip_z: float = 1.9,
) -> Float[Array, "H W 3"]:
    """An (H, W, 3) uint8 image of the scene with the body at ``frames`` and the head camera's path.

    Args:
        scene: the scene (procedural or from a file).
        clip: the placed motion (scene world frame); None draws the scene alone.
        frames: frames where the body and the frustum are drawn (default: first, middle, last).
        ego_camera: the head camera model (its frustum is drawn); default ``HeadCamera()``.
        clip_z: file scenes only: nothing above this height is drawn.
    """
    cam = HeadCamera(width=width, height=height, fov_y_deg=45.0, near=0.1, far=200.0)
    T_world_view = preview_pose(scene, cam, elevation_deg, azimuth_deg)
    ego = ego_camera or HeadCamera()
    with Renderer(cam, tiles=1) as r:
        r.background = (1.0, 1.0, 1.0)
        r.set_scene(scene.mesh, clip_z=clip_z if scene.mesh.double_sided else None)
        mvp = r.mvp(T_world_view)
        r.begin()
        r.draw_scene(mvp)
        if clip is not None:
            n = clip.num_frames
            frames = frames if frames is not None else (0, n // 2, n - 1)
            segments, radii = capsule_segments(clip.joints[list(frames)], clip.rotations[list(frames)])
            for k, segs in enumerate(segments):
                parts = [capsule_mesh(a, b, rad) for (a, b), rad in zip(segs, radii, strict=True)]
                offsets = np.cumsum([0] + [len(p[0]) for p in parts[:-1]])
                r.draw_mesh(
                    np.concatenate([p[0] for p in parts]),
                    np.concatenate([p[1] for p in parts]),
                    np.concatenate([p[2] + o for p, o in zip(parts, offsets, strict=True)]),
                    _BODY_COLORS[k % len(_BODY_COLORS)],
                    mvp,
                )
        rgb, _ = r.read(1)
    image = np.ascontiguousarray(rgb[0])
    if clip is not None:
        T_view_world = invert_transform(T_world_view)
        T_world_cam = camera_poses(clip.joints, clip.rotations)

        def px(p_world: Array) -> Array:
            return np.round(cam.project(apply_transform(T_view_world, p_world)) * 16).astype(np.int32)

        path = px(T_world_cam[:, :3, 3])
        cv2.polylines(image, [path], False, (20, 20, 20), 2, cv2.LINE_AA, shift=4)
        for k, f in enumerate(frames or ()):
            pts = px(_frustum_world(T_world_cam[f], ego, 0.3))
            color = tuple(int(255 * c) for c in _BODY_COLORS[k % len(_BODY_COLORS)])
            for c in pts[1:]:
                cv2.line(image, tuple(pts[0]), tuple(c), color, 2, cv2.LINE_AA, shift=4)
            cv2.polylines(image, [pts[1:]], True, color, 2, cv2.LINE_AA, shift=4)
            cv2.line(
                image, tuple(pts[1]), tuple(pts[2]), (0, 0, 0), 3, cv2.LINE_AA, shift=4
            )  # image top edge
        cv2.circle(image, tuple(path[0]), 6 * 16, (0, 160, 0), -1, cv2.LINE_AA, shift=4)
        cv2.circle(image, tuple(path[-1]), 6 * 16, (200, 0, 0), -1, cv2.LINE_AA, shift=4)
    return image


def image_grid(images: Array, cols: int, pad: int = 2) -> Float[Array, "H W 3"]:
    """Tile (N, h, w, 3) uint8 images row by row into one image, white gaps of ``pad`` pixels."""
    images = np.asarray(images)
    n, h, w = images.shape[:3]
    rows = int(np.ceil(n / cols))
    out = np.full((rows * (h + pad) - pad, cols * (w + pad) - pad, 3), 255, np.uint8)
    for k, img in enumerate(images):
        r, c = divmod(k, cols)
        out[r * (h + pad) : r * (h + pad) + h, c * (w + pad) : c * (w + pad) + w] = img
    return out


def save_png(path: str | Path, image: Array) -> Path:
    """Write an RGB uint8 image as PNG."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), np.ascontiguousarray(image[..., ::-1])):
        raise OSError(f"{path}: could not write the image")
    return path
