"""Scenes from mesh files: formats, floor by detection / height / label, up axis, clear errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from egoego_lib.scene.base import SceneError
from egoego_lib.scene.mesh_scene import load_scene_file

trimesh = pytest.importorskip("trimesh")

FLOOR_Z = 0.5  # the file's floor height; loading moves it to z = 0
FAST = {"sdf_spacing": 0.03, "grid_cell": 0.1}


def _parts():
    """A 4 x 5 x 2.7 m room (inward) with its floor as a separate mesh, and a table (outward)."""
    shell = trimesh.creation.box(extents=(4.0, 5.0, 2.7))
    shell.apply_translation((0, 0, 1.35 + FLOOR_Z))
    shell.invert()
    up = shell.triangles_center[:, 2] < FLOOR_Z + 0.01  # the bottom faces (facing up after invert)
    floor = trimesh.Trimesh(shell.vertices, shell.faces[up], process=False)
    walls = trimesh.Trimesh(shell.vertices, shell.faces[~up], process=False)
    table = trimesh.creation.box(extents=(1.0, 0.6, 0.74))
    table.apply_translation((1.0, 1.0, 0.38 + FLOOR_Z))
    return floor, walls, table


def _write(tmp_path: Path, suffix: str) -> Path:
    path = tmp_path / f"room{suffix}"
    if suffix == ".glb":
        scene = trimesh.Scene()
        for name, mesh in zip(("floor", "walls", "table"), _parts(), strict=True):
            scene.add_geometry(mesh, geom_name=name, node_name=name)
        scene.export(path)
    else:
        trimesh.util.concatenate(list(_parts())).export(path)
    return path


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".glb"])
def test_floor_is_detected_and_moved_to_zero(tmp_path, suffix):
    scene = load_scene_file(_write(tmp_path, suffix), **FAST)
    assert scene.kind == "file" and scene.description["floor_height_in_file"] == pytest.approx(FLOOR_Z)
    assert scene.bounds[0, 2] == pytest.approx(0.0, abs=0.02)
    assert scene.bounds[1, 2] == pytest.approx(2.7, abs=0.02)
    # walkable = floor minus 0.3 m from walls minus the table's surroundings
    free = (4.0 - 0.6) * (5.0 - 0.6)
    assert free - 2.5 < scene.floor.area < free - 0.5
    assert not scene.floor.contains(np.array([[1.0, 1.0]]))[0]  # under the table
    assert scene.floor.contains(np.array([[-1.0, -1.5]]))[0]
    # signed distance: free above the floor, negative under it and inside the table
    d = scene.sdf(np.array([[-1.0, -1.0, 1.0], [-1.0, -1.0, -0.05], [1.0, 1.0, 0.3]]))
    assert d[0] == pytest.approx(1.0, abs=0.03) and d[1] < 0 and d[2] < 0
    assert scene.mesh.num_triangles == 24 and scene.mesh.double_sided
    assert scene.mesh.colors[:, 3].min() == 1.0  # untextured: the renderer's solid noise


def test_floor_by_height_and_by_geometry_label(tmp_path):
    glb = _write(tmp_path, ".glb")
    by_label = load_scene_file(glb, floor_label="floor", **FAST)
    assert "label" in by_label.description["floor_rule"]
    by_height = load_scene_file(_write(tmp_path, ".ply"), floor_height=FLOOR_Z, **FAST)
    assert by_height.floor.area == pytest.approx(by_label.floor.area, rel=0.05)
    # the table top is also an upward surface: choosing its height makes it the "floor"
    top = load_scene_file(_write(tmp_path, ".ply"), floor_height=FLOOR_Z + 0.75, wall_margin=0.0, **FAST)
    assert top.description["floor_height_in_file"] == pytest.approx(FLOOR_Z + 0.75)
    with pytest.raises(SceneError, match=r"room\.glb.*sofa"):
        load_scene_file(glb, floor_label="sofa", **FAST)


def test_replica_style_semantic_floor(tmp_path):
    floor, walls, table = _parts()
    mesh = trimesh.util.concatenate([floor, walls, table])
    ids = np.concatenate(
        [np.full(len(floor.faces), 3), np.full(len(walls.faces), 5), np.full(len(table.faces), 8)]
    )
    path = tmp_path / "mesh_semantic.ply"
    header = (
        f"ply\nformat ascii 1.0\nelement vertex {len(mesh.vertices)}\nproperty float x\nproperty float y\n"
        f"property float z\nelement face {len(mesh.faces)}\nproperty list uchar int vertex_indices\n"
        "property int object_id\nend_header\n"
    )
    rows = [" ".join(f"{x:.6f}" for x in v) for v in mesh.vertices]
    rows += [f"3 {a} {b} {c} {i}" for (a, b, c), i in zip(mesh.faces, ids, strict=True)]
    path.write_text(header + "\n".join(rows) + "\n")
    with pytest.raises(SceneError, match=r"info_semantic\.json"):
        load_scene_file(path, floor_label="floor", **FAST)
    objects = [
        {"id": 3, "class_name": "floor"},
        {"id": 5, "class_name": "wall"},
        {"id": 8, "class_name": "table"},
    ]
    (tmp_path / "info_semantic.json").write_text(json.dumps({"objects": objects}))
    scene = load_scene_file(path, floor_label="floor", **FAST)
    assert "semantic" in scene.description["floor_rule"]
    assert scene.description["floor_height_in_file"] == pytest.approx(FLOOR_Z)


def test_y_up_files_are_rotated_to_z_up(tmp_path):
    R = np.array([[1.0, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1]])  # z-up -> y-up
    mesh = trimesh.util.concatenate(list(_parts()))
    mesh.apply_transform(R)
    path = tmp_path / "yup.obj"
    mesh.export(path)
    wrong = load_scene_file(path, wall_margin=0.0, **FAST)  # read as z-up: a wall becomes the "floor"
    assert wrong.bounds[1, 2] == pytest.approx(5.0, abs=0.02)
    scene = load_scene_file(path, up_axis="y", **FAST)
    assert scene.bounds[1, 2] == pytest.approx(2.7, abs=0.02)
    assert scene.floor.area > 5


def test_bad_scene_files_name_the_file(tmp_path):
    with pytest.raises(SceneError, match=r"missing\.ply.*not found"):
        load_scene_file(tmp_path / "missing.ply")
    (tmp_path / "scene.xyz").write_text("1 2 3\n")
    with pytest.raises(SceneError, match=r"scene\.xyz.*unknown scene file type"):
        load_scene_file(tmp_path / "scene.xyz")
    (tmp_path / "broken.ply").write_bytes(
        b"ply\nformat binary_little_endian 1.0\nelement vertex 99\n\x00\x01garbage"
    )
    with pytest.raises(SceneError, match=r"broken\.ply"):
        load_scene_file(tmp_path / "broken.ply")
    _, walls, _ = _parts()
    walls.export(tmp_path / "walls.obj")
    with pytest.raises(SceneError, match=r"walls\.obj.*no floor"):
        load_scene_file(tmp_path / "walls.obj")
