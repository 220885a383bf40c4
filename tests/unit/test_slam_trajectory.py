"""The trajectory contract: file round trips, 4x4 conversions, head <-> camera, gap interpolation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from egoego_lib.geometry import axis_angle_to_matrix, make_transform, random_rotations, relative_angle
from egoego_lib.render.camera import T_HEAD_CAM, camera_poses, head_poses
from egoego_lib.slam import Trajectory, TrajectoryError, interpolate_poses
from egoego_lib.synth import procedural_walk

SETTINGS = settings(max_examples=25, deadline=None)


def random_poses(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return make_transform(random_rotations(n, rng), rng.normal(size=(n, 3)))


@SETTINGS
@given(st.integers(1, 40), st.integers(0, 10_000), st.floats(0.0, 0.6))
def test_file_round_trip_keeps_every_field_and_the_missing_frames(tmp_path_factory, n, seed, missing):
    T = random_poses(n, seed)
    drop = np.random.default_rng(seed).random(n) < missing
    T[drop] = np.nan
    seg = np.where(drop, -1, np.arange(n) % 3).astype(np.int32)
    traj = Trajectory.from_matrices(T, fps=25.0, frame="slam", scale_known=False, segment=seg)
    path = traj.save(tmp_path_factory.mktemp("traj") / "t.npz")
    back = Trajectory.load(path)
    assert back.frame == "slam" and back.scale_known is False
    np.testing.assert_array_equal(back.segment, seg)
    np.testing.assert_allclose(back.t, np.arange(n) / 25.0)
    np.testing.assert_array_equal(back.valid, ~drop)
    np.testing.assert_allclose(back.matrices()[~drop], T[~drop], atol=1e-12)
    assert np.isnan(back.matrices()[drop]).all()
    with np.load(path, allow_pickle=False) as data:
        assert {"t", "p", "q_wxyz", "frame", "scale_known"} <= set(data.files)
        assert data["q_wxyz"].shape == (n, 4) and str(data["frame"]) == "slam"


def test_a_file_without_a_field_names_the_file_and_the_field(tmp_path):
    path = tmp_path / "bad.npz"
    np.savez(path, t=np.zeros(2), p=np.zeros((2, 3)))
    with pytest.raises(TrajectoryError, match=r"bad\.npz.*q_wxyz"):
        Trajectory.load(path)
    with pytest.raises(TrajectoryError, match=r"must end in \.npz"):
        Trajectory.from_matrices(random_poses(2, 0)).save(tmp_path / "t.txt")


def test_malformed_trajectories_are_rejected():
    with pytest.raises(TrajectoryError, match="unit quaternions"):
        Trajectory(np.zeros(2), np.zeros((2, 3)), np.ones((2, 4)))
    with pytest.raises(TrajectoryError, match="same frames"):
        Trajectory(np.zeros(1), np.full((1, 3), np.nan), np.array([[1.0, 0, 0, 0]]))
    with pytest.raises(TrajectoryError, match="segment must be -1"):
        Trajectory(np.zeros(1), np.zeros((1, 3)), np.array([[1.0, 0, 0, 0]]), segment=np.array([-1]))


def test_camera_to_head_recovers_the_head_poses_of_a_clip():
    clip = procedural_walk(40, seed=2)
    T_world_head = head_poses(clip.joints, clip.rotations)
    cam = Trajectory.from_matrices(camera_poses(clip.joints, clip.rotations))
    head = cam.camera_to_head(T_HEAD_CAM)
    np.testing.assert_allclose(head.matrices(), T_world_head, atol=1e-5)
    np.testing.assert_allclose(head.head_to_camera(T_HEAD_CAM).matrices(), cam.matrices(), atol=1e-9)


def test_camera_to_head_in_a_scaled_frame_needs_the_scale():
    clip = procedural_walk(20, seed=4)
    T_world_head = head_poses(clip.joints, clip.rotations)
    s = 0.3
    T_slam_cam = camera_poses(clip.joints, clip.rotations)
    T_slam_cam[:, :3, 3] *= s  # a SLAM frame with 0.3 units per metre
    slam = Trajectory.from_matrices(T_slam_cam, frame="slam", scale_known=False)
    with pytest.raises(TrajectoryError, match="units_per_metre"):
        slam.camera_to_head(T_HEAD_CAM)
    head = slam.camera_to_head(T_HEAD_CAM, units_per_metre=s).matrices()
    np.testing.assert_allclose(head[:, :3, 3], s * T_world_head[:, :3, 3], atol=1e-5)
    np.testing.assert_allclose(head[:, :3, :3], T_world_head[:, :3, :3], atol=1e-5)
    wrong = slam.camera_to_head(T_HEAD_CAM, units_per_metre=1.0).matrices()
    assert np.abs(wrong[:, :3, 3] - s * T_world_head[:, :3, 3]).max() > 0.05  # the eye offset matters


def test_split_segments_orders_by_size():
    T = random_poses(10, 1)
    seg = np.array([0, 0, -1, 1, 1, 1, 1, -1, 2, 2])
    T[seg < 0] = np.nan
    parts = Trajectory.from_matrices(T, segment=seg).split_segments()
    assert [len(p) for p in parts] == [4, 2, 2]
    np.testing.assert_allclose(parts[0].matrices(), T[3:7])


@SETTINGS
@given(st.integers(1, 7), st.integers(0, 1000))
def test_interpolation_is_exact_for_constant_velocity_and_only_bridges_short_gaps(gap, seed):
    n = 30
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=3)
    w = 0.05 * axis / np.linalg.norm(axis)  # constant angular velocity, rad/frame
    R = axis_angle_to_matrix(np.arange(n)[:, None] * w)
    p = np.arange(n)[:, None] * rng.normal(size=3) + rng.normal(size=3)
    truth = make_transform(R, p)
    known = np.ones(n, bool)
    known[10 : 10 + gap] = False
    known[:2] = False  # leading frames: never extrapolated
    poses = np.where(known[:, None, None], truth, np.nan)
    filled_T, filled = interpolate_poses(poses, known, max_gap=5)
    assert not filled[:2].any() and np.isnan(filled_T[:2]).all()
    if gap <= 5:
        assert filled[10 : 10 + gap].all() and filled.sum() == gap
        np.testing.assert_allclose(filled_T[10 : 10 + gap, :3, 3], p[10 : 10 + gap], atol=1e-9)
        assert relative_angle(filled_T[10 : 10 + gap, :3, :3], R[10 : 10 + gap]).max() < 1e-6
    else:
        assert not filled.any() and np.isnan(filled_T[10 : 10 + gap]).all()
    _, none = interpolate_poses(poses, known, max_gap=5, fillable=np.zeros(n, bool))
    assert not none.any()  # a gap with a frame that may not be filled stays open
