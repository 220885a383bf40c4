"""Trajectory metrics (evo) against independent numpy computations, segments, and the plot."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.figure import Figure

from egoego_lib.geometry import Sim3, orthonormalize, random_rotations, relative_angle, umeyama
from egoego_lib.render.camera import camera_poses
from egoego_lib.slam import Trajectory, evaluate_trajectory, plot_evaluation
from egoego_lib.synth import procedural_walk

CLIP = procedural_walk(90, speed=1.0, turn_rate_deg=30.0, seed=7)
GT = camera_poses(CLIP.joints, CLIP.rotations)
GT[:, :3, :3] = orthonormalize(GT[:, :3, :3])  # float32 clip -> exact rotations


def in_gauge(T: np.ndarray, g: Sim3) -> np.ndarray:
    out = T.copy()
    out[:, :3, :3] = g.apply_rotation(T[:, :3, :3])
    out[:, :3, 3] = g.apply(T[:, :3, 3])
    return out


def test_a_similarity_copy_of_the_truth_has_zero_error_and_the_inverse_scale():
    g = Sim3(0.2, random_rotations(1, np.random.default_rng(0))[0], np.array([3.0, -1.0, 2.0]))
    ev = evaluate_trajectory(Trajectory.from_matrices(in_gauge(GT, g), frame="slam", scale_known=False), GT)
    m = ev.metrics
    assert m.ate_rmse < 1e-9 and m.rot_rmse_deg < 1e-4 and m.rot_aligned_rmse_deg < 1e-4
    assert all(v < 1e-9 for v in m.rpe_trans.values()) and all(v < 1e-4 for v in m.rpe_rot_deg.values())
    np.testing.assert_allclose(m.scale, 5.0, rtol=1e-9)
    assert m.frames_evaluated == m.frames_total == 90 and m.coverage == 1.0
    np.testing.assert_allclose(ev.p_est, GT[:, :3, 3], atol=1e-9)


def test_ate_matches_an_independent_umeyama_and_rpe_a_direct_computation():
    rng = np.random.default_rng(1)
    noisy = GT.copy()
    noisy[:, :3, 3] += rng.normal(scale=0.02, size=(90, 3))
    ev = evaluate_trajectory(Trajectory.from_matrices(noisy), GT, rpe_deltas=(1, 5))
    s = umeyama(noisy[:, :3, 3], GT[:, :3, 3])
    err = np.linalg.norm(s.apply(noisy[:, :3, 3]) - GT[:, :3, 3], axis=1)
    np.testing.assert_allclose(ev.metrics.ate_rmse, np.sqrt(np.mean(err**2)), rtol=1e-6)
    np.testing.assert_allclose(ev.ate, err, atol=1e-9)
    path = np.linalg.norm(np.diff(GT[:, :3, 3], axis=0), axis=1).sum()
    np.testing.assert_allclose(ev.metrics.ate_percent, 100 * ev.metrics.ate_rmse / path)
    # RPE translation over 5 frames: || (inv(G_i) G_i+5)_t - (inv(E_i) E_i+5)_t || with E aligned (scaled)
    E = noisy.copy()
    E[:, :3, 3] = s.apply(noisy[:, :3, 3])
    E[:, :3, :3] = s.apply_rotation(noisy[:, :3, :3])
    d = []
    for i in range(90 - 5):
        rg = np.linalg.inv(GT[i]) @ GT[i + 5]
        re = np.linalg.inv(E[i]) @ E[i + 5]
        d.append(np.linalg.norm((np.linalg.inv(rg) @ re)[:3, 3]))
    np.testing.assert_allclose(ev.metrics.rpe_trans[5], np.sqrt(np.mean(np.square(d))), rtol=1e-6)


def test_rotation_alignment_removes_a_constant_orientation_offset():
    off = random_rotations(1, np.random.default_rng(3))[0]
    rotated = GT.copy()
    rotated[:, :3, :3] = off @ GT[:, :3, :3]  # orientations turned, positions unchanged
    ev = evaluate_trajectory(Trajectory.from_matrices(rotated), GT)
    assert ev.metrics.ate_rmse < 1e-9 and ev.metrics.rot_aligned_rmse_deg < 1e-6
    np.testing.assert_allclose(ev.metrics.rot_rmse_deg, np.degrees(relative_angle(off, np.eye(3))), rtol=1e-6)
    # the orientation fit finds the offset (R_gt = R_off R_est) where the position fit finds none
    np.testing.assert_allclose(ev.rotation_offset, off.T, atol=1e-6)
    np.testing.assert_allclose(ev.alignment.R, np.eye(3), atol=1e-6)


def test_the_orientation_fit_gives_the_up_where_a_straight_path_leaves_the_position_fit_loose():
    g = Sim3(0.3, random_rotations(1, np.random.default_rng(5))[0], np.array([1.0, 2.0, -1.0]))
    straight = np.tile(np.eye(4), (60, 1, 1))
    straight[:, 0, 3] = np.linspace(0.0, 3.0, 60)  # a nearly straight walk along x, head turning about z
    straight[:, 1, 3] = 0.01 * np.sin(np.linspace(0.0, 6.0, 60))  # 1 cm of sway
    straight[:, 2, 3] = 0.005 * np.cos(np.linspace(0.0, 12.0, 60))  # 5 mm of bob
    yaw = np.linspace(0.0, 0.6, 60)
    straight[:, :3, :3] = [[[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]] for a in yaw]
    est = in_gauge(straight, g.inverse())
    noise = np.random.default_rng(1).normal(scale=0.005 / g.scale, size=(60, 3))  # 5 mm, as SLAM's
    est[:, :3, 3] += noise
    ev = evaluate_trajectory(Trajectory.from_matrices(est, frame="slam", scale_known=False), straight)
    up_true = g.inverse().R @ np.array([0.0, 0.0, 1.0])  # the world's up in the SLAM frame
    up_fit = ev.rotation_offset.T @ np.array([0.0, 0.0, 1.0])
    up_pos = ev.alignment.R.T @ np.array([0.0, 0.0, 1.0])
    err = {
        k: np.degrees(np.arccos(np.clip(u @ up_true, -1, 1))) for k, u in (("rot", up_fit), ("pos", up_pos))
    }
    assert err["rot"] < 1e-3 and err["pos"] > 1.0, err


def test_the_main_segment_is_evaluated_and_coverage_reported():
    T = GT.copy()
    T[60:, :3, 3] *= 3.0  # a second piece in another gauge
    seg = np.where(np.arange(90) < 60, 0, 1)
    traj = Trajectory.from_matrices(T, segment=seg)
    ev = evaluate_trajectory(traj, GT)
    assert ev.metrics.frames_evaluated == 60 and ev.metrics.ate_rmse < 1e-9
    np.testing.assert_allclose(ev.metrics.coverage, 60 / 90)
    ev1 = evaluate_trajectory(traj, GT, segment=1)
    np.testing.assert_allclose(ev1.metrics.scale, 1 / 3.0, rtol=1e-9)
    with pytest.raises(ValueError, match="expected shape"):
        evaluate_trajectory(traj, GT[:10])


def test_plot_returns_a_figure_with_both_panels():
    ev = evaluate_trajectory(Trajectory.from_matrices(GT), GT)
    fig = plot_evaluation(ev, title="x")
    assert isinstance(fig, Figure) and len(fig.axes) == 3  # top-down, errors, twin axis for rotation


def test_first_frame_alignment_gives_the_head_track_with_the_right_scale_only():
    from egoego_lib.render.camera import T_HEAD_CAM, head_poses
    from egoego_lib.slam import first_frame_aligned_head

    g = Sim3(0.25, random_rotations(1, np.random.default_rng(5))[0], np.array([1.0, 2.0, 0.5]))
    est = Trajectory.from_matrices(in_gauge(GT, g), frame="slam", scale_known=False)
    frames, T_head = first_frame_aligned_head(est, GT, T_HEAD_CAM, metres_per_unit=1 / g.scale)
    truth = head_poses(CLIP.joints, CLIP.rotations)
    assert frames.tolist() == list(range(90))
    np.testing.assert_allclose(T_head, truth, atol=1e-5)
    _, raw = first_frame_aligned_head(est, GT, T_HEAD_CAM)  # SLAM units taken as metres: 4x too short
    np.testing.assert_allclose(raw[0], truth[0], atol=1e-5)
    step = np.linalg.norm(raw[-1, :3, 3] - raw[0, :3, 3]) / np.linalg.norm(truth[-1, :3, 3] - truth[0, :3, 3])
    assert 0.2 < step < 0.3
