"""The head-mounted camera: pinhole intrinsics from a field of view, and its pose from the head.

Frames (see :mod:`egoego_lib.conventions`):

* camera frame = **OpenCV** (x right, y down, z forward, looking down +z);
* pixel coordinates are OpenCV's: the centre of pixel (row r, column c) is at ``(u, v) = (c, r)``,
  so a symmetric frustum has its principal point at ``((W - 1) / 2, (H - 1) / 2)``;
* ``T_head_cam = [R_HEAD_CAM | EYE_OFFSET_HEAD]`` maps camera coordinates into the head joint's rest
  frame: the camera sits at the eyes (8 cm above, 9 cm in front of joint 15) and looks along the
  head's +z; ``T_world_cam = T_world_head @ T_head_cam`` with ``T_world_head = [R_world_head | p_head]``;
* depth is the z coordinate in the camera frame (metres along the optical axis), 0 where invalid.

Default field of view: 90 degrees, habitat-sim's default sensor HFOV, which the official ARES
renderer leaves unset (square images, so vertical = horizontal). 224 x 224 at 30 fps as ARES.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Final

import numpy as np
from jaxtyping import Float
from numpy.typing import ArrayLike

from egoego_lib.conventions import EYE_OFFSET_HEAD, FPS, HEAD, R_CV_GL, R_HEAD_CAM, assert_shape
from egoego_lib.geometry.transforms import invert_transform, make_transform

Array = np.ndarray

T_HEAD_CAM: Final = make_transform(R_HEAD_CAM, EYE_OFFSET_HEAD)
"""(4, 4) the fixed extrinsic: OpenCV camera frame -> head joint rest frame."""
T_HEAD_CAM.setflags(write=False)


@dataclass(frozen=True)
class HeadCamera:
    """A square-pixel pinhole camera with a symmetric frustum."""

    width: int = 224
    """Image width, pixels."""
    height: int = 224
    """Image height, pixels."""
    fov_y_deg: float = 90.0
    """Vertical field of view, degrees (habitat-sim's default HFOV = 90 on square images)."""
    near: float = 0.05
    """Near clipping plane, metres (closer than the eyes are to the face's surface)."""
    far: float = 40.0
    """Far clipping plane, metres."""
    fps: float = float(FPS)

    def __post_init__(self) -> None:
        if self.width < 8 or self.height < 8:
            raise ValueError(f"image size must be at least 8x8, got {self.width}x{self.height}")
        if not 1.0 < self.fov_y_deg < 179.0:
            raise ValueError(f"fov_y_deg must be in (1, 179), got {self.fov_y_deg}")
        if not 0 < self.near < self.far:
            raise ValueError(f"need 0 < near < far, got near={self.near}, far={self.far}")

    @property
    def fy(self) -> float:
        """f = (H / 2) / tan(fov_y / 2), pixels."""
        return (self.height / 2.0) / np.tan(np.radians(self.fov_y_deg) / 2.0)

    @property
    def fx(self) -> float:
        return self.fy

    @property
    def cx(self) -> float:
        return (self.width - 1) / 2.0

    @property
    def cy(self) -> float:
        return (self.height - 1) / 2.0

    @property
    def K(self) -> Float[Array, "3 3"]:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def project(self, p_cam: Float[Array, "*B 3"]) -> Float[Array, "*B 2"]:
        """OpenCV pixel coordinates (u, v) of camera-frame points (z must be positive)."""
        p = np.asarray(p_cam, dtype=np.float64)
        z = p[..., 2]
        return np.stack([self.fx * p[..., 0] / z + self.cx, self.fy * p[..., 1] / z + self.cy], axis=-1)

    def unproject(self, depth: Float[Array, "H W"]) -> Float[Array, "H W 3"]:
        """Camera-frame points of every pixel of a depth map."""
        depth = np.asarray(depth, dtype=np.float64)
        assert_shape("depth", depth, (self.height, self.width))
        u, v = np.meshgrid(np.arange(self.width), np.arange(self.height))
        x = (u - self.cx) / self.fx * depth
        y = (v - self.cy) / self.fy * depth
        return np.stack([x, y, depth], axis=-1)

    def gl_projection(self) -> Float[Array, "4 4"]:
        """OpenGL clip-from-camera matrix (GL camera frame) that reproduces :attr:`K` exactly.

        Window pixel centres are at ``i + 0.5`` in GL and at ``i`` in OpenCV; rows are flipped on
        readback so that image row 0 is the top.
        """
        w, h, n, f = self.width, self.height, self.near, self.far
        P = np.zeros((4, 4))
        P[0, 0] = 2.0 * self.fx / w
        P[0, 2] = 1.0 - 2.0 * (self.cx + 0.5) / w
        P[1, 1] = 2.0 * self.fy / h
        P[1, 2] = 2.0 * (self.cy + 0.5) / h - 1.0
        P[2, 2] = -(f + n) / (f - n)
        P[2, 3] = -2.0 * f * n / (f - n)
        P[3, 2] = -1.0
        return P

    def linear_depth(self, zbuffer: Float[Array, "H W"]) -> Float[Array, "H W"]:
        """Metric depth from a [0, 1] OpenGL depth buffer; 0 where nothing was drawn."""
        n, f = self.near, self.far
        z_ndc = 2.0 * zbuffer.astype(np.float32) - 1.0
        depth = (2.0 * n * f) / (f + n - z_ndc * (f - n))
        depth[zbuffer >= 1.0] = 0.0
        return depth

    def to_json(self, T_head_cam: Array = T_HEAD_CAM) -> dict[str, Any]:
        """What camera.json records."""
        return {
            "convention": "opencv",
            "axes": "x right, y down, z forward (looking down +z); pixel centres at integer (u, v)",
            "width": self.width,
            "height": self.height,
            "fps": self.fps,
            "fx": self.fx,
            "fy": self.fy,
            "cx": self.cx,
            "cy": self.cy,
            "K": self.K.tolist(),
            "fov_y_deg": self.fov_y_deg,
            "near": self.near,
            "far": self.far,
            "depth": "z along the optical axis, metres; 0 = no surface",
            "T_head_cam": np.asarray(T_head_cam).tolist(),
            "T_head_cam_doc": "camera (OpenCV) -> head joint 15 rest frame; T_world_cam = T_world_head @ T_head_cam",
        }

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> HeadCamera:
        names = set(asdict(cls()).keys())
        return cls(**{k: data[k] for k in names if k in data})


def head_poses(joints: Float[Array, "T 22 3"], rotations: Float[Array, "T 22 3 3"]) -> Float[Array, "T 4 4"]:
    """``T_world_head`` per frame from a clip's joints and global rotations."""
    return make_transform(np.asarray(rotations)[:, HEAD], np.asarray(joints)[:, HEAD])


def camera_poses(
    joints: Float[Array, "T 22 3"], rotations: Float[Array, "T 22 3 3"], T_head_cam: Array = T_HEAD_CAM
) -> Float[Array, "T 4 4"]:
    """``T_world_cam = T_world_head @ T_head_cam`` per frame (OpenCV camera)."""
    return head_poses(joints, rotations) @ np.asarray(T_head_cam, dtype=np.float64)


def gl_view(T_world_cam: Float[Array, "*B 4 4"]) -> Float[Array, "*B 4 4"]:
    """``T_gl_world``: world -> OpenGL camera frame, the view matrix."""
    T_cv_gl = make_transform(R_CV_GL, np.zeros(3))
    return invert_transform(np.asarray(T_world_cam, dtype=np.float64) @ T_cv_gl)


def look_at(eye: ArrayLike, target: ArrayLike, up: ArrayLike = (0.0, 0.0, 1.0)) -> Float[Array, "4 4"]:
    """``T_world_cam`` (OpenCV) of a camera at ``eye`` looking at ``target`` with ``up`` upwards."""
    eye, target, up = (np.asarray(a, dtype=np.float64) for a in (eye, target, up))
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:
        raise ValueError("look_at: viewing direction is parallel to up")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return make_transform(np.stack([x, y, z], axis=1), eye)
