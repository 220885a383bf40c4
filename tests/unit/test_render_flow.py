"""Ground-truth flow from depth and poses: analytic cases, and agreement with measured optical flow."""

from __future__ import annotations

import cv2
import numpy as np

from egoego_lib.geometry.transforms import make_transform
from egoego_lib.render.camera import HeadCamera, look_at
from egoego_lib.render.flow import flow_from_depth, flow_sequence
from egoego_lib.render.gl import Renderer
from egoego_lib.scene.procedural import ProceduralSceneConfig, make_procedural_scene

CAM = HeadCamera(64, 48, 80.0)


def test_identity_motion_has_zero_flow_and_missing_depth_is_nan():
    depth = np.full((48, 64), 2.0)
    depth[0, 0] = 0.0
    flow = flow_from_depth(depth, np.eye(4), np.eye(4), CAM.K)
    assert np.isnan(flow[0, 0]).all()
    np.testing.assert_allclose(flow[1:], 0.0, atol=1e-5)


def test_sideways_translation_of_a_fronto_parallel_plane():
    z, tx = 2.5, 0.1
    depth = np.full((48, 64), z)
    T1 = make_transform(np.eye(3), [tx, 0.0, 0.0])  # camera moves right
    flow = flow_from_depth(depth, np.eye(4), T1, CAM.K)
    np.testing.assert_allclose(flow[..., 0], -CAM.fx * tx / z, atol=1e-4)  # the world moves left
    np.testing.assert_allclose(flow[..., 1], 0.0, atol=1e-4)


def test_pure_rotation_flow_does_not_depend_on_depth():
    a = np.radians(2.0)
    R = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    T1 = make_transform(R, np.zeros(3))
    near = flow_from_depth(np.full((48, 64), 1.0), np.eye(4), T1, CAM.K)
    far = flow_from_depth(np.full((48, 64), 9.0), np.eye(4), T1, CAM.K)
    np.testing.assert_allclose(near, far, atol=1e-3)
    assert np.abs(near[..., 0]).mean() > 1.0


def test_rendered_frames_move_as_the_ground_truth_flow_says():
    scene = make_procedural_scene(8, ProceduralSceneConfig(atlas_size=1024, texels_per_metre=100.0))
    cam = HeadCamera(160, 160, 90.0)
    xy = scene.floor.sample(np.random.default_rng(1), 1)[0]
    eye = np.array([xy[0], xy[1], 1.5])
    step, target = np.array([0.0, 0.02, 0.0]), np.array([3.0, 0.3, -0.8])
    poses = np.array([look_at(eye + k * step, eye + target + 3 * k * step) for k in range(2)])
    with Renderer(cam) as r:
        r.set_scene(scene.mesh)
        rgb, depth = r.render_many(poses)
    gt = flow_sequence(depth, poses, cam.K)[0]
    dis = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_MEDIUM)
    gray = [cv2.cvtColor(f, cv2.COLOR_RGB2GRAY) for f in rgb]
    measured = dis.calc(gray[0], gray[1], None)
    inner = (slice(16, -16), slice(16, -16))
    epe = np.linalg.norm(measured[inner] - gt[inner], axis=-1)
    assert np.abs(gt[inner]).max() > 2.0  # there is motion to measure
    assert np.nanmedian(epe) < 0.5
