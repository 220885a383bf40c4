"""Signed distance: the analytic box SDF by properties, the box room, and the mesh SDF against it."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from egoego_lib.scene.sdf import BoxRoomSDF, MeshSDF, box_sdf

finite = st.floats(-3.0, 3.0, allow_nan=False)
positive = st.floats(0.05, 2.0, allow_nan=False)


def _local(p: np.ndarray, c: np.ndarray, yaw: float) -> np.ndarray:
    cs, sn = np.cos(yaw), np.sin(yaw)
    d = p - c
    return np.stack([cs * d[:, 0] + sn * d[:, 1], -sn * d[:, 0] + cs * d[:, 1], d[:, 2]], axis=1)


@settings(max_examples=60, deadline=None)
@given(
    c=st.tuples(finite, finite, finite),
    h=st.tuples(positive, positive, positive),
    yaw=st.floats(-np.pi, np.pi),
    seed=st.integers(0, 2**16),
)
def test_box_sdf_matches_closest_point_and_sign(c, h, yaw, seed):
    c, h = np.array(c), np.array(h)
    p = np.random.default_rng(seed).uniform(-5, 5, (200, 3))
    d = box_sdf(p, c[None], h[None], np.array([yaw]))[:, 0]
    q = _local(p, c, yaw)
    inside = np.all(np.abs(q) < h, axis=1)
    assert np.all((d < 0) == inside)
    # outside: Euclidean distance to the clamped point; inside: distance to the nearest face
    out_ref = np.linalg.norm(q - np.clip(q, -h, h), axis=1)
    in_ref = -np.min(h - np.abs(q), axis=1)
    np.testing.assert_allclose(d, np.where(inside, in_ref, out_ref), atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(h=st.tuples(positive, positive, positive), yaw=st.floats(-np.pi, np.pi), seed=st.integers(0, 2**16))
def test_box_sdf_is_1_lipschitz_and_yaw_equivariant(h, yaw, seed):
    rng = np.random.default_rng(seed)
    h = np.array(h)
    p, q = rng.uniform(-3, 3, (2, 300, 3))
    d = lambda x, y: box_sdf(x, np.zeros((1, 3)), h[None], np.array([y]))[:, 0]  # noqa: E731
    assert np.all(np.abs(d(p, yaw) - d(q, yaw)) <= np.linalg.norm(p - q, axis=1) + 1e-9)
    cs, sn = np.cos(yaw), np.sin(yaw)
    R = np.array([[cs, -sn, 0], [sn, cs, 0], [0, 0, 1]])
    np.testing.assert_allclose(d(p @ R.T, yaw), d(p, 0.0), atol=1e-9)


def _room() -> BoxRoomSDF:
    # L-shaped room (two boxes) 2.5 m high with a table-like solid and a rotated crate
    return BoxRoomSDF(
        room_center=[[2.0, 1.5, 1.25], [1.0, 4.0, 1.25]],
        room_half=[[2.0, 1.5, 1.25], [1.0, 1.0, 1.25]],
        solid_center=[[3.0, 1.0, 0.4], [0.8, 4.2, 0.3]],
        solid_half=[[0.5, 0.3, 0.4], [0.3, 0.2, 0.3]],
        solid_yaw=[0.0, 0.7],
    )


def test_box_room_signs_and_penetration_consistency():
    sdf = _room()
    free = np.array([[1.0, 1.0, 1.0], [1.0, 4.5, 2.0], [3.0, 1.0, 1.2]])
    solid = np.array([[3.0, 1.0, 0.2], [1.0, 1.0, -0.1], [3.5, 4.0, 1.0], [1.0, 1.0, 2.6], [0.8, 4.2, 0.3]])
    assert np.all(sdf(free) > 0)
    assert np.all(sdf(solid) < 0)
    # depth below the floor and inside the table are exact
    np.testing.assert_allclose(sdf(np.array([[1.0, 1.0, -0.1], [3.0, 1.0, 0.1]])), [-0.1, -0.1], atol=1e-12)
    p = np.random.default_rng(0).uniform([-0.5, -0.5, -0.5], [4.5, 5.5, 3.0], (20000, 3))
    np.testing.assert_allclose(sdf.penetration(p), np.maximum(-sdf(p), 0.0), atol=1e-12)


def _mesh_room():
    """The same L-shaped room as triangles: inward shell (no faces where the boxes join) + outward solids."""
    import trimesh

    from egoego_lib.scene.procedural import _walls

    rects = np.array([[0.0, 0.0, 4.0, 3.0], [0.0, 3.0, 2.0, 5.0]])
    parts = []
    for a, b, n in _walls(rects):
        v = np.array([[a[0], a[1], 0], [b[0], b[1], 0], [b[0], b[1], 2.5], [a[0], a[1], 2.5]])
        f = np.array([[0, 1, 2], [0, 2, 3]])
        if np.dot(np.cross(v[1] - v[0], v[2] - v[0]), [n[0], n[1], 0]) < 0:
            f = f[:, ::-1]
        parts.append(trimesh.Trimesh(v, f, process=False))
    for z, up in ((0.0, 1.0), (2.5, -1.0)):
        for x0, y0, x1, y1 in ([0, 0, 4, 3], [0, 3, 2, 5]):
            v = np.array([[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]], float)
            f = np.array([[0, 1, 2], [0, 2, 3]]) if up > 0 else np.array([[0, 2, 1], [0, 3, 2]])
            parts.append(trimesh.Trimesh(v, f, process=False))
    for c, h, yaw in (([3.0, 1.0, 0.41], [0.5, 0.3, 0.4], 0.0), ([0.8, 4.2, 0.31], [0.3, 0.2, 0.3], 0.7)):
        box = trimesh.creation.box(extents=2 * np.array(h))
        box.apply_transform(trimesh.transformations.rotation_matrix(yaw, [0, 0, 1]))
        box.apply_translation(c)
        parts.append(box)
    mesh = trimesh.util.concatenate(parts)
    ref = BoxRoomSDF(
        room_center=[[2.0, 1.5, 1.25], [1.0, 4.0, 1.25]],
        room_half=[[2.0, 1.5, 1.25], [1.0, 1.0, 1.25]],
        solid_center=[[3.0, 1.0, 0.41], [0.8, 4.2, 0.31]],
        solid_half=[[0.5, 0.3, 0.4], [0.3, 0.2, 0.3]],
        solid_yaw=[0.0, 0.7],
    )
    return mesh, ref


@pytest.fixture(scope="module")
def mesh_and_reference():
    mesh, ref = _mesh_room()
    return MeshSDF(mesh.vertices, mesh.faces, spacing=0.02, seed=0), ref


def test_mesh_sdf_agrees_with_analytic_room(mesh_and_reference):
    sdf, ref = mesh_and_reference
    p = np.random.default_rng(1).uniform([-0.5, -0.5, -0.5], [4.5, 5.5, 3.0], (40000, 3))
    d, d_ref = sdf(p), ref(p)
    clear = np.abs(d_ref) > 0.03
    assert np.mean(np.sign(d[clear]) == np.sign(d_ref[clear])) > 0.998
    # inside matter the analytic value is exact; within 30 cm the mesh SDF is within the sample spacing
    behind = (d_ref < 0) & (d_ref > -0.3)
    assert np.percentile(np.abs(d - d_ref)[behind], 99) < 0.02
    # in free space the analytic union is exact where the room is locally convex (away from the
    # junction of its two boxes) and a lower bound elsewhere
    convex = (d_ref > 0) & (d_ref < 0.3) & (p[:, 1] < 2.0)
    assert np.percentile(np.abs(d - d_ref)[convex], 99) < 0.02
    assert np.all(d[d_ref > 0.03] > d_ref[d_ref > 0.03] - 0.2)
    # far from surfaces the coarse answer is still within the coarse voxel diagonal
    far = (p[:, 1] < 2.0) & (np.abs(d_ref) > 0.5)
    assert np.percentile(np.abs(d - d_ref)[far], 99) < 0.2


def test_mesh_sdf_penetration_matches_analytic_depth(mesh_and_reference):
    sdf, ref = mesh_and_reference
    p = np.random.default_rng(2).uniform([-0.3, -0.3, -0.3], [4.3, 5.3, 2.8], (20000, 3))
    pen, pen_ref = sdf.penetration(p), ref.penetration(p)
    assert np.all(pen >= 0)
    shallow = pen_ref < 0.15
    assert np.percentile(np.abs(pen - pen_ref)[shallow], 99.5) < 0.02
    assert abs(pen.sum() - pen_ref.sum()) / pen_ref.sum() < 0.05
