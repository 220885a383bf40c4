"""egoego_lib.render.effects: motion blur, auto-exposure and sensor noise on a stand-in renderer."""

from __future__ import annotations

import numpy as np
import pytest

from egoego_lib.render.effects import (
    CameraEffects,
    EffectsRecord,
    exposure_poses,
    linear_to_srgb,
    render_with_effects,
    srgb_to_linear,
)

H = W = 32


class StripeRenderer:
    """Draws a vertical white stripe whose column is the camera's x position in pixels (so a moving camera
    moves the stripe), on a background as bright as the camera's z (so brightness follows the pose); depth
    is the camera's x position."""

    tiles = 3

    def __init__(self) -> None:
        self.poses: list[np.ndarray] = []

    def iter_render(self, T_world_cam, depth_every=1):
        """As ``Renderer.iter_render``: depth only for every ``depth_every``-th frame, NaN for the rest."""
        T_world_cam = np.asarray(T_world_cam)
        for start in range(0, len(T_world_cam), self.tiles):
            batch = T_world_cam[start : start + self.tiles]
            rgb = np.zeros((len(batch), H, W, 3), np.uint8)
            depth = np.zeros((len(batch), H, W), np.float32)
            for k, T in enumerate(batch):
                self.poses.append(T)
                rgb[k] = int(np.clip(T[2, 3], 0, 255))
                rgb[k, :, round(float(T[0, 3])) % W] = 255
                depth[k] = T[0, 3] if (start + k + 1) % depth_every == 0 else np.nan
            yield rgb, depth


def track(x: np.ndarray, z: float | np.ndarray = 60.0) -> np.ndarray:
    T = np.tile(np.eye(4), (len(x), 1, 1))
    T[:, 0, 3] = x
    T[:, 2, 3] = z
    return T


def frames(effects, T, fps=30.0, seed=0, record=None):
    out = list(
        render_with_effects(StripeRenderer(), T, fps, effects, np.random.default_rng(seed), 100.0, record)
    )
    return np.concatenate([r for r, _ in out]), np.concatenate([d for _, d in out])


def test_srgb_round_trip_and_order():
    levels = np.arange(256, dtype=np.uint8)
    assert np.array_equal(linear_to_srgb(srgb_to_linear(levels)), levels)
    lin = srgb_to_linear(levels)
    assert lin[0] == 0 and lin[-1] == 1 and np.all(np.diff(lin) > 0)
    assert linear_to_srgb(np.array([-1.0, 2.0])).tolist() == [0, 255]


def test_clean_effects_are_the_renderer_frames():
    T = track(np.arange(7.0) * 2)
    rgb, depth = frames(CameraEffects.clean(), T)
    ref = list(StripeRenderer().iter_render(T))
    assert np.array_equal(rgb, np.concatenate([r for r, _ in ref]))
    assert np.array_equal(depth, np.concatenate([d for _, d in ref]))


def test_exposure_poses_span_the_shutter_and_end_on_the_frame():
    x = np.arange(5.0) * 3.0
    theta = np.radians(np.arange(5.0) * 6.0)
    T = track(x)
    T[:, :3, :3] = [[[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]] for a in theta]
    poses = exposure_poses(T, fps=30.0, exposure_ms=50.0, subframes=3)  # 1.5 frames of shutter
    assert poses.shape == (5, 3, 4, 4)
    assert np.array_equal(poses[:, -1], T)
    # frame 3: times 1.5, 2.25, 3 -> x 4.5, 6.75, 9; rotation halfway between frames 1 and 2 at t = 1.5
    assert np.allclose(poses[3, :, 0, 3], [4.5, 6.75, 9.0])
    half = np.radians(9.0)
    assert np.allclose(poses[3, 0, :2, :2], [[np.cos(half), -np.sin(half)], [np.sin(half), np.cos(half)]])
    assert np.allclose(poses[0, :, 0, 3], 0.0), "before frame 0 the camera holds frame 0's pose"
    with pytest.raises(ValueError, match="subframes"):
        CameraEffects(exposure_ms=10.0, subframes=1)


def test_motion_blur_smears_a_moving_stripe_and_keeps_depth_sharp():
    effects = CameraEffects(exposure_ms=100.0, subframes=4, auto_exposure=False, read_noise=0, shot_noise=0)
    T = track(np.arange(6.0) * 4.0, z=0.0)  # 4 px per frame, 3 frames of shutter: 12 px of smear
    record = EffectsRecord([], [])
    rgb, depth = frames(effects, T, record=record)
    lit = (rgb[4, 0, :, 0] > 0).nonzero()[0]
    assert lit.tolist() == [4, 8, 12, 16], lit  # 4 subframes at x = 4, 8, 12, 16 (frame 4 at t = 1..4)
    assert rgb[4, 0, 16, 0] < 255, "each subframe holds a quarter of the light"
    assert np.array_equal(depth[:, 0, 0], np.arange(6.0) * 4.0), "depth is the sharp frame's"
    assert record.blur_px[0] == 0 and record.blur_px[4] > 0 and not record.gains
    still = frames(effects, track(np.full(6, 9.0), z=0.0))[0]
    assert (still[3, 0, :, 0] > 0).nonzero()[0].tolist() == [9], "a still camera stays sharp"


def test_auto_exposure_lags_behind_a_brightness_change():
    effects = CameraEffects(exposure_ms=0, auto_exposure=True, ae_time_s=0.15, read_noise=0, shot_noise=0)
    z = np.r_[np.full(10, 40.0), np.full(30, 200.0)]  # dark, then suddenly bright
    T = track(np.zeros(40), z)
    record = EffectsRecord([], [])
    rgb, _ = frames(effects, T, record=record)
    g = np.asarray(record.gains)
    assert g.shape == (40,) and np.allclose(g[:10], g[0]), "converged on the first frame"
    bright = srgb_to_linear(frames(CameraEffects.clean(), T)[0][-1]) @ np.array([0.2126, 0.7152, 0.0722])
    target = effects.ae_target / float(bright.mean())
    assert g[10] > 2 * target, "right after the change the gain is still the dark room's"
    assert abs(g[-1] - target) < 0.02 * target, "and converges within 30 frames (time constant 4.5 frames)"
    assert rgb[10, 5, 5, 0] == 255 and rgb[-1, 5, 5, 0] < 255, "overexposed after the change, not later"
    assert np.all(np.diff(g[10:]) < 0), "monotone towards the new target"


def test_noise_is_seeded_scaled_and_signal_dependent():
    effects = CameraEffects(exposure_ms=0, auto_exposure=False, read_noise=0.02, shot_noise=0.01)
    T = track(np.zeros(3), z=np.array([30.0, 30.0, 200.0]))
    a, _ = frames(effects, T, seed=1)
    b, _ = frames(effects, T, seed=1)
    c, _ = frames(effects, T, seed=2)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    clean = frames(CameraEffects.clean(), T)[0]
    dark, bright = (srgb_to_linear(a[i, :, 1:]) - srgb_to_linear(clean[i, :, 1:]) for i in (0, 2))
    assert 0.5 * 0.02 < dark.std() < 2 * np.sqrt(0.02**2 + 0.01 * 0.013)
    assert bright.std() > 1.5 * dark.std(), "photon noise grows with the signal"
    assert abs(bright.mean()) < 0.01


def test_effects_validate_and_name_themselves():
    assert CameraEffects().names() == ["blur", "auto-exposure", "noise"]
    assert CameraEffects.clean().names() == [] and not CameraEffects.clean().any
    for bad in (
        {"exposure_ms": -1},
        {"ae_target": 1.5},
        {"ae_time_s": 0},
        {"ae_max_gain": 0.5},
        {"read_noise": -0.1},
    ):
        with pytest.raises(ValueError):
            CameraEffects(**bad)
