"""The OpenGL renderer: depth is metric and on the surfaces, images are upright, tiling is exact."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from egoego_lib.geometry.transforms import apply_transform
from egoego_lib.render.camera import HeadCamera, look_at
from egoego_lib.render.gl import Renderer
from egoego_lib.scene.procedural import ProceduralSceneConfig, make_procedural_scene

CFG = ProceduralSceneConfig(shapes=("l_shape",), atlas_size=1024, texels_per_metre=60.0)
CAM = HeadCamera(96, 80, 90.0)


@pytest.fixture(scope="module")
def scene():
    return make_procedural_scene(21, CFG)


@pytest.fixture(scope="module")
def renderer(scene):
    with Renderer(CAM, tiles=4) as r:
        r.set_scene(scene.mesh)
        yield r


def _poses(scene, n, seed=0, z=1.5):
    rng = np.random.default_rng(seed)
    out = []
    for xy in scene.floor.sample(rng, n):
        yaw, pitch = rng.uniform(-np.pi, np.pi), rng.uniform(-0.5, 0.3)
        eye = np.array([xy[0], xy[1], z])
        out.append(look_at(eye, eye + np.array([np.cos(yaw), np.sin(yaw), np.tan(pitch)])))
    return np.array(out)


def test_every_depth_pixel_lies_on_a_scene_surface(scene, renderer):
    poses = _poses(scene, 6)
    rgb, depth = renderer.render_many(poses)
    assert rgb.shape == (6, 80, 96, 3) and depth.shape == (6, 80, 96)
    assert (depth > 0).all()  # closed room: every pixel sees a surface
    for T, d in zip(poses, depth, strict=True):
        pts = apply_transform(T, CAM.unproject(d).reshape(-1, 3))
        err = np.abs(scene.sdf(pts))
        assert np.percentile(err, 99) < 0.01 and np.median(err) < 0.002


def test_depth_of_a_floor_seen_from_straight_above_is_the_height(scene, renderer):
    xy = scene.floor.sample(np.random.default_rng(5), 1)[0]
    eye = np.array([xy[0], xy[1], 1.2])
    T = look_at(eye, eye - np.array([0.0, 0.0, 1.0]), up=(0.0, 1.0, 0.0))
    _, depth = renderer.render(T)
    centre = depth[30:50, 38:58]
    np.testing.assert_allclose(centre, 1.2, atol=2e-3)  # a plane parallel to the image: constant z


def test_images_are_upright(scene, renderer):
    xy = scene.floor.sample(np.random.default_rng(6), 1)[0]
    eye = np.array([xy[0], xy[1], 1.4])
    T = look_at(eye, eye + np.array([1.0, 0.0, 0.0]))  # level
    _, depth = renderer.render(T)
    pts = apply_transform(T, CAM.unproject(depth).reshape(-1, 3)).reshape(80, 96, 3)
    assert pts[0, :, 2].mean() > eye[2] > pts[-1, :, 2].mean()  # top rows see higher points
    right = (pts[:, -1] - eye) @ np.array([0.0, -1.0, 0.0])  # looking along +x, the right is -y
    assert right.mean() > 0


def test_repeated_renders_are_identical_and_tiling_changes_only_rounding(scene, renderer):
    poses = _poses(scene, 5, seed=1)
    rgb4, d4 = renderer.render_many(poses)
    rgb4b, _ = renderer.render_many(poses)
    with Renderer(CAM, tiles=1) as single:
        single.set_scene(scene.mesh)
        rgb1, d1 = single.render_many(poses)
    np.testing.assert_array_equal(rgb4, rgb4b)
    # a tile's window offset changes llvmpipe's fixed-point rounding: colours may differ by one level
    diff = np.abs(rgb4.astype(int) - rgb1)
    assert diff.max() <= 2 and np.mean(diff > 0) < 0.01
    np.testing.assert_allclose(d4, d1, atol=1e-3)


def test_renderers_can_be_used_in_turn(scene, renderer):
    T = _poses(scene, 1, seed=4)[0]
    before, _ = renderer.render(T)
    with Renderer(HeadCamera(32, 32), tiles=1) as other:  # a second context, made current, then released
        other.set_scene(scene.mesh)
        other.render(T)
    after, _ = renderer.render(T)
    np.testing.assert_array_equal(before, after)
    assert before.std() > 10


def test_frames_are_textured_enough_to_track(scene, renderer):
    rgb, _ = renderer.render_many(_poses(scene, 4, seed=2))
    for frame in rgb:
        gray = cv2.cvtColor(frame, cv2.COLOR_RGB2GRAY)
        corners = cv2.goodFeaturesToTrack(gray, maxCorners=500, qualityLevel=0.01, minDistance=3)
        assert corners is not None and len(corners) > 40
        assert gray.std() > 10


def test_untextured_geometry_gets_solid_noise(scene):
    from dataclasses import replace

    flat = replace(scene.mesh, atlas=np.full_like(scene.mesh.atlas, 200))
    noisy = replace(flat, colors=np.tile([0.8, 0.7, 0.6, 1.0], (len(flat.positions), 1)).astype(np.float32))
    T = _poses(scene, 1, seed=3)[0]
    with Renderer(CAM, tiles=1) as r:
        r.set_scene(flat)
        plain, _ = r.render(T)
        r.set_scene(noisy)
        textured, _ = r.render(T)
    g_plain = np.abs(np.diff(plain.astype(float), axis=1)).mean()
    g_noisy = np.abs(np.diff(textured.astype(float), axis=1)).mean()
    assert g_noisy > 2 * g_plain


@pytest.mark.parametrize("every", [2, 3])
def test_depth_of_every_kth_frame_is_the_full_reads_and_the_rest_nan(scene, renderer, every):
    """Motion blur asks for the depth of each frame's last subframe only: read tile by tile, the same values."""
    T = _poses(scene, 7, seed=3)  # 4 tiles per batch: groups of 2 or 3 straddle the batches
    full = [d for _, d in renderer.iter_render(T)]
    some = [d for _, d in renderer.iter_render(T, depth_every=every)]
    full, some = np.concatenate(full), np.concatenate(some)
    wanted = (np.arange(7) + 1) % every == 0
    np.testing.assert_array_equal(some[wanted], full[wanted])
    assert np.isnan(some[~wanted]).all()
    rgb_full = np.concatenate([c for c, _ in renderer.iter_render(T)])
    rgb_some = np.concatenate([c for c, _ in renderer.iter_render(T, depth_every=every)])
    np.testing.assert_array_equal(rgb_some, rgb_full)
    with pytest.raises(ValueError, match="depth_every"):
        next(renderer.iter_render(T, depth_every=0))
