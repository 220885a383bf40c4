"""Procedural rooms: determinism, consistent geometry, walkable floor, unique textures."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from egoego_lib.scene.procedural import ProceduralSceneConfig, _floor_cells, _rect_sdf2, make_procedural_scene
from egoego_lib.scene.texture import build_atlas, pack_shelves

SMALL = ProceduralSceneConfig(atlas_size=1024, texels_per_metre=60.0)


@pytest.fixture(scope="module")
def scenes():
    return {shape: make_procedural_scene(7, replace(SMALL, shapes=(shape,))) for shape in SMALL.shapes}


def test_same_seed_same_scene_and_different_seed_differs():
    a, b, c = (
        make_procedural_scene(3, SMALL),
        make_procedural_scene(3, SMALL),
        make_procedural_scene(4, SMALL),
    )
    np.testing.assert_array_equal(a.mesh.positions, b.mesh.positions)
    np.testing.assert_array_equal(a.mesh.atlas, b.mesh.atlas)
    np.testing.assert_array_equal(a.floor.walkable, b.floor.walkable)
    assert a.mesh.positions.shape != c.mesh.positions.shape or not np.array_equal(
        a.mesh.positions, c.mesh.positions
    )
    assert not np.array_equal(a.mesh.atlas, c.mesh.atlas)


def test_every_shape_has_its_footprint_area(scenes):
    for shape, scene in scenes.items():
        assert scene.description["shape"] == shape
        rects = np.array(scene.description["footprint_rects"])
        exact = sum((x1 - x0) * (y1 - y0) for x0, y0, x1, y1 in _floor_cells(rects))
        support = scene.floor.support.sum() * scene.floor.cell**2
        assert abs(support - exact) / exact < 0.03, shape
        assert 0 < scene.floor.area < support
        assert not np.any(scene.floor.walkable & ~scene.floor.support)
        assert len(rects) == {"rectangle": 1, "l_shape": 2, "u_shape": 3}[shape]


def test_faces_wind_counterclockwise_and_face_free_space(scenes):
    for scene in scenes.values():
        m = scene.mesh
        tri = m.positions[m.faces].astype(np.float64)
        geo_n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        assert np.all(np.einsum("ij,ij->i", geo_n, m.normals[m.faces[:, 0]]) > 0)  # culling keeps the front
        np.testing.assert_allclose(np.linalg.norm(m.normals, axis=1), 1.0, atol=1e-5)
        centroid, n = tri.mean(axis=1), m.normals[m.faces[:, 0]]
        front, back = scene.sdf(centroid + 0.01 * n), scene.sdf(centroid - 0.01 * n)
        # stacked parts have faces touching other parts; nearly all faces see free space in front
        assert np.mean(front > 0) > 0.85  # faces partly covered by touching parts may have a buried centroid
        assert np.mean(back < 0) > 0.99


def test_walkable_cells_are_clear_of_walls_and_furniture(scenes):
    for scene in scenes.values():
        xy = scene.floor.cell_centers()
        assert scene.floor.contains(xy).all()
        for z in (0.3, 0.9, 1.6):
            d = scene.sdf(np.concatenate([xy, np.full((len(xy), 1), z)], axis=1))
            assert d.min() >= min(z, SMALL.furniture_margin) - 1e-9
        # and some floor close to walls is not walkable
        assert scene.floor.area < 0.9 * scene.description["floor_area_m2"]


def test_floor_points_sampled_uniformly_on_walkable_cells(scenes):
    scene = scenes["l_shape"]
    pts = scene.floor.sample(np.random.default_rng(0), 2000)
    assert scene.floor.contains(pts).all()
    assert scene.floor.on_floor(pts).all()
    rects = np.array(scene.description["footprint_rects"])
    # a cell is walkable by its centre; samples spread over the cell
    assert np.all(_rect_sdf2(pts, rects) < -SMALL.wall_margin + SMALL.grid_cell * np.sqrt(0.5))


def test_each_surface_has_its_own_texture():
    rng = np.random.default_rng(0)
    extents = np.array([[4.0, 2.5]] * 6 + [[0.5, 0.5]] * 20)
    atlas = build_atlas(rng, extents, ["wall"] * 6 + ["wood"] * 20, atlas_size=1024, texels_per_metre=100.0)
    crops = [atlas.image[c.y : c.y + c.height, c.x : c.x + c.width].astype(np.float64) for c in atlas.cells]
    # same-sized surfaces of the same material still get different textures
    for i in range(6):
        for j in range(i + 1, 6):
            a, b = crops[i].ravel() - crops[i].mean(), crops[j].ravel() - crops[j].mean()
            assert abs(a @ b) / np.sqrt((a @ a) * (b @ b)) < 0.5
    # no repetition inside a large surface: its halves are not copies of each other
    big = crops[0]
    half = big.shape[1] // 2
    left, right = big[:, :half].ravel(), big[:, half : 2 * half].ravel()
    left, right = left - left.mean(), right - right.mean()
    assert abs(left @ right) / np.sqrt((left @ left) * (right @ right)) < 0.5
    # textures are not flat: enough gradient energy for features
    assert all(np.abs(np.diff(c, axis=1)).mean() > 1.0 for c in crops)


def test_plain_walls_are_flat_and_only_walls_and_ceilings():
    extents = np.array([[4.0, 2.5]] * 8 + [[3.0, 3.0]] * 4 + [[0.5, 0.5]] * 8)
    materials = ["wall"] * 8 + ["ceiling"] * 4 + ["wood"] * 8

    def gradient(plain: float) -> np.ndarray:
        atlas = build_atlas(
            np.random.default_rng(0),
            extents,
            materials,
            atlas_size=1024,
            texels_per_metre=100.0,
            plain_walls=plain,
        )
        crops = [
            atlas.image[c.y : c.y + c.height, c.x : c.x + c.width].astype(np.float64) for c in atlas.cells
        ]
        steps = [np.abs(np.diff(c, axis=1)) for c in crops]
        return np.array([np.median(d) for d in steps]), np.array([d.mean() for d in steps])

    (_, textured), (plain, plain_mean), (some, _) = gradient(0.0), gradient(1.0), gradient(0.5)
    assert (textured > 1.0).all()
    assert (plain[:12] < 0.5).all(), "painted: the median pixel step is below half a grey level"
    assert (plain_mean[12:] > 1.0).all(), "furniture keeps its texture"
    assert 0 < (some[:12] < 0.5).sum() < 12
    default = build_atlas(
        np.random.default_rng(0), extents, materials, atlas_size=1024, texels_per_metre=100.0
    )
    off = build_atlas(
        np.random.default_rng(0), extents, materials, atlas_size=1024, texels_per_metre=100.0, plain_walls=0.0
    )
    assert np.array_equal(default.image, off.image), "0 draws nothing: textured scenes are unchanged"
    assert ProceduralSceneConfig().plain_walls == 0.8


def test_shelf_packer_places_disjoint_cells_inside_the_atlas():
    sizes = np.random.default_rng(3).integers(4, 200, (80, 2))
    cells = pack_shelves(sizes, 1024, gutter=4)
    assert cells is not None
    occ = np.zeros((1024, 1024), np.int32)
    for c, (w, h) in zip(cells, sizes, strict=True):
        assert (c.width, c.height) == (w, h)
        occ[c.y : c.y + c.height, c.x : c.x + c.width] += 1
    assert occ.max() == 1
    assert pack_shelves(np.array([[2000, 10]]), 1024, gutter=4) is None


def test_photo_textures_come_from_the_photographs_and_do_not_repeat():
    """textures="photos": walls, floors and fabric are tinted mosaics of the scikit-image photographs (their
    texture correlates with a photo's, no two surfaces or tiles alike); the room's geometry is unchanged."""
    from egoego_lib.scene.texture import PHOTOS, _mosaic, load_photo, photo_credits

    extents = np.array([[4.0, 2.5]] * 4 + [[3.0, 3.0]] * 2 + [[0.5, 0.5]] * 4)
    materials = ["wall"] * 4 + ["floor"] * 2 + ["wood"] * 4
    kw = dict(atlas_size=1024, texels_per_metre=100.0)
    photos = build_atlas(np.random.default_rng(0), extents, materials, textures="photos", **kw)
    again = build_atlas(np.random.default_rng(0), extents, materials, textures="photos", **kw)
    noise = build_atlas(np.random.default_rng(0), extents, materials, **kw)
    np.testing.assert_array_equal(photos.image, again.image)
    crops = [photos.image[c.y : c.y + c.height, c.x : c.x + c.width].astype(np.float64) for c in photos.cells]
    gray = [c.mean(-1).ravel() - c.mean() for c in crops]  # the pattern, not the tint
    for i, j in [(a, b) for a in range(4) for b in range(a + 1, 4)] + [(4, 5)]:  # same-sized surfaces
        a, b = gray[i], gray[j]
        assert abs(a @ b) / np.sqrt((a @ a) * (b @ b)) < 0.5
    assert all(np.abs(np.diff(c, axis=1)).mean() > 1.0 for c in crops)
    assert not np.array_equal(photos.image, noise.image)
    # a mosaic tile is a resized crop of the photo: its grey levels carry the brick's, not noise's, statistics
    brick = load_photo("brick")
    tile = _mosaic(np.random.default_rng(1), brick, 64, 128, 64)
    assert tile.shape == (64, 128) and not np.allclose(tile[:, :64], tile[:, 64:])  # two different tiles
    lo, hi = np.percentile(brick, [2, 98])
    assert abs(tile.mean() - (brick.mean() - lo) / (hi - lo)) < 0.1
    assert {c["licence"] for c in photo_credits()} <= {"CC0-1.0", "public domain"}
    assert len(photo_credits()) == len(PHOTOS)
    with pytest.raises(ValueError, match="no photo"):
        load_photo("lena")
    with pytest.raises(ValueError, match="textures"):
        build_atlas(np.random.default_rng(0), extents, materials, textures="marble", **kw)  # type: ignore[arg-type]
    a = make_procedural_scene(3, SMALL)
    b = make_procedural_scene(3, replace(SMALL, textures="photos"))
    np.testing.assert_array_equal(a.mesh.positions, b.mesh.positions)
    assert not np.array_equal(a.mesh.atlas, b.mesh.atlas)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_a_suite_is_rooms_joined_by_clear_corridors_one_can_walk_through(seed):
    """shape "suite": 2-3 rooms in a row and corridors between them; the walkable floor is one piece from
    the first room to the last (no furniture in a corridor), longer than its widest room."""
    from scipy import ndimage

    from egoego_lib.scene.procedural import _footprint

    cfg = replace(SMALL, shapes=("suite",))
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x5CE7E]))
    rng.integers(0, 1)  # the shape draw, as make_procedural_scene does
    rects, corridors = _footprint(rng, "suite", cfg)
    assert len(corridors) in (1, 2) and len(rects) == 2 * len(corridors) + 1
    scene = make_procedural_scene(seed, cfg)
    assert scene.summary()["shape"] == "suite"
    np.testing.assert_allclose(scene.summary()["footprint_rects"], rects, atol=1e-3)
    labels, _ = ndimage.label(scene.floor.walkable)
    sizes = np.bincount(labels.ravel())[1:]
    main = labels == 1 + int(np.argmax(sizes))
    rows, cols = np.nonzero(main)
    extent = max(np.ptp(rows), np.ptp(cols)) * scene.floor.cell
    length = max(np.ptp(rects[:, [0, 2]]), np.ptp(rects[:, [1, 3]]))
    widest = max(r[2] - r[0] for r in rects[: len(rects) - len(corridors)])
    assert extent > length - 1.2 and extent > widest + 1.0, (
        f"one walkable piece of {extent:.1f} m of {length:.1f}"
    )
    assert sizes.max() > 0.9 * sizes.sum(), "rooms cut off from each other"
    for piece in scene.summary()["furniture"]:
        xy = np.array(piece["xy"])
        inside = (corridors[:, :2] - 0.2 <= xy).all(1) & (xy <= corridors[:, 2:] + 0.2).all(1)
        assert not inside.any(), f"{piece['kind']} stands in a corridor"
