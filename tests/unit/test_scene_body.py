"""The capsule body: points on the capsule surfaces, area, threshold rescaling, rigid motion."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from egoego_lib.body import canonical_skeleton
from egoego_lib.geometry.rotations import random_rotations
from egoego_lib.scene.body import (
    SMPL_NUM_VERTICES,
    SMPL_SURFACE_AREA,
    _segment_distance,
    capsule_body,
    capsule_segments,
)


def _rest():
    joints, rotations = canonical_skeleton().rest_pose_world()
    return joints[None], rotations[None]


def test_points_lie_on_the_union_surface_of_the_capsules():
    body = capsule_body(0.03)
    j, R = _rest()
    pts = body.world(j, R)[0]
    segs, radii = capsule_segments(j[0], R[0])
    dist = np.stack([_segment_distance(pts, a, b) - r for (a, b), r in zip(segs, radii, strict=True)], axis=1)
    # on one capsule's surface, and not inside any other
    np.testing.assert_allclose(dist.min(axis=1), 0.0, atol=1e-6)
    assert dist.min() > -1e-5


def test_body_size_matches_the_smpl_mean_body():
    body = capsule_body(0.03)
    pts = body.world(*_rest())[0]
    height = pts[:, 2].max() - pts[:, 2].min()
    assert 1.65 < height < 1.85
    assert abs(body.area - SMPL_SURFACE_AREA) / SMPL_SURFACE_AREA < 0.15
    span = pts[:, 0].max() - pts[:, 0].min()  # T-pose arm span ~ height
    assert 1.4 < span < 1.8


def test_threshold_rescales_with_point_density():
    coarse, fine = capsule_body(0.04), capsule_body(0.02)
    assert fine.num_points > 3 * coarse.num_points
    for b in (coarse, fine):
        expected = 2.0 * (b.num_points / b.area) / (SMPL_NUM_VERTICES / SMPL_SURFACE_AREA)
        assert b.penetration_threshold() == expected
    # the same physical penetration gives the same verdict: the ratio of sums equals the ratio of thresholds
    j, R = _rest()
    j = j.copy()
    j[..., 2] -= 0.05  # sink the body 5 cm into the floor
    sums = [np.maximum(-b.world(j, R)[0][:, 2], 0).sum() for b in (coarse, fine)]
    ratio = sums[1] / sums[0]
    assert abs(ratio / (fine.penetration_threshold() / coarse.penetration_threshold()) - 1) < 0.2


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**16))
def test_points_move_rigidly_with_the_body(seed):
    rng = np.random.default_rng(seed)
    body = capsule_body(0.04)
    j, R = _rest()
    G = random_rotations(1, rng)[0]
    t = rng.normal(size=3)
    moved = body.world(j @ G.T + t, np.einsum("ij,tkjl->tkil", G, R))
    np.testing.assert_allclose(moved, body.world(j, R) @ G.T + t, atol=1e-9)
