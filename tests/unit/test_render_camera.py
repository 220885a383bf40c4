"""Head camera: intrinsics from the FOV, the head->camera extrinsic, GL matrices that agree with K."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from egoego_lib.body import canonical_skeleton
from egoego_lib.conventions import EYE_OFFSET_HEAD, HEAD
from egoego_lib.geometry.transforms import apply_transform, invert_transform
from egoego_lib.render.camera import T_HEAD_CAM, HeadCamera, camera_poses, gl_view, look_at


def test_focal_length_from_fov():
    cam = HeadCamera(224, 224, 90.0)
    assert cam.fy == pytest.approx(112.0) and cam.fx == cam.fy
    assert (cam.cx, cam.cy) == (111.5, 111.5)
    assert HeadCamera(256, 256, 70.0).fy == pytest.approx(182.8, abs=0.05)  # TOOLCHAIN.md section 3
    with pytest.raises(ValueError):
        HeadCamera(224, 224, 180.0)


def test_head_camera_sits_at_the_eyes_and_looks_forward():
    joints, rotations = canonical_skeleton().rest_pose_world()  # standing, facing world -y
    T = camera_poses(joints[None], rotations[None])[0]
    np.testing.assert_allclose(T[:3, 3], joints[HEAD] + rotations[HEAD] @ EYE_OFFSET_HEAD)
    np.testing.assert_allclose(T[:3, 2], [0, -1, 0], atol=1e-12)  # optical axis = facing direction
    np.testing.assert_allclose(T[:3, 1], [0, 0, -1], atol=1e-12)  # image down = world down
    np.testing.assert_allclose(T[:3, 0], [-1, 0, 0], atol=1e-12)  # image right = the subject's right
    # the extrinsic is rigid and maps the camera centre to the eye offset
    np.testing.assert_allclose(T_HEAD_CAM[:3, :3] @ T_HEAD_CAM[:3, :3].T, np.eye(3))
    np.testing.assert_allclose(apply_transform(T_HEAD_CAM, np.zeros(3)), EYE_OFFSET_HEAD)


@settings(max_examples=50, deadline=None)
@given(
    size=st.tuples(st.integers(8, 400), st.integers(8, 400)),
    fov=st.floats(30.0, 120.0),
    seed=st.integers(0, 2**16),
)
def test_gl_projection_reproduces_opencv_pixels(size, fov, seed):
    """Pixel centre (c, r) in OpenCV is window coordinate (c + 0.5, H - r - 0.5) in GL."""
    cam = HeadCamera(size[0], size[1], fov)
    rng = np.random.default_rng(seed)
    T_world_cam = look_at(rng.normal(size=3), rng.normal(size=3) + np.array([5.0, 0, 0]))
    p_cam = np.concatenate([rng.uniform(-1, 1, (50, 2)), rng.uniform(0.5, 10, (50, 1))], axis=1)
    p_world = apply_transform(T_world_cam, p_cam)
    uv = cam.project(p_cam)
    clip = (cam.gl_projection() @ gl_view(T_world_cam) @ np.concatenate([p_world, np.ones((50, 1))], 1).T).T
    ndc = clip[:, :3] / clip[:, 3:]
    win_x = (ndc[:, 0] + 1) / 2 * cam.width
    win_y = (ndc[:, 1] + 1) / 2 * cam.height
    np.testing.assert_allclose(win_x - 0.5, uv[:, 0], atol=1e-7)
    np.testing.assert_allclose(cam.height - win_y - 0.5, uv[:, 1], atol=1e-7)
    # and the depth buffer linearises back to z
    zb = (ndc[:, 2] + 1) / 2
    np.testing.assert_allclose(cam.linear_depth(zb[None])[0], p_cam[:, 2], rtol=1e-4)


def test_unproject_inverts_project():
    cam = HeadCamera(64, 48, 75.0)
    depth = np.random.default_rng(0).uniform(0.5, 5, (48, 64))
    pts = cam.unproject(depth)
    uv = cam.project(pts.reshape(-1, 3)).reshape(48, 64, 2)
    u, v = np.meshgrid(np.arange(64), np.arange(48))
    np.testing.assert_allclose(uv[..., 0], u, atol=1e-9)
    np.testing.assert_allclose(uv[..., 1], v, atol=1e-9)


def test_look_at_puts_the_target_at_the_principal_point():
    cam = HeadCamera()
    T = look_at([1.0, 2.0, 1.5], [4.0, -1.0, 0.5])
    p = apply_transform(invert_transform(T), np.array([4.0, -1.0, 0.5]))
    np.testing.assert_allclose(cam.project(p), [cam.cx, cam.cy], atol=1e-9)
    above = apply_transform(invert_transform(T), np.array([4.0, -1.0, 1.5]))
    assert cam.project(above)[1] < cam.cy  # higher in the world = higher in the image


def test_camera_json_round_trip():
    cam = HeadCamera(96, 64, 80.0)
    data = cam.to_json()
    assert data["convention"] == "opencv" and np.allclose(data["T_head_cam"], T_HEAD_CAM)
    assert HeadCamera.from_json(data) == cam
