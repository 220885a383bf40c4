"""Metrics on hand-computed cases, invariances and input validation (egoego_lib.eval.metrics)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from egoego_lib.body import canonical_skeleton, forward_kinematics, global_to_local
from egoego_lib.conventions import (
    ANKLE_HEIGHT_THRESHOLD,
    FOOT_JOINTS,
    HEAD,
    LEFT_ANKLE,
    NUM_JOINTS,
    RIGHT_ANKLE,
    TOE_HEIGHT_THRESHOLD,
)
from egoego_lib.eval import (
    PAPER_METRICS,
    accel,
    accel_error,
    apd,
    evaluate_head_track,
    evaluate_motion,
    foot_skating,
    jitter,
    mean_joint_angle_error,
    mpjpe,
    mpjre,
    mpjve,
    o_head,
    o_root,
    orientation_error,
    pa_mpjpe,
    t_head,
    t_root,
    translation_error,
    zero_initial_head_xy,
)
from egoego_lib.geometry import axis_angle_to_matrix, random_rotations

SETTINGS = settings(max_examples=50, deadline=None)
seeds = st.integers(0, 2**32 - 1)


def rot_x(theta: float) -> np.ndarray:
    return axis_angle_to_matrix(np.array([theta, 0.0, 0.0]))


def rot_z(theta: float) -> np.ndarray:
    return axis_angle_to_matrix(np.array([0.0, 0.0, theta]))


def random_motion(rng: np.random.Generator, T: int = 12, spread: float = 0.3):
    """A body moving plausibly: random local rotations near identity, FK of the canonical skeleton."""
    aa = rng.normal(scale=spread, size=(T, NUM_JOINTS, 3))
    root = np.cumsum(rng.normal(scale=0.02, size=(T, 3)), axis=0) + np.array([0.5, -1.0, 0.9])
    joints, rotations = forward_kinematics(axis_angle_to_matrix(aa), root)
    return joints, rotations


def static_body(T: int, height: float = 0.0) -> np.ndarray:
    """(T, 22, 3) with every joint at the origin lifted to ``height`` (only the foot joints matter for FS)."""
    j = np.zeros((T, NUM_JOINTS, 3))
    j[..., 2] = height
    return j


# --- O_head / O_root ---------------------------------------------------------------------------
def test_orientation_error_of_a_quarter_turn_is_two():
    R_pred = np.stack([rot_z(np.pi / 2)] * 5)
    R_gt = np.broadcast_to(np.eye(3), (5, 3, 3))
    assert o_head(R_pred, R_gt) == pytest.approx(2.0, abs=1e-12)


def test_orientation_error_of_a_half_turn_is_two_sqrt_two():
    assert orientation_error(rot_x(np.pi)[None], np.eye(3)[None]) == pytest.approx(2 * np.sqrt(2), abs=1e-12)


def test_orientation_error_averages_over_frames():
    R_pred = np.stack([np.eye(3), rot_z(np.pi / 2), rot_z(np.pi / 2), np.eye(3)])
    R_gt = np.broadcast_to(np.eye(3), (4, 3, 3))
    assert o_root(R_pred, R_gt) == pytest.approx(1.0, abs=1e-12)


@SETTINGS
@given(seed=seeds, T=st.integers(1, 6))
def test_orientation_error_matches_half_angle_formula(seed, T):
    rng = np.random.default_rng(seed)
    R_gt = random_rotations(T, rng)
    theta = rng.uniform(0, np.pi, T)
    axis = rng.normal(size=(T, 3))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    R_pred = axis_angle_to_matrix(axis * theta[:, None]) @ R_gt
    expected = np.mean(2 * np.sqrt(2) * np.abs(np.sin(theta / 2)))
    assert orientation_error(R_pred, R_gt) == pytest.approx(expected, abs=1e-9)
    # right-multiplying both by the same rotation does not change R_pred R_gtᵀ
    X = random_rotations(1, rng)[0]
    assert orientation_error(R_pred @ X, R_gt @ X) == pytest.approx(expected, abs=1e-9)


# --- T_head / T_root ---------------------------------------------------------------------------
def test_translation_error_of_a_constant_offset():
    rng = np.random.default_rng(0)
    p_gt = rng.normal(size=(7, 3))
    offset = np.array([0.03, -0.04, 0.0])  # 5 cm
    assert t_head(p_gt + offset, p_gt) == pytest.approx(50.0, abs=1e-9)
    assert t_root(p_gt, p_gt + offset) == pytest.approx(50.0, abs=1e-9)


def test_translation_error_is_a_mean_of_norms_not_a_norm_of_means():
    p_gt = np.zeros((2, 3))
    p_pred = np.array([[0.1, 0.0, 0.0], [-0.1, 0.0, 0.0]])  # the mean offset is zero
    assert translation_error(p_pred, p_gt) == pytest.approx(100.0, abs=1e-9)


# --- MPJPE / PA-MPJPE --------------------------------------------------------------------------
@SETTINGS
@given(seed=seeds)
def test_mpjpe_ignores_a_per_frame_root_translation(seed):
    rng = np.random.default_rng(seed)
    j_gt, _ = random_motion(rng)
    shift = rng.normal(size=(len(j_gt), 1, 3))
    assert mpjpe(j_gt + shift, j_gt) == pytest.approx(0.0, abs=1e-9)


def test_mpjpe_of_one_displaced_joint():
    rng = np.random.default_rng(1)
    j_gt, _ = random_motion(rng)
    j_pred = j_gt.copy()
    j_pred[:, HEAD] += np.array([0.0, 0.0, 0.22])  # 220 mm on 1 of 22 joints
    assert mpjpe(j_pred, j_gt) == pytest.approx(10.0, abs=1e-9)


def test_mpjpe_is_root_relative_so_a_displaced_root_moves_the_others():
    rng = np.random.default_rng(2)
    j_gt, _ = random_motion(rng)
    j_pred = j_gt.copy()
    j_pred[:, 0] += np.array([0.11, 0.0, 0.0])  # every other joint is now 110 mm off, relative to the root
    assert mpjpe(j_pred, j_gt) == pytest.approx(110.0 * 21 / 22, abs=1e-9)


@SETTINGS
@given(seed=seeds, scale=st.floats(0.2, 5.0))
def test_pa_mpjpe_is_zero_for_a_similarity_transformed_copy(seed, scale):
    rng = np.random.default_rng(seed)
    j_gt, _ = random_motion(rng, T=4)
    R = random_rotations(len(j_gt), rng)
    t = rng.normal(size=(len(j_gt), 1, 3))
    j_pred = scale * np.einsum("tij,tkj->tki", R, j_gt) + t
    assert pa_mpjpe(j_pred, j_gt) == pytest.approx(0.0, abs=1e-7)


@SETTINGS
@given(seed=seeds, scale=st.floats(0.2, 5.0))
def test_pa_mpjpe_is_invariant_to_a_similarity_of_the_prediction(seed, scale):
    rng = np.random.default_rng(seed)
    j_gt, _ = random_motion(rng, T=4)
    j_pred = j_gt + rng.normal(scale=0.05, size=j_gt.shape)
    R = random_rotations(1, rng)[0]
    t = rng.normal(size=3)
    base = pa_mpjpe(j_pred, j_gt)
    assert base > 1.0  # 5 cm of noise does not align away
    assert pa_mpjpe(scale * j_pred @ R.T + t, j_gt) == pytest.approx(base, rel=1e-7)


def test_pa_mpjpe_of_noise_on_one_frame():
    rng = np.random.default_rng(3)
    j_gt, _ = random_motion(rng, T=3)
    j_pred = j_gt.copy()
    j_pred[1] += rng.normal(scale=0.05, size=(NUM_JOINTS, 3))
    per_frame = [pa_mpjpe(j_pred[t : t + 1], j_gt[t : t + 1]) for t in range(3)]
    assert per_frame[0] == pytest.approx(0.0, abs=1e-7)
    assert per_frame[1] > 1.0
    assert pa_mpjpe(j_pred, j_gt) == pytest.approx(np.mean(per_frame), rel=1e-9)


# --- Accel -------------------------------------------------------------------------------------
@SETTINGS
@given(seed=seeds, T=st.integers(3, 20))
def test_accel_of_constant_velocity_is_zero(seed, T):
    rng = np.random.default_rng(seed)
    x0 = rng.normal(size=(1, NUM_JOINTS, 3))
    v = rng.normal(size=(1, NUM_JOINTS, 3))
    j = x0 + np.arange(T)[:, None, None] * v
    assert accel(j) == pytest.approx(0.0, abs=1e-9)


def test_accel_of_a_parabola():
    T = 10
    t = np.arange(T, dtype=np.float64)
    a = np.linspace(0.001, 0.022, NUM_JOINTS)  # m/frame², one per joint
    j = np.zeros((T, NUM_JOINTS, 3))
    j[..., 2] = 0.5 * a[None, :] * t[:, None] ** 2 + 0.3 * t[:, None]  # velocity does not matter
    # second difference of a t²/2 is a, at every frame; mean over joints, × 1000
    assert accel(j) == pytest.approx(a.mean() * 1000, rel=1e-9)


def test_accel_uses_the_norm_of_the_3d_second_difference():
    j = np.zeros((3, NUM_JOINTS, 3))
    j[1] = np.array([0.0, 0.003, 0.004])  # second difference (-0.006, -0.008): norm 0.01 m
    assert accel(j * -1.0) == pytest.approx(accel(j))
    assert accel(j) == pytest.approx(10.0, rel=1e-12)


def test_accel_error_of_a_drifting_copy_is_zero_and_of_a_parabola_is_its_curvature():
    rng = np.random.default_rng(4)
    j_gt, _ = random_motion(rng)
    t = np.arange(len(j_gt), dtype=np.float64)[:, None, None]
    drift = np.array([0.01, 0.0, -0.02]) * t + 0.3
    assert accel_error(j_gt + drift, j_gt) == pytest.approx(0.0, abs=1e-9)
    curve = 0.5 * np.array([0.0, 0.004, 0.0]) * t**2
    assert accel_error(j_gt + curve, j_gt) == pytest.approx(4.0, rel=1e-9)
    assert accel(j_gt + curve) != pytest.approx(4.0, rel=1e-3)  # the own acceleration differs


# --- foot skating ------------------------------------------------------------------------------
@pytest.mark.parametrize("T", [2, 5, 30])
def test_foot_skating_of_a_foot_sliding_on_the_floor(T):
    speed = 0.01  # m/frame along x
    j = static_body(T)
    j[:, :, 0] = speed * np.arange(T)[:, None]
    assert foot_skating(j) == pytest.approx(speed * (T - 1) / T * 1000, rel=1e-12)


def test_foot_skating_above_the_thresholds_is_zero():
    T = 8
    j = static_body(T, height=ANKLE_HEIGHT_THRESHOLD)  # h < H is strict
    j[:, :, 0] = 0.05 * np.arange(T)[:, None]
    assert foot_skating(j) == 0.0


def test_foot_skating_height_weight_and_per_joint_thresholds():
    T = 6
    h = 0.05  # below the ankle threshold, above the toe threshold
    j = static_body(T, height=h)
    j[:, :, 1] = 0.02 * np.arange(T)[:, None]  # sliding along y
    weight = 2 - 2 ** (h / ANKLE_HEIGHT_THRESHOLD)
    ankle = 0.02 * (T - 1) / T * 1000 * weight
    assert foot_skating(j) == pytest.approx((ankle + 0 + ankle + 0) / 4, rel=1e-12)
    assert TOE_HEIGHT_THRESHOLD < h < ANKLE_HEIGHT_THRESHOLD


def test_foot_skating_below_the_floor_weighs_more_and_follows_floor_height():
    T = 4
    floor = 1.3
    j = static_body(T, height=floor - TOE_HEIGHT_THRESHOLD)  # toes at h = -H_toe: weight 1.5
    j[:, :, 0] = 0.01 * np.arange(T)[:, None]
    ankle_w = 2 - 2 ** (-TOE_HEIGHT_THRESHOLD / ANKLE_HEIGHT_THRESHOLD)
    base = 0.01 * (T - 1) / T * 1000
    expected = (2 * base * ankle_w + 2 * base * 1.5) / 4
    assert foot_skating(j, floor_height=floor) == pytest.approx(expected, rel=1e-12)
    assert foot_skating(j) == 0.0  # the same motion 1.26 m above the default floor


def test_foot_skating_reads_only_the_four_foot_joints_and_the_height_at_frame_t():
    T = 3
    j = static_body(T, height=2.0)
    others = [k for k in range(NUM_JOINTS) if k not in FOOT_JOINTS]
    j[:, others, 2] = 0.0  # non-foot joints on the floor, sliding fast
    j[:, others, 0] = np.arange(T)[:, None]
    assert foot_skating(j) == 0.0
    # one ankle on the floor at frame 0 only, then lifted: slide 0 -> 1 still counts (uses h_t)
    j[0, LEFT_ANKLE, 2] = 0.0
    j[1, LEFT_ANKLE, :] = [0.03, 0.04, 2.0]
    assert foot_skating(j) == pytest.approx(0.05 / T * 1000 / 4, rel=1e-12)
    j[0, RIGHT_ANKLE, 2] = 0.0  # a foot at rest on the floor adds nothing
    assert foot_skating(j) == pytest.approx(0.05 / T * 1000 / 4, rel=1e-12)


# --- MPJVE, Jitter, APD ------------------------------------------------------------------------
def test_mpjve_of_an_offset_is_zero_and_of_a_drift_is_its_speed():
    rng = np.random.default_rng(5)
    j_gt, _ = random_motion(rng)
    assert mpjve(j_gt + 0.4, j_gt) == pytest.approx(0.0, abs=1e-9)
    t = np.arange(len(j_gt), dtype=np.float64)[:, None, None]
    drift = np.array([0.0, 0.003, 0.004]) * t  # 5 mm/frame
    assert mpjve(j_gt + drift, j_gt, fps=30) == pytest.approx(5.0 * 30, rel=1e-9)  # mm/s
    assert mpjve(j_gt + drift, j_gt, fps=60) == pytest.approx(5.0 * 60, rel=1e-9)


def test_jitter_of_a_quadratic_is_zero_and_of_a_cubic_is_six_c_fps_cubed():
    T = 9
    t = np.arange(T, dtype=np.float64)[:, None, None]
    quad = 0.01 * t**2 + 0.2 * t + 1.0 + np.zeros((1, NUM_JOINTS, 3))
    assert jitter(quad) == pytest.approx(0.0, abs=1e-6)
    c = 1e-4
    cubic = np.zeros((T, NUM_JOINTS, 3))
    cubic[..., 0] = c * t[..., 0] ** 3
    assert jitter(cubic, fps=30) == pytest.approx(6 * c * 30**3, rel=1e-9)  # m/s³
    assert jitter(cubic, fps=60) == pytest.approx(6 * c * 60**3, rel=1e-9)


def test_apd():
    rng = np.random.default_rng(6)
    j, _ = random_motion(rng, T=5)
    assert apd(np.stack([j, j, j])) == pytest.approx(0.0, abs=1e-12)
    d = np.array([0.0, 0.06, 0.08])  # 100 mm
    assert apd(np.stack([j, j + d])) == pytest.approx(100.0, rel=1e-9)
    # pairs (0,1), (0,2), (1,2) are 100, 200, 100 mm apart
    assert apd(np.stack([j, j + d, j + 2 * d])) == pytest.approx(400.0 / 3, rel=1e-9)
    with pytest.raises(ValueError, match="at least 2 samples"):
        apd(j[None])


# --- rotation errors ---------------------------------------------------------------------------
def test_mpjre_of_one_rotated_joint_in_degrees():
    T, theta = 3, 0.3
    gt = np.broadcast_to(np.eye(3), (T, NUM_JOINTS, 3, 3)).copy()
    pred = gt.copy()
    pred[:, 5] = rot_x(theta)
    # one of 21 joints x 3 components differs by theta
    assert mpjre(pred, gt) == pytest.approx(np.degrees(theta) / 63, rel=1e-9)
    assert mpjre(pred, gt, include_root=True) == pytest.approx(np.degrees(theta) / 66, rel=1e-9)
    root_only = gt.copy()
    root_only[:, 0] = rot_x(theta)
    assert mpjre(root_only, gt) == pytest.approx(0.0, abs=1e-12)


def test_mpjre_wraps_component_differences_to_pi():
    gt = np.broadcast_to(np.eye(3), (1, NUM_JOINTS, 3, 3)).copy()
    pred = gt.copy()
    gt[:, 3] = rot_x(np.pi - 0.1)  # axis-angle (π - 0.1, 0, 0)
    pred[:, 3] = rot_x(-(np.pi - 0.1))  # axis-angle (-(π - 0.1), 0, 0): raw difference 2π - 0.2
    assert mpjre(pred, gt) == pytest.approx(np.degrees(0.2) / 63, rel=1e-9)


def test_mean_joint_angle_error_is_geodesic():
    gt = np.broadcast_to(np.eye(3), (2, NUM_JOINTS, 3, 3)).copy()
    pred = gt.copy()
    pred[:, 7] = axis_angle_to_matrix(np.array([0.2, -0.3, 0.1]))
    expected = np.degrees(np.linalg.norm([0.2, -0.3, 0.1])) / NUM_JOINTS
    assert mean_joint_angle_error(pred, gt) == pytest.approx(expected, rel=1e-9)


# --- evaluate_motion ---------------------------------------------------------------------------
def test_evaluate_motion_of_ground_truth_against_itself():
    rng = np.random.default_rng(7)
    j, R = random_motion(rng)
    m = evaluate_motion(j, R, j, R)
    assert set(PAPER_METRICS) <= set(m)
    assert {"Accel_err", "PA-MPJPE", "MPJVE", "Jitter", "T_root", "O_root"} <= set(m)
    assert all(isinstance(v, float) for v in m.values())
    for key in ("O_head", "T_head", "MPJPE", "Accel_err", "PA-MPJPE", "MPJVE", "T_root", "O_root", "MPJRE"):
        assert m[key] == pytest.approx(0.0, abs=1e-6), key
    assert m["Accel"] == pytest.approx(m["Accel_gt"]) and m["Accel"] > 0
    assert m["FS"] == pytest.approx(m["FS_gt"])


def test_evaluate_motion_zeroes_each_initial_head_xy_separately():
    rng = np.random.default_rng(8)
    j, R = random_motion(rng)
    moved = j + np.array([3.0, -2.0, 0.0])  # a horizontal shift is removed by the preprocessing
    m = evaluate_motion(moved, R, j, R)
    assert m["T_head"] == pytest.approx(0.0, abs=1e-9)
    assert m["T_root"] == pytest.approx(0.0, abs=1e-9)
    lifted = j + np.array([0.0, 0.0, 0.07])  # a vertical one is not
    m = evaluate_motion(lifted, R, j, R)
    assert m["T_head"] == pytest.approx(70.0, rel=1e-9)
    assert m["MPJPE"] == pytest.approx(0.0, abs=1e-9)
    # FS of the prediction uses its own floor estimate
    assert evaluate_motion(lifted, R, j, R, floor_height_pred=0.07)["FS"] == pytest.approx(m["FS_gt"])


def test_evaluate_motion_matches_the_single_metrics():
    rng = np.random.default_rng(9)
    j_gt, R_gt = random_motion(rng)
    j_pred, R_pred = random_motion(rng)
    m = evaluate_motion(j_pred, R_pred, j_gt, R_gt)
    jp, jg = zero_initial_head_xy(j_pred), zero_initial_head_xy(j_gt)
    assert m["O_head"] == pytest.approx(o_head(R_pred[:, HEAD], R_gt[:, HEAD]))
    assert m["T_head"] == pytest.approx(t_head(jp[:, HEAD], jg[:, HEAD]))
    assert m["T_head"] != pytest.approx(t_head(j_pred[:, HEAD], j_gt[:, HEAD]))
    assert m["MPJPE"] == pytest.approx(mpjpe(j_pred, j_gt))  # root-relative: the shift does not matter
    assert m["Accel"] == pytest.approx(accel(j_pred))
    assert m["FS"] == pytest.approx(foot_skating(jp))
    assert m["MPJRE"] == pytest.approx(mpjre(global_to_local(R_pred), global_to_local(R_gt)))


def test_zero_initial_head_xy_and_head_track():
    rng = np.random.default_rng(10)
    j, R = random_motion(rng)
    z = zero_initial_head_xy(j)
    assert np.allclose(z[0, HEAD, :2], 0.0)
    assert np.allclose(z[..., 2], j[..., 2])
    assert np.allclose(np.diff(z, axis=0), np.diff(j, axis=0))
    head = evaluate_head_track(j[:, HEAD] + np.array([1.0, 2.0, 0.0]), R[:, HEAD], j[:, HEAD], R[:, HEAD])
    assert head == pytest.approx({"O_head": 0.0, "T_head": 0.0}, abs=1e-9)


# --- validation --------------------------------------------------------------------------------
def test_bad_inputs_raise_clear_errors():
    rng = np.random.default_rng(11)
    j, R = random_motion(rng, T=5)
    bad = j.copy()
    bad[2, 3, 1] = np.nan
    with pytest.raises(ValueError, match="NaN/Inf"):
        mpjpe(bad, j)
    with pytest.raises(ValueError, match="j_gt"):
        mpjpe(j, j[:, :21])
    with pytest.raises(ValueError, match="expected shape"):
        accel(j[:, :, :2])
    with pytest.raises(ValueError, match="at least 3"):
        accel(j[:2])
    with pytest.raises(ValueError, match="at least 4"):
        jitter(j[:3])
    with pytest.raises(ValueError, match="at least 2"):
        foot_skating(j[:1])
    with pytest.raises(ValueError, match="at least 1"):
        t_head(np.zeros((0, 3)), np.zeros((0, 3)))
    with pytest.raises(ValueError, match="not rotation"):
        o_head(2.0 * R[:, HEAD], R[:, HEAD])
    with pytest.raises(ValueError, match="reflection"):
        o_head(-R[:, HEAD], R[:, HEAD])
    with pytest.raises(ValueError, match="fps"):
        mpjve(j, j, fps=0.0)
    with pytest.raises(ValueError, match="pred_rot"):
        evaluate_motion(j, R[:4], j, R)


def test_metrics_accept_float32_and_skeleton_motion_is_plausible():
    rng = np.random.default_rng(12)
    j, R = random_motion(rng)
    j32, R32 = j.astype(np.float32), R.astype(np.float32)
    m64, m32 = evaluate_motion(j, R, j + 0.01, R), evaluate_motion(j32, R32, j32 + 0.01, R32)
    for key, value in m64.items():
        assert m32[key] == pytest.approx(value, rel=1e-3, abs=1e-3), key
    # the helper motion is a real body: its bone lengths are the skeleton's
    assert np.allclose(
        np.linalg.norm(j[:, HEAD] - j[:, 12], axis=-1), canonical_skeleton().bone_lengths[HEAD]
    )


def test_the_equivalent_angle_inverts_the_orientation_error_of_a_constant_rotation():
    from egoego_lib.eval.metrics import orientation_error, orientation_error_angle_deg
    from egoego_lib.geometry.gravity import yaw_rotation

    for deg in (0.0, 15.0, 90.0, 124.0, 180.0):
        R = np.broadcast_to(yaw_rotation(np.radians(deg)), (5, 3, 3))
        o = orientation_error(R, np.broadcast_to(np.eye(3), (5, 3, 3)))
        assert orientation_error_angle_deg(o) == pytest.approx(deg, abs=1e-4)
    assert orientation_error_angle_deg(2.83) == 180.0  # rounding above 2√2 reads a half turn
