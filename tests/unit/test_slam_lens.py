"""Lens models: parsing, undistortion to a pinhole camera (straight lines straight, no black border at
balance 0), and the distortion that synthesizes a lens's video from a pinhole render."""

from __future__ import annotations

import numpy as np
import pytest

from egoego_lib.slam.intrinsics import Intrinsics, IntrinsicsError
from egoego_lib.slam.lens import (
    Lens,
    _distort_normalized,
    _grid,
    _undistort_points,
    distort_depth,
    distort_frames,
    distortion_maps,
    render_fov_for,
    undistort_frames,
    undistorted_intrinsics,
)

W = H = 160
LENSES = [Lens("opencv", (-0.28, 0.07, 0.001, -0.0005)), Lens("fisheye", (0.05, -0.01, 0.002, -0.0004))]


def pinhole(fov: float, w: int = W, h: int = H) -> Intrinsics:
    return Intrinsics.from_fov(fov, w, h)


def stripes(K: Intrinsics) -> np.ndarray:
    """A pinhole image of a plane one metre ahead with black/white stripes every 0.2 m (vertical lines)."""
    u = np.arange(K.width)
    x = (u - K.cx) / K.fx  # metres on the plane at depth 1
    col = ((np.floor(x / 0.2) % 2) * 255).astype(np.uint8)
    img = np.broadcast_to(col[None, :, None], (K.height, K.width, 3))
    return np.ascontiguousarray(img)[None]


def test_parse_reads_the_model_and_refuses_wrong_coefficients():
    assert Lens.parse("opencv:-0.3,0.1,0,0") == Lens("opencv", (-0.3, 0.1, 0.0, 0.0))
    assert Lens.parse("fisheye:0.1,0,0,0").model == "fisheye" and Lens.parse("pinhole").is_pinhole
    assert Lens.parse(Lens("opencv", (-0.3, 0.1, 0.0, 0.0, 0.01)).spec()).coeffs[-1] == 0.01
    with pytest.raises(IntrinsicsError, match="takes 4 coefficients"):
        Lens.parse("fisheye:0.1,0.2")
    with pytest.raises(IntrinsicsError, match="one of"):
        Lens.parse("kannala:0.1,0,0,0")
    with pytest.raises(IntrinsicsError, match="numbers"):
        Lens.parse("opencv:a,b,c,d")


@pytest.mark.parametrize("lens", LENSES, ids=lambda x: x.model)
def test_distortion_and_undistortion_are_inverse(lens):
    K = pinhole(100.0)
    xy = np.random.default_rng(0).uniform(-0.6, 0.6, (200, 2))
    px = _distort_normalized(xy, K, lens)
    back = _undistort_points(px.reshape(-1, 1, 2), K, lens)
    np.testing.assert_allclose(back, xy, atol=1e-5)


@pytest.mark.parametrize("lens", LENSES, ids=lambda x: x.model)
def test_undistorted_video_is_the_pinhole_image_of_the_new_intrinsics(lens):
    """Distort a pinhole render of straight stripes, undistort it again: the result matches a pinhole
    render with the new intrinsics (straight stripes where they belong), with no black border."""
    K = pinhole(100.0)
    # wider than what the lens sees (the fisheye's corners reach ~80 degrees off axis), finer than K
    K_render = pinhole(140.0 if lens.model == "opencv" else 166.0, 4 * W, 4 * H)
    video = distort_frames(stripes(K_render), K_render, K, lens)
    assert video.shape == (1, H, W, 3)
    if lens.model == "opencv":
        # the lens bends the stripes: the distorted image is not a pinhole image of the plane
        assert np.abs(video[0, 5].astype(int) - video[0, H // 2].astype(int)).mean() > 5
    out, K_new = undistort_frames(video, K, lens, balance=0.0)
    assert K_new.width == W and K_new.height == H and K_new.cx == (W - 1) / 2
    expected = stripes(K_new)[0]
    inner = slice(8, -8)

    def agreement(img: np.ndarray) -> float:
        return float(
            (np.abs(img[inner, inner].astype(int) - expected[inner, inner].astype(int)) < 100).mean()
        )

    assert agreement(out[0]) > 0.9  # straight again, at the new focal length (edges blur over a pixel)
    assert agreement(out[0]) > agreement(video[0]) + 0.05  # and much closer to it than the lens's own image
    img = out[0].max(axis=-1)
    ring = np.concatenate([img[:3].ravel(), img[-3:].ravel(), img[:, :3].ravel(), img[:, -3:].ravel()])
    assert (ring < 30).mean() < 0.75  # balance 0: stripes reach the border, no black frame of its own


def test_balance_one_keeps_the_whole_view_with_a_shorter_focal_length():
    lens = LENSES[0]
    K = pinhole(100.0)
    tight, wide = undistorted_intrinsics(K, lens, 0.0), undistorted_intrinsics(K, lens, 1.0)
    assert wide.fx < tight.fx
    assert undistorted_intrinsics(K, Lens(), 0.0) == K  # a pinhole camera is left alone
    with pytest.raises(IntrinsicsError, match="balance"):
        undistorted_intrinsics(K, lens, 1.5)


@pytest.mark.parametrize("lens", LENSES, ids=lambda x: x.model)
def test_render_fov_holds_every_ray_the_lens_records(lens):
    """The synthesizer's pinhole render (render_fov_for) is wide enough: every pixel of the lens image maps
    inside it; a pinhole needs its own field of view; a lens past 170 degrees is refused."""
    K = pinhole(90.0)
    assert render_fov_for(K, Lens("pinhole")) == pytest.approx(90.0)
    fov = render_fov_for(K, lens)
    half = np.tan(np.radians(fov) / 2.0)
    xy = _undistort_points(_grid(W, H), K, lens)  # every pixel of the lens image
    assert np.abs(xy).max() < half < np.abs(xy).max() * 1.03
    K_render = pinhole(fov, 2 * W, 2 * H)
    mx, my = distortion_maps(K_render, K, lens)
    assert (
        mx.shape == (H, W)
        and 0 <= mx.min()
        and mx.max() <= 2 * W - 1
        and 0 <= my.min()
        and my.max() <= 2 * H - 1
    )
    depth = np.broadcast_to(np.arange(2 * W, dtype=np.float32)[None, None], (1, 2 * H, 2 * W))
    out = distort_depth(depth, (mx, my))
    np.testing.assert_array_equal(out[0], np.rint(mx).astype(np.float32))  # nearest, never blended
    with pytest.raises(IntrinsicsError, match="too wide"):
        render_fov_for(pinhole(120.0), Lens("fisheye", (0.3, 0.1, 0.0, 0.0)))
