"""DIS optical flow against the renderer's ground-truth flow, and the flow summaries on analytic fields."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from egoego_lib.flow import (
    STAT_NAMES,
    DisFlowConfig,
    compute_flow,
    end_point_error,
    flow_summaries,
    iter_flow,
    summarize_flow,
)
from egoego_lib.render import HeadCamera, Renderer, camera_poses, flow_sequence
from egoego_lib.scene.placement import PlacementConfig, Placer
from egoego_lib.scene.procedural import ProceduralSceneConfig, make_procedural_scene
from egoego_lib.synth import procedural_walk

QUIET = DisFlowConfig(progress=False)


@pytest.fixture(scope="module")
def rendered():
    """8 frames of a placed walk in a procedural room, 128 x 128, with depth and camera poses."""
    scene = make_procedural_scene(3, ProceduralSceneConfig(plain_walls=0.0))  # flow needs texture to measure
    clip = procedural_walk(80, speed=0.8, turn_rate_deg=15.0, seed=0)
    placement = Placer(scene, PlacementConfig(window=80, min_frames=60, drop_frames=0)).place(
        clip, np.random.default_rng(0)
    )
    assert placement.accepted
    placed = placement.apply(clip)
    T = camera_poses(placed.joints, placed.rotations)[10:18]
    cam = HeadCamera(128, 128, 90.0)
    with Renderer(cam) as r:
        r.set_scene(scene.mesh)
        rgb, depth = r.render_many(T)
    return rgb, flow_sequence(depth, T, cam.K)


def test_dis_matches_the_ground_truth_flow_of_a_rendered_walk(rendered):
    rgb, gt = rendered
    flow = compute_flow(rgb, QUIET)
    assert flow.shape == (7, 128, 128, 2) and flow.dtype == np.float32
    assert np.nanmean(np.linalg.norm(gt, axis=-1)) > 1.0  # there is motion to measure
    epe = end_point_error(flow, gt, border=8)
    assert np.median(epe) < 0.3 and epe.mean() < 0.5
    coarse = end_point_error(
        compute_flow(rgb, DisFlowConfig(preset="ultrafast", progress=False)), gt, border=8
    )
    assert coarse.mean() > epe.mean()  # the presets trade accuracy for speed


def test_a_shifted_texture_has_the_shift_as_flow():
    rng = np.random.default_rng(0)
    big = cv2.resize(
        rng.integers(0, 255, (40, 40, 3), dtype=np.uint8), (160, 160), interpolation=cv2.INTER_CUBIC
    )
    frames = np.stack([big[20:100, 20:100], big[19:99, 17:97]])  # content moves by (+3, +1) px
    flow = compute_flow(frames, QUIET)[0]
    np.testing.assert_allclose(np.median(flow[10:-10, 10:-10].reshape(-1, 2), axis=0), [3.0, 1.0], atol=0.1)


def test_flow_edge_cases():
    assert compute_flow(np.zeros((1, 16, 16, 3), np.uint8), QUIET).shape == (0, 16, 16, 2)
    with pytest.raises(ValueError, match="uint8"):
        list(iter_flow(np.zeros((2, 16, 16, 3), np.float32), QUIET))
    with pytest.raises(ValueError, match="preset"):
        DisFlowConfig(preset="slow").create()  # pyright: ignore[reportArgumentType]


def field(h: int, w: int, fn) -> np.ndarray:
    """(1, h, w, 2) flow from fn(x, y) with x, y in image widths from the centre."""
    ys, xs = np.mgrid[0:h, 0:w]
    x, y = (xs - (w - 1) / 2) / w, (ys - (h - 1) / 2) / w
    u, v = fn(x, y)
    return (np.stack([u, v], axis=-1) * w)[None].astype(np.float32)


def test_summaries_of_analytic_fields():
    h, w = 48, 64
    const = summarize_flow(field(h, w, lambda x, y: (0.01 + 0 * x, -0.02 + 0 * y)), grid=8)
    np.testing.assert_allclose(const.grid[0, ..., 0], 0.01, atol=1e-6)
    np.testing.assert_allclose(const.grid[0, ..., 1], -0.02, atol=1e-6)
    np.testing.assert_allclose([const.stat("mean_u")[0], const.stat("mean_v")[0]], [0.01, -0.02], atol=1e-6)
    assert abs(const.stat("divergence")[0]) < 1e-5 and abs(const.stat("curl")[0]) < 1e-5
    zoom = summarize_flow(field(h, w, lambda x, y: (0.05 * x, 0.05 * y)))
    np.testing.assert_allclose(zoom.stat("divergence"), 0.1, atol=1e-5)
    assert abs(zoom.stat("curl")[0]) < 1e-5
    spin = summarize_flow(field(h, w, lambda x, y: (-0.03 * y, 0.03 * x)))
    np.testing.assert_allclose(spin.stat("curl"), 0.06, atol=1e-5)
    assert abs(spin.stat("divergence")[0]) < 1e-5
    assert zoom.grid.shape == (1, 16, 16, 2) and zoom.vectors().shape == (1, 16 * 16 * 2 + len(STAT_NAMES))


def test_summaries_skip_undefined_pixels():
    f = field(32, 32, lambda x, y: (0.02 + 0 * x, 0 * y))
    f[0, :8] = np.nan  # the top quarter undefined (as ground-truth flow without depth)
    s = summarize_flow(f, grid=4)
    np.testing.assert_allclose(s.stat("valid"), 0.75)
    assert np.isnan(s.grid[0, 0]).all() and np.allclose(s.grid[0, 1:, :, 0], 0.02)
    assert np.isfinite(s.vectors()).all()
    with pytest.raises(ValueError, match="grid"):
        summarize_flow(f, grid=64)


def test_streamed_summaries_equal_summaries_of_the_dense_flow(rendered):
    rgb, _ = rendered
    a = flow_summaries(rgb[:4], QUIET, grid=8)
    b = summarize_flow(compute_flow(rgb[:4], QUIET), grid=8)
    np.testing.assert_allclose(a.grid, b.grid, atol=1e-6)
    np.testing.assert_allclose(a.stats, b.stats, atol=1e-6)
    assert len(a) == 3 and (a.width, a.height) == (128, 128)
