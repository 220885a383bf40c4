"""Foot locking: resting feet are held still by two-bone IK; the upper body, the bone lengths and FK
consistency are kept."""

from __future__ import annotations

import numpy as np
import pytest

from egoego_lib.body import canonical_skeleton
from egoego_lib.body.kinematics import joints_from_global
from egoego_lib.eval.metrics import foot_skating, release_floor_height
from egoego_lib.geometry.rotations import axis_angle_to_matrix
from egoego_lib.motion import load_clips
from egoego_lib.motion.foot_lock import contact_targets, foot_lock


@pytest.fixture(scope="module")
def walk():
    c = next(c for c in load_clips("data_tiny") if c.name == "humanoid3d_walk")
    return c.joints.astype(np.float64)[:150], c.rotations.astype(np.float64)[:150]


def _skating_legs(walk, amplitude=0.015):
    """The walk with its legs swinging forward and back a little (stance feet slide ~0.2 m/s, under the
    lock's speed threshold), FK-consistent."""
    j, R = walk
    R = R.copy()
    t = np.arange(len(j))
    wobble = axis_angle_to_matrix(np.stack([amplitude * np.sin(t / 2.0), 0 * t, 0 * t], -1))
    for hip in (1, 2):
        R[:, hip] = wobble @ R[:, hip]
        for child in {1: (4, 7, 10), 2: (5, 8, 11)}[hip]:
            R[:, child] = wobble @ R[:, child]
    return joints_from_global(R, j[:, 0]), R


def _fs(j):
    return foot_skating(j, release_floor_height(j))


def test_lock_removes_sliding_and_keeps_the_body(walk):
    j, R = _skating_legs(walk)
    out, R2, contact = foot_lock(j, R)
    assert contact.any(axis=0).all()  # both ankles and toes rest at some point
    # the added sliding is gone: below the original walk's own foot skating (5.3 mm: its feet roll)
    assert _fs(out) < 0.85 * _fs(walk[0]) < _fs(j)
    upper = [0, 3, 6, 9, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21]
    np.testing.assert_allclose(out[:, upper], j[:, upper], atol=1e-9)  # only the legs move
    np.testing.assert_allclose(joints_from_global(R2, out[:, 0]), out, atol=1e-9)  # FK-consistent
    skel = canonical_skeleton()
    for c in (4, 5, 7, 8, 10, 11):
        lengths = np.linalg.norm(out[:, c] - out[:, skel.parents[c]], axis=-1)
        np.testing.assert_allclose(lengths, skel.bone_lengths[c], atol=1e-6)


def test_contact_targets_hold_the_median_position(walk):
    j, _ = walk
    target, weight, contact = contact_targets(j)
    k = 0  # left ankle
    runs = np.flatnonzero(np.diff(np.concatenate([[0], contact[:, k].astype(int), [0]])))
    a, b = runs[0], runs[1]
    np.testing.assert_allclose(target[a:b, k, :2], np.median(j[a:b, 7, :2], axis=0)[None].repeat(b - a, 0))
    assert (weight[a:b, k] == 1.0).all()
    assert ((weight >= 0) & (weight <= 1)).all()


def test_a_body_in_the_air_is_left_alone(walk):
    j, R = walk
    flying = j + np.array([0.0, 0.0, 1.5])
    flying[:, :, :2] += np.arange(len(j))[:, None, None] * 0.05  # and fast: no joint rests
    out, _, contact = foot_lock(flying, R)
    assert not contact.any()
    np.testing.assert_allclose(out, flying, atol=1e-6)
