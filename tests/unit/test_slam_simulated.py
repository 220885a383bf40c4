"""Simulated SLAM: the gauge is exact without noise, noise and drift behave as configured, seeds decide."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from egoego_lib.geometry import orthonormalize, relative_angle
from egoego_lib.render.camera import camera_poses
from egoego_lib.slam import (
    Intrinsics,
    SimulatedSlam,
    SimulatedSlamConfig,
    SlamBackend,
    evaluate_trajectory,
    up_in_slam,
)
from egoego_lib.synth import procedural_walk

SETTINGS = settings(max_examples=20, deadline=None)
CLIP = procedural_walk(121, speed=1.0, turn_rate_deg=20.0, seed=1)
T_WORLD_CAM = camera_poses(CLIP.joints, CLIP.rotations)
T_WORLD_CAM[:, :3, :3] = orthonormalize(T_WORLD_CAM[:, :3, :3])  # float32 clip -> exact rotations


@SETTINGS
@given(st.integers(0, 2**31 - 1))
def test_without_noise_the_output_is_the_gauge_applied_to_the_input(seed):
    result = SimulatedSlam(SimulatedSlamConfig.exact()).run_from_poses(T_WORLD_CAM, seed=seed)
    g = result.true_gauge
    assert g is not None and 0.1 <= g.scale <= 10.0
    np.testing.assert_allclose(np.linalg.det(g.R), 1.0, atol=1e-9)
    T = result.T_slam_cam
    np.testing.assert_allclose(g.inverse().apply(T[:, :3, 3]), T_WORLD_CAM[:, :3, 3], atol=1e-7)
    np.testing.assert_allclose(np.einsum("ji,tjk->tik", g.R, T[:, :3, :3]), T_WORLD_CAM[:, :3, :3], atol=1e-9)
    assert result.registered.all() and len(result.segments) == 1 and not result.scale_known
    ev = evaluate_trajectory(result.trajectory(), T_WORLD_CAM)
    assert ev.metrics.ate_rmse < 1e-6 and ev.metrics.rot_rmse_deg < 1e-3
    np.testing.assert_allclose(ev.metrics.scale, 1.0 / g.scale, rtol=1e-6)
    # GravityNet's target: the world up in the SLAM frame
    np.testing.assert_allclose(up_in_slam(g), g.R[:, 2])


def test_noise_and_drift_give_a_slam_like_error_that_grows_with_drift():
    errs = []
    for drift in (0.0, 0.003, 0.01):
        cfg = SimulatedSlamConfig(translation_drift=drift, rotation_drift_deg=0.0, scale_drift=0.0)
        ev = evaluate_trajectory(
            SimulatedSlam(cfg).run_from_poses(T_WORLD_CAM, seed=3).trajectory(), T_WORLD_CAM
        )
        errs.append(ev.metrics.ate_rmse)
    assert errs[0] < errs[1] < errs[2]
    ev = evaluate_trajectory(SimulatedSlam().run_from_poses(T_WORLD_CAM, seed=3).trajectory(), T_WORLD_CAM)
    assert 0.05 < ev.metrics.ate_percent < 3.0  # the defaults: a decent monocular SLAM
    assert 0.1 < ev.metrics.rpe_rot_deg[1] < 1.0


def test_rotation_noise_is_as_configured():
    cfg = SimulatedSlamConfig(0.5, 0.0, 0.0, 0.0, 0.0, random_rotation=False, scale_range=(1.0, 1.0))
    result = SimulatedSlam(cfg).run_from_poses(T_WORLD_CAM, seed=0)
    angle = np.degrees(relative_angle(result.T_slam_cam[:, :3, :3], T_WORLD_CAM[:, :3, :3]))
    # |3-D normal with sigma 0.5 deg per axis| has mean 0.5 * sqrt(8 / pi) = 0.80 deg
    assert 0.65 < angle.mean() < 0.95


def test_scale_drift_changes_the_step_ratio_slowly():
    cfg = SimulatedSlamConfig(0.0, 0.0, 0.0, 0.0, 0.01, random_rotation=False, scale_range=(2.0, 2.0))
    T = SimulatedSlam(cfg).run_from_poses(T_WORLD_CAM, seed=5).T_slam_cam
    ratio = np.linalg.norm(np.diff(T[:, :3, 3], axis=0), axis=1) / np.linalg.norm(
        np.diff(T_WORLD_CAM[:, :3, 3], axis=0), axis=1
    )
    assert np.abs(np.diff(np.log(ratio))).max() < 0.05  # per-frame change ~ 0.01
    assert 0.05 < np.abs(np.log(ratio / 2.0)).max() < 0.6  # but it wanders away from the gauge scale


def test_seeds_decide_and_the_protocol_fits():
    sim = SimulatedSlam()
    a = sim.run_from_poses(T_WORLD_CAM, seed=1).T_slam_cam
    np.testing.assert_array_equal(a, sim.run_from_poses(T_WORLD_CAM, seed=1).T_slam_cam)
    assert not np.allclose(a, sim.run_from_poses(T_WORLD_CAM, seed=2).T_slam_cam)
    np.testing.assert_array_equal(
        sim.run_from_poses(T_WORLD_CAM).T_slam_cam, sim.run_from_poses(T_WORLD_CAM, seed=0).T_slam_cam
    )
    assert isinstance(sim, SlamBackend)
    with pytest.raises(TypeError, match="run_from_poses"):
        sim.run(np.zeros((2, 8, 8, 3), np.uint8), Intrinsics(8, 8, 3.5, 3.5, 8, 8))


def test_bad_settings_and_inputs_are_rejected():
    with pytest.raises(ValueError, match="scale_range"):
        SimulatedSlamConfig(scale_range=(0.0, 1.0))
    with pytest.raises(ValueError, match="rotation_noise_deg"):
        SimulatedSlamConfig(rotation_noise_deg=-1.0)
    bad = T_WORLD_CAM.copy()
    bad[3] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        SimulatedSlam().run_from_poses(bad)
