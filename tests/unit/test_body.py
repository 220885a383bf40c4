"""Property tests of egoego_lib.body: kinematics, the 198-d vector, canonicalization and normalization."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from egoego_lib.body import (
    MinMaxNormalizer,
    canonical_skeleton,
    canonicalize,
    forward_kinematics,
    from_pose_vector,
    global_to_local,
    head_condition_mask,
    joints_from_global,
    local_to_global,
    to_pose_vector,
)
from egoego_lib.conventions import (
    HEAD,
    HEAD_POS_SLICE,
    HEAD_ROT6D_SLICE,
    LEFT_TOE,
    NUM_JOINTS,
    PARENTS,
    POS_DIMS,
    POSE_DIMS,
    R_WORLD_REST,
    RIGHT_TOE,
)
from egoego_lib.geometry import matrix_to_rot6d, random_rotations

SETTINGS = settings(max_examples=50, deadline=None)
seeds = st.integers(0, 2**32 - 1)
batch_shapes = st.lists(st.integers(1, 3), min_size=0, max_size=2).map(tuple)
dtypes = st.sampled_from([np.float32, np.float64])
SKEL = canonical_skeleton()


def random_local(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    n = int(np.prod(shape, dtype=int)) * NUM_JOINTS
    return random_rotations(n, rng).reshape(*shape, NUM_JOINTS, 3, 3)


def random_motion(rng: np.random.Generator, T: int):
    """(joints, global rotations) of the canonical body with random poses and a random root path."""
    root = rng.normal(size=(T, 3)) + np.array([0.0, 0.0, 1.0])
    return forward_kinematics(random_local(rng, (T,)), root)


# --- kinematics ----------------------------------------------------------------------------------
@SETTINGS
@given(seed=seeds, shape=batch_shapes, dtype=dtypes)
def test_fk_ik_round_trip(seed, shape, dtype):
    rng = np.random.default_rng(seed)
    local = random_local(rng, shape).astype(dtype)
    glob = local_to_global(local)
    assert glob.shape == (*shape, NUM_JOINTS, 3, 3)
    atol = 1e-5 if dtype == np.float32 else 1e-10
    assert np.allclose(global_to_local(glob), local, atol=atol)
    assert np.allclose(local_to_global(global_to_local(glob)), glob, atol=atol)
    assert np.allclose(glob[..., 0, :, :], local[..., 0, :, :])  # root local = global


@SETTINGS
@given(seed=seeds, shape=batch_shapes)
def test_global_rotation_is_the_parent_chain_product(seed, shape):
    local = random_local(np.random.default_rng(seed), shape)
    glob = local_to_global(local)
    j = HEAD
    chain = np.broadcast_to(np.eye(3), (*shape, 3, 3))
    path = []
    while j >= 0:
        path.append(j)
        j = PARENTS[j]
    for k in reversed(path):  # pelvis first
        chain = chain @ local[..., k, :, :]
    assert np.allclose(glob[..., HEAD, :, :], chain, atol=1e-10)


def test_rest_pose_world_is_the_fk_of_the_rest_rotations():
    joints, rot = SKEL.rest_pose_world()
    assert np.allclose(rot, R_WORLD_REST)
    assert min(joints[LEFT_TOE, 2], joints[RIGHT_TOE, 2]) == pytest.approx(0.0, abs=1e-12)
    assert np.allclose(joints_from_global(rot, joints[0]), joints, atol=1e-12)
    # from the unshifted model-frame root the rest pose differs only by the floor shift
    unshifted = joints_from_global(rot, R_WORLD_REST @ SKEL.rest_joints[0])
    shift = unshifted - joints
    assert np.allclose(shift[..., :2], 0.0, atol=1e-12)
    assert np.allclose(shift[..., 2], shift[0, 2])
    assert np.allclose(unshifted, SKEL.rest_joints @ R_WORLD_REST.T, atol=1e-12)
    # standing upright: the head is the skeleton's head height above the toes
    assert joints[HEAD, 2] == pytest.approx(SKEL.head_height, abs=1e-12)


@SETTINGS
@given(seed=seeds, shape=batch_shapes)
def test_fk_preserves_bone_lengths_and_places_the_root(seed, shape):
    rng = np.random.default_rng(seed)
    root = rng.normal(size=(*shape, 3))
    joints, glob = forward_kinematics(random_local(rng, shape), root)
    assert joints.shape == (*shape, NUM_JOINTS, 3)
    assert np.allclose(joints[..., 0, :], root)
    for j, p in enumerate(PARENTS):
        if p >= 0:
            length = np.linalg.norm(joints[..., j, :] - joints[..., p, :], axis=-1)
            assert np.allclose(length, SKEL.bone_lengths[j], atol=1e-10)
    # and the offset of each bone is the parent's rotation applied to the rest offset
    off = joints[..., 4, :] - joints[..., 1, :]
    assert np.allclose(off, np.einsum("...ij,j->...i", glob[..., 1, :, :], SKEL.offsets[4]))


def test_joints_from_global_rejects_a_mismatched_root():
    with pytest.raises(ValueError, match="root_world"):
        joints_from_global(np.broadcast_to(np.eye(3), (4, NUM_JOINTS, 3, 3)), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="local_rot"):
        local_to_global(np.zeros((4, 21, 3, 3)))


# --- 198-d pose vector ---------------------------------------------------------------------------
@SETTINGS
@given(seed=seeds, shape=batch_shapes)
def test_pose_vector_round_trip_and_layout(seed, shape):
    rng = np.random.default_rng(seed)
    joints = rng.normal(size=(*shape, NUM_JOINTS, 3))
    rot = random_local(rng, shape)
    x = to_pose_vector(joints, rot)
    assert x.shape == (*shape, POSE_DIMS)
    assert np.array_equal(x[..., HEAD_POS_SLICE], joints[..., HEAD, :])
    assert np.allclose(x[..., HEAD_ROT6D_SLICE], matrix_to_rot6d(rot[..., HEAD, :, :]))
    j2, r2 = from_pose_vector(x)
    assert np.allclose(j2, joints) and np.allclose(r2, rot, atol=1e-10)


def test_head_condition_mask_selects_the_nine_head_dims():
    m = head_condition_mask()
    assert m.shape == (POSE_DIMS,) and m.sum() == 9
    assert np.flatnonzero(m).tolist() == [45, 46, 47, *range(156, 162)]


def test_pose_vector_rejects_bad_shapes():
    with pytest.raises(ValueError, match="expected joints"):
        to_pose_vector(np.zeros((5, 22, 3)), np.zeros((4, 22, 3, 3)))
    with pytest.raises(ValueError, match="198"):
        from_pose_vector(np.zeros((5, 197)))


# --- canonicalization ----------------------------------------------------------------------------
@SETTINGS
@given(seed=seeds, T=st.integers(1, 6))
def test_canonicalize_then_invert_round_trip(seed, T):
    joints, rot = random_motion(np.random.default_rng(seed), T)
    assume(np.hypot(*(rot[0, HEAD] @ [1.0, 0.0, 0.0])[:2]) > 1e-3)  # the head's +x is not vertical
    cj, cr, frame = canonicalize(joints, rot)
    back_j, back_r = frame.invert(cj, cr)
    assert np.allclose(back_j, joints, atol=1e-10) and np.allclose(back_r, rot, atol=1e-10)
    assert np.allclose(frame.apply_points(joints), cj) and np.allclose(frame.apply_rotations(rot), cr)


@SETTINGS
@given(seed=seeds, T=st.integers(1, 6))
def test_canonical_window_starts_at_the_origin_facing_plus_x(seed, T):
    joints, rot = random_motion(np.random.default_rng(seed), T)
    assume(np.hypot(*(rot[0, HEAD] @ [1.0, 0.0, 0.0])[:2]) > 1e-3)
    cj, cr, frame = canonicalize(joints, rot)
    assert np.allclose(cj[0, HEAD, :2], 0.0, atol=1e-10)
    assert np.allclose(cj[..., 2], joints[..., 2], atol=1e-10)  # heights (the floor) unchanged
    assert frame.offset[2] == 0.0
    head_x = cr[0, HEAD] @ [1.0, 0.0, 0.0]
    assert head_x[1] == pytest.approx(0.0, abs=1e-10)
    assert head_x[0] > 0
    # the canonical motion is still a body: FK of its rotations from its root gives its joints
    assert np.allclose(joints_from_global(cr, cj[:, 0]), cj, atol=1e-10)
    # and canonicalizing twice changes nothing
    cj2, cr2, frame2 = canonicalize(cj, cr)
    assert np.allclose(cj2, cj, atol=1e-10) and np.allclose(cr2, cr, atol=1e-10)
    assert frame2.yaw == pytest.approx(0.0, abs=1e-10)


# --- min-max normalization -----------------------------------------------------------------------
@SETTINGS
@given(seed=seeds, n=st.integers(2, 20))
def test_min_max_normalizer_round_trip_and_range(seed, n):
    rng = np.random.default_rng(seed)
    x = rng.normal(scale=3.0, size=(n, POSE_DIMS))
    x_before = x.copy()
    norm = MinMaxNormalizer.fit(x)
    y = norm.normalize(x)
    assert y[..., :POS_DIMS].min() >= -1.0 - 1e-12 and y[..., :POS_DIMS].max() <= 1.0 + 1e-12
    assert np.allclose(y[..., :POS_DIMS].min(0), -1.0) and np.allclose(y[..., :POS_DIMS].max(0), 1.0)
    assert np.array_equal(y[..., POS_DIMS:], x[..., POS_DIMS:])  # 6D rotations are left raw
    assert np.allclose(norm.denormalize(y), x, atol=1e-10)
    other = rng.normal(size=(2, 3, POSE_DIMS))  # any leading shape
    assert np.allclose(norm.denormalize(norm.normalize(other)), other, atol=1e-10)
    assert np.array_equal(x, x_before)  # the input is not modified in place


def test_min_max_normalizer_constant_dims_stay_finite():
    x = np.zeros((4, POSE_DIMS))
    x[:, 0] = [0.0, 1.0, 2.0, 3.0]
    norm = MinMaxNormalizer.fit(x)
    y = norm.normalize(x)
    assert np.isfinite(y).all()
    assert np.allclose(y[:, 0], [-1.0, -1 / 3, 1 / 3, 1.0])
    assert np.allclose(norm.denormalize(y), x)


def test_min_max_normalizer_json_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    norm = MinMaxNormalizer.fit(rng.normal(size=(5, 3, POSE_DIMS)))
    path = tmp_path / "stats.json"
    norm.to_json(path)
    loaded = MinMaxNormalizer.from_json(path)
    assert np.array_equal(loaded.pos_min, norm.pos_min) and np.array_equal(loaded.pos_max, norm.pos_max)
    x = rng.normal(size=(7, POSE_DIMS))
    assert np.array_equal(loaded.normalize(x), norm.normalize(x))
    path.write_text('{"pos_min": [0.0], "pos_max": [1.0]}')
    with pytest.raises(ValueError, match=r"stats\.json"):
        MinMaxNormalizer.from_json(path)


def test_min_max_normalizer_rejects_empty_and_non_finite_data():
    with pytest.raises(ValueError, match="zero frames"):
        MinMaxNormalizer.fit(np.zeros((0, POSE_DIMS)))
    bad = np.zeros((3, POSE_DIMS))
    bad[1, 4] = np.inf
    with pytest.raises(ValueError, match="non-finite"):
        MinMaxNormalizer.fit(bad)
