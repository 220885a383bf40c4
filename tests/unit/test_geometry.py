"""Property tests of egoego_lib.geometry: round trips, group laws and invariances over batch shapes and dtypes."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from egoego_lib.geometry import (
    Sim3,
    apply_transform,
    axis_angle_to_matrix,
    axis_angle_to_quat,
    euler_to_matrix,
    gravity_alignment,
    invert_transform,
    make_transform,
    matrix_to_axis_angle,
    matrix_to_euler,
    matrix_to_quat,
    matrix_to_rot6d,
    orthonormalize,
    quat_conjugate,
    quat_multiply,
    quat_slerp,
    quat_to_axis_angle,
    quat_to_matrix,
    random_rotations,
    relative_angle,
    rot6d_to_matrix,
    rotation_between,
    umeyama,
    wxyz_to_xyzw,
    xyzw_to_wxyz,
    yaw_of_direction,
    yaw_rotation,
)
from egoego_lib.geometry import torch_rotations as tr

SETTINGS = settings(max_examples=50, deadline=None)
seeds = st.integers(0, 2**32 - 1)
batch_shapes = st.lists(st.integers(1, 4), min_size=0, max_size=2).map(tuple)
dtypes = st.sampled_from([np.float32, np.float64])


def tol(dtype) -> float:
    return 1e-5 if dtype == np.float32 else 1e-10


def rotations(rng: np.random.Generator, shape: tuple[int, ...], dtype=np.float64) -> np.ndarray:
    n = int(np.prod(shape, dtype=int))
    return random_rotations(n, rng).reshape(*shape, 3, 3).astype(dtype)


def unit_quats(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    q = rng.normal(size=(*shape, 4))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def assert_rotation(R: np.ndarray, atol: float = 1e-9) -> None:
    R = np.asarray(R, dtype=np.float64)
    assert np.allclose(R @ np.swapaxes(R, -1, -2), np.eye(3), atol=atol)
    assert np.allclose(np.linalg.det(R), 1.0, atol=atol)


def basis(axis: str, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return {
        "X": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
        "Y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
        "Z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]),
    }[axis]


# --- 6D ------------------------------------------------------------------------------------------
@SETTINGS
@given(seed=seeds, shape=batch_shapes, dtype=dtypes)
def test_rot6d_round_trip_and_layout(seed, shape, dtype):
    R = rotations(np.random.default_rng(seed), shape, dtype)
    d6 = matrix_to_rot6d(R)
    assert d6.shape == (*shape, 6)
    assert np.array_equal(d6[..., :3], R[..., 0, :]) and np.array_equal(d6[..., 3:], R[..., 1, :])  # rows
    back = rot6d_to_matrix(d6)
    assert back.shape == (*shape, 3, 3)
    assert np.allclose(back, R, atol=tol(dtype))


@SETTINGS
@given(seed=seeds, shape=batch_shapes)
def test_rot6d_of_any_vectors_is_a_rotation_keeping_the_first_row_direction(seed, shape):
    d6 = np.random.default_rng(seed).normal(size=(*shape, 6))
    a1, a2 = d6[..., :3], d6[..., 3:]
    cos = np.abs(np.sum(a1 * a2, -1)) / (np.linalg.norm(a1, axis=-1) * np.linalg.norm(a2, axis=-1))
    assume(np.all(np.linalg.norm(a1, axis=-1) > 1e-3) and np.all(cos < 0.999))
    R = rot6d_to_matrix(d6)
    assert_rotation(R, 1e-9)
    assert np.allclose(R[..., 0, :], a1 / np.linalg.norm(a1, axis=-1, keepdims=True))


# --- quaternions ---------------------------------------------------------------------------------
@SETTINGS
@given(seed=seeds, shape=batch_shapes, dtype=dtypes)
def test_matrix_quat_round_trip_with_nonnegative_scalar(seed, shape, dtype):
    R = rotations(np.random.default_rng(seed), shape, dtype)
    q = matrix_to_quat(R)
    assert q.shape == (*shape, 4)
    assert np.allclose(np.linalg.norm(q, axis=-1), 1.0)
    assert np.all(q[..., 0] >= 0)
    assert np.allclose(quat_to_matrix(q), R, atol=tol(dtype))


@SETTINGS
@given(seed=seeds, shape=batch_shapes)
def test_quat_matrix_quat_recovers_q_up_to_sign(seed, shape):
    q = unit_quats(np.random.default_rng(seed), shape)
    assert np.allclose(quat_to_matrix(q), quat_to_matrix(-q), atol=1e-12)
    back = matrix_to_quat(quat_to_matrix(q))
    assert np.allclose(back, q * np.sign(q[..., :1]), atol=1e-9)


def test_quaternions_are_scalar_first():
    theta = 0.7
    q = np.array([np.cos(theta / 2), 0.0, 0.0, np.sin(theta / 2)])  # wxyz, about +z
    assert np.allclose(quat_to_matrix(q), basis("Z", theta))
    assert np.allclose(wxyz_to_xyzw(q), [0.0, 0.0, np.sin(theta / 2), np.cos(theta / 2)])


@SETTINGS
@given(seed=seeds, shape=batch_shapes)
def test_wxyz_xyzw_round_trip(seed, shape):
    q = np.random.default_rng(seed).normal(size=(*shape, 4))
    assert np.array_equal(xyzw_to_wxyz(wxyz_to_xyzw(q)), q)
    assert np.array_equal(wxyz_to_xyzw(q)[..., 3], q[..., 0])


@SETTINGS
@given(seed=seeds, shape=batch_shapes)
def test_quat_multiply_matches_matrix_product_and_conjugate_inverts(seed, shape):
    rng = np.random.default_rng(seed)
    a, b = unit_quats(rng, shape), unit_quats(rng, shape)
    assert np.allclose(quat_to_matrix(quat_multiply(a, b)), quat_to_matrix(a) @ quat_to_matrix(b), atol=1e-10)
    identity = np.broadcast_to([1.0, 0.0, 0.0, 0.0], (*shape, 4))
    assert np.allclose(quat_multiply(a, quat_conjugate(a)), identity, atol=1e-12)
    c = unit_quats(rng, shape)  # associativity
    assert np.allclose(
        quat_multiply(quat_multiply(a, b), c), quat_multiply(a, quat_multiply(b, c)), atol=1e-12
    )


@SETTINGS
@given(seed=seeds, shape=batch_shapes, t=st.floats(0.0, 1.0))
def test_slerp_endpoints_unit_norm_and_constant_speed(seed, shape, t):
    rng = np.random.default_rng(seed)
    a, b = unit_quats(rng, shape), unit_quats(rng, shape)
    b_near = b * np.where(np.sum(a * b, -1, keepdims=True) < 0, -1.0, 1.0)  # shorter arc
    assert np.allclose(quat_slerp(a, b, 0.0), a, atol=1e-9)
    assert np.allclose(quat_slerp(a, b, 1.0), b_near, atol=1e-9)
    s = quat_slerp(a, b, np.full(shape, t))
    assert np.allclose(np.linalg.norm(s, axis=-1), 1.0)
    Ra, Rb, Rs = quat_to_matrix(a), quat_to_matrix(b), quat_to_matrix(s)
    total = relative_angle(Ra, Rb)
    assert np.allclose(relative_angle(Ra, Rs), t * total, atol=1e-6)
    assert np.allclose(relative_angle(Rs, Rb), (1 - t) * total, atol=1e-6)


def test_slerp_of_identical_quaternions_is_that_quaternion():
    q = unit_quats(np.random.default_rng(0), (3,))
    assert np.allclose(quat_slerp(q, q, np.array([0.0, 0.3, 1.0])), q)


# --- axis-angle and euler ------------------------------------------------------------------------
@SETTINGS
@given(seed=seeds, shape=batch_shapes, dtype=dtypes)
def test_matrix_axis_angle_round_trip(seed, shape, dtype):
    R = rotations(np.random.default_rng(seed), shape, dtype)
    aa = matrix_to_axis_angle(R)
    assert aa.shape == (*shape, 3)
    assert np.all(np.linalg.norm(aa, axis=-1) <= np.pi + 1e-9)
    assert np.allclose(axis_angle_to_matrix(aa), R, atol=10 * tol(dtype))


@SETTINGS
@given(seed=seeds, shape=batch_shapes)
def test_axis_angle_round_trip_and_consistency_with_quaternions(seed, shape):
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=(*shape, 3))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    angle = rng.uniform(0.0, np.pi - 1e-3, size=(*shape, 1))
    aa = axis * angle
    R = axis_angle_to_matrix(aa)
    assert np.allclose(matrix_to_axis_angle(R), aa, atol=1e-9)
    assert np.allclose(relative_angle(R, np.eye(3)), angle[..., 0], atol=1e-6)
    q = axis_angle_to_quat(aa)
    assert np.allclose(quat_to_matrix(q), R, atol=1e-10)
    assert np.allclose(quat_to_axis_angle(q), aa, atol=1e-9)
    assert np.allclose(np.einsum("...ij,...j->...i", R, axis), axis)  # the axis is fixed


@SETTINGS
@given(
    angles=st.lists(st.floats(-np.pi, np.pi), min_size=3, max_size=3),
    order=st.sampled_from(["ZYX", "XYZ", "ZXY", "YXZ"]),
)
def test_euler_is_intrinsic_product_in_order(angles, order):
    expected = basis(order[0], angles[0]) @ basis(order[1], angles[1]) @ basis(order[2], angles[2])
    assert np.allclose(euler_to_matrix(order, np.array(angles)), expected, atol=1e-12)


def test_euler_rejects_extrinsic_orders():
    with pytest.raises(ValueError, match="intrinsic"):
        euler_to_matrix("zyx", np.zeros(3))
    with pytest.raises(ValueError, match="intrinsic"):
        matrix_to_euler("zyx", np.eye(3))


@SETTINGS
@given(
    seed=seeds,
    shape=batch_shapes,
    order=st.sampled_from(["ZYX", "XYZ", "ZXY", "YXZ", "YZX", "XZY"]),
    lock=st.booleans(),
)
def test_matrix_to_euler_inverts_euler_to_matrix(seed, shape, order, lock):
    R = rotations(np.random.default_rng(seed), shape)
    if lock:  # gimbal lock: the middle angle at +-90 degrees
        angles = matrix_to_euler(order, R)
        angles[..., 1] = np.pi / 2
        R = euler_to_matrix(order, angles)
    assert np.allclose(euler_to_matrix(order, matrix_to_euler(order, R)), R, atol=1e-9)


@SETTINGS
@given(seed=seeds, shape=batch_shapes, noise=st.floats(0.0, 0.2))
def test_orthonormalize_returns_the_rotation_it_started_near(seed, shape, noise):
    rng = np.random.default_rng(seed)
    R = rotations(rng, shape)
    M = R + noise * rng.normal(size=R.shape)
    out = orthonormalize(M)
    assert_rotation(out)
    assert np.allclose(orthonormalize(R), R, atol=1e-10)
    # the nearest rotation is at least as close to M as R is
    dist = np.linalg.norm(out - M, axis=(-2, -1))
    assert np.all(dist <= np.linalg.norm(R - M, axis=(-2, -1)) + 1e-9)


@SETTINGS
@given(seed=seeds, n=st.integers(1, 20))
def test_random_rotations_are_rotations(seed, n):
    R = random_rotations(n, np.random.default_rng(seed))
    assert R.shape == (n, 3, 3)
    assert_rotation(R)


# --- torch twins ---------------------------------------------------------------------------------
@SETTINGS
@given(seed=seeds, shape=batch_shapes, dtype=st.sampled_from([torch.float32, torch.float64]))
def test_torch_twins_agree_with_numpy(seed, shape, dtype):
    rng = np.random.default_rng(seed)
    atol = 1e-5 if dtype == torch.float32 else 1e-10
    R = rotations(rng, shape)
    Rt = torch.as_tensor(R, dtype=dtype)
    assert np.allclose(tr.matrix_to_rot6d(Rt).numpy(), matrix_to_rot6d(R), atol=atol)
    d6 = rng.normal(size=(*shape, 6))
    assert np.allclose(
        tr.rot6d_to_matrix(torch.as_tensor(d6, dtype=dtype)).numpy(), rot6d_to_matrix(d6), atol=atol
    )
    q, p = rng.normal(size=(*shape, 4)), rng.normal(size=(*shape, 4))  # unnormalised on purpose
    assert np.allclose(
        tr.quat_to_matrix(torch.as_tensor(q, dtype=dtype)).numpy(), quat_to_matrix(q), atol=atol
    )
    qt, pt = torch.as_tensor(q, dtype=dtype), torch.as_tensor(p, dtype=dtype)
    assert np.allclose(tr.quat_multiply(qt, pt).numpy(), quat_multiply(q, p), atol=10 * atol)
    axis = rng.normal(size=(*shape, 3))
    aa = axis / np.linalg.norm(axis, axis=-1, keepdims=True) * rng.uniform(0, np.pi - 1e-3, (*shape, 1))
    if shape:
        aa[..., :1, :] *= 1e-8  # some tiny angles (Taylor branch)
    q_np = axis_angle_to_quat(aa)
    assert np.all(q_np[..., 0] > 0)  # both keep w = cos(θ/2) > 0 for θ < π
    assert np.allclose(tr.axis_angle_to_quat(torch.as_tensor(aa, dtype=dtype)).numpy(), q_np, atol=atol)


def test_torch_axis_angle_to_quat_has_a_finite_gradient_at_zero():
    aa = torch.zeros(2, 3, dtype=torch.float64, requires_grad=True)
    q = tr.axis_angle_to_quat(aa)
    (q[:, 1:] * torch.tensor([1.0, 2.0, 3.0], dtype=torch.float64)).sum().backward()
    assert torch.allclose(aa.grad, torch.tensor([[0.5, 1.0, 1.5]] * 2, dtype=torch.float64))


# --- transforms and Umeyama ----------------------------------------------------------------------
@SETTINGS
@given(seed=seeds, shape=batch_shapes)
def test_make_invert_apply_transform_round_trip(seed, shape):
    rng = np.random.default_rng(seed)
    T = make_transform(rotations(rng, shape), rng.normal(size=(*shape, 3)))
    p = rng.normal(size=(*shape, 3))
    assert np.allclose(apply_transform(invert_transform(T), apply_transform(T, p)), p, atol=1e-10)
    assert np.allclose(T @ invert_transform(T), np.eye(4), atol=1e-10)


@SETTINGS
@given(seed=seeds, n=st.integers(4, 40), scale=st.floats(0.1, 10.0))
def test_umeyama_recovers_a_similarity_from_noiseless_points(seed, n, scale):
    rng = np.random.default_rng(seed)
    src = rng.normal(size=(n, 3))
    R, t = random_rotations(1, rng)[0], rng.normal(size=3) * 5
    dst = scale * src @ R.T + t
    sim = umeyama(src, dst)
    assert sim.scale == pytest.approx(scale, rel=1e-8)
    assert np.allclose(sim.R, R, atol=1e-8) and np.allclose(sim.t, t, atol=1e-7)
    assert np.allclose(sim.apply(src), dst, atol=1e-7)
    assert np.allclose(sim.inverse().apply(dst), src, atol=1e-7)
    assert np.allclose(sim.apply_rotation(np.eye(3)), R, atol=1e-8)


@SETTINGS
@given(seed=seeds, n=st.integers(4, 40), scale=st.floats(0.1, 10.0))
def test_umeyama_without_scale_is_rigid(seed, n, scale):
    rng = np.random.default_rng(seed)
    src = rng.normal(size=(n, 3))
    R, t = random_rotations(1, rng)[0], rng.normal(size=3)
    rigid = umeyama(src, src @ R.T + t, with_scale=False)
    assert rigid.scale == 1.0
    assert np.allclose(rigid.R, R, atol=1e-8) and np.allclose(rigid.t, t, atol=1e-8)
    scaled = umeyama(src, scale * src @ R.T + t, with_scale=False)
    assert scaled.scale == 1.0
    assert_rotation(scaled.R)
    assert np.allclose(scaled.R, R, atol=1e-8)  # the rotation does not depend on the scale


@SETTINGS
@given(seed=seeds)
def test_umeyama_returns_a_proper_rotation_for_mirrored_points(seed):
    rng = np.random.default_rng(seed)
    src = rng.normal(size=(10, 3))
    sim = umeyama(src, src * np.array([1.0, 1.0, -1.0]))
    assert_rotation(sim.R)


def test_umeyama_validates_its_input():
    with pytest.raises(ValueError, match="dst"):
        umeyama(np.zeros((4, 3)), np.zeros((5, 3)))
    with pytest.raises(ValueError, match="at least 2"):
        umeyama(np.zeros((1, 3)), np.zeros((1, 3)))


def test_sim3_inverse_composes_to_identity():
    rng = np.random.default_rng(1)
    sim = Sim3(2.5, random_rotations(1, rng)[0], rng.normal(size=3))
    p = rng.normal(size=(6, 3))
    assert np.allclose(sim.inverse().apply(sim.apply(p)), p)


# --- rotation_between, gravity and yaw -----------------------------------------------------------
vectors = st.lists(st.floats(-10, 10), min_size=3, max_size=3).map(np.array)


@SETTINGS
@given(a=vectors, b=vectors)
def test_rotation_between_maps_a_to_b_and_is_smallest(a, b):
    assume(np.linalg.norm(a) > 1e-3 and np.linalg.norm(b) > 1e-3)
    R = rotation_between(a, b)
    ua, ub = a / np.linalg.norm(a), b / np.linalg.norm(b)
    assert_rotation(R, 1e-9)
    assert np.allclose(R @ ua, ub, atol=1e-9)
    axis = np.cross(ua, ub)
    if np.linalg.norm(axis) > 1e-6:  # the smallest rotation turns about a × b by the angle between them
        assert np.allclose(R @ axis, axis, atol=1e-9)
        assert relative_angle(R, np.eye(3)) == pytest.approx(np.arccos(np.clip(ua @ ub, -1, 1)), abs=1e-6)


@SETTINGS
@given(seed=seeds, eps=st.sampled_from([0.0, 1e-12, 1e-9, 1e-7, 1e-5, 4e-5, 1e-3]), flip=st.booleans())
def test_rotation_between_nearly_parallel_and_antiparallel(seed, eps, flip):
    rng = np.random.default_rng(seed)
    a = rng.normal(size=3)
    a /= np.linalg.norm(a)
    perp = np.cross(a, rng.normal(size=3))
    perp /= np.linalg.norm(perp)
    b = (-a if flip else a) * np.cos(eps) + perp * np.sin(eps)
    R = rotation_between(a, b)
    assert_rotation(R, 1e-12)
    assert np.allclose(R @ a, b, atol=1e-12)


@SETTINGS
@given(seed=seeds, shape=batch_shapes)
def test_rotation_between_batches_and_broadcasts(seed, shape):
    rng = np.random.default_rng(seed)
    a, b = rng.normal(size=(*shape, 3)), rng.normal(size=3)
    if shape:
        a[..., :1, :] = -3.0 * b  # an exactly antiparallel entry in the batch
    R = rotation_between(a, b)
    assert R.shape == (*shape, 3, 3)
    ua = a / np.linalg.norm(a, axis=-1, keepdims=True)
    assert np.allclose(np.einsum("...ij,...j->...i", R, ua), np.broadcast_to(b / np.linalg.norm(b), ua.shape))


def test_rotation_between_special_cases():
    z = np.array([0.0, 0.0, 2.0])
    assert np.allclose(rotation_between(z, z), np.eye(3))
    flip = rotation_between(z, -z)
    assert_rotation(flip)
    assert np.allclose(flip @ [0, 0, 1], [0, 0, -1])
    with pytest.raises(ValueError, match="zero-length"):
        rotation_between(np.zeros(3), z)


@SETTINGS
@given(up=vectors)
def test_gravity_alignment_maps_the_estimate_to_plus_z(up):
    assume(np.linalg.norm(up) > 1e-3)
    R = gravity_alignment(up)
    assert_rotation(R)
    assert np.allclose(R @ (up / np.linalg.norm(up)), [0.0, 0.0, 1.0], atol=1e-9)


@SETTINGS
@given(yaw=st.floats(-np.pi + 1e-9, np.pi), shape=batch_shapes)
def test_yaw_rotation_and_yaw_of_direction_round_trip(yaw, shape):
    yaws = np.full(shape, yaw)
    R = yaw_rotation(yaws)
    assert R.shape == (*shape, 3, 3)
    assert_rotation(R)
    assert np.allclose(R[..., 2, :], [0.0, 0.0, 1.0])  # heights are kept
    heading = np.einsum("...ij,j->...i", R, [1.0, 0.0, 0.0])
    assert np.allclose(yaw_of_direction(heading), yaws, atol=1e-12)


@SETTINGS
@given(v=vectors)
def test_yaw_of_direction_points_plus_x_at_the_vector(v):
    assume(np.hypot(v[0], v[1]) > 1e-3)
    heading = yaw_rotation(yaw_of_direction(v)) @ [1.0, 0.0, 0.0]
    assert np.allclose(heading, np.array([v[0], v[1], 0.0]) / np.hypot(v[0], v[1]), atol=1e-12)


def test_yaw_of_a_vertical_direction_raises():
    with pytest.raises(ValueError, match="vertical"):
        yaw_of_direction(np.array([0.0, 0.0, 1.0]))
