"""Scenes from mesh files (.ply, .obj, .glb/.gltf, .off, .stl via trimesh), e.g. a Replica scene you own.

The floor is found one of three ways:

* ``floor_label``: a semantic label. Geometries (glTF nodes, OBJ objects) whose name contains the
  label are floor; otherwise Replica-style semantics: a PLY face property ``object_id`` plus an
  ``info_semantic.json`` (``{"objects": [{"id": .., "class_name": ..}, ..]}``, next to the file or
  given) whose ``class_name`` contains the label.
* ``floor_height``: upward-facing triangles within 5 cm of this height (file units, after ``up_axis``).
* neither: detected. Among upward-facing triangles (normal z > 0.9), the 5 cm height band with the
  largest area within 1 m of the lowest one.

The scene is moved so that the floor lies at z = 0 (y-up files are first rotated to z-up). The
walkable grid covers the floor triangles, minus cells whose clearance (signed distance at 0.45, 0.95
and 1.5 m above the floor) is under ``wall_margin``. The signed distance is :class:`MeshSDF`.

Appearance: textured geometry keeps its texture (all images packed into one atlas), coloured
geometry its vertex or face colours; untextured, uncoloured geometry gets the renderer's solid 3D
noise so that tracking has texture to follow.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np

from egoego_lib.conventions import R_WORLD_REST
from egoego_lib.scene.base import FloorGrid, Scene, SceneError, SceneMesh
from egoego_lib.scene.sdf import MeshSDF
from egoego_lib.scene.texture import pack_shelves

SCENE_SUFFIXES = (".ply", ".obj", ".glb", ".gltf", ".off", ".stl")
UpAxis = Literal["z", "y"]


def _load_geometries(path: Path) -> list[tuple[str, Any]]:
    """(name, trimesh.Trimesh) pairs with their scene-graph transforms applied."""
    import trimesh

    if not path.is_file():
        raise SceneError(f"{path}: scene file not found")
    if path.suffix.lower() not in SCENE_SUFFIXES:
        raise SceneError(
            f"{path}: unknown scene file type {path.suffix!r}; use one of {', '.join(SCENE_SUFFIXES)}"
        )
    try:
        loaded = trimesh.load(str(path), process=False)
    except Exception as e:  # trimesh raises many exception types for bad files
        raise SceneError(f"{path}: unreadable scene file ({type(e).__name__}: {e})") from e
    out: list[tuple[str, Any]] = []
    if isinstance(loaded, trimesh.Scene):
        for node in loaded.graph.nodes_geometry:
            transform, geom_name = loaded.graph[node]
            geom = loaded.geometry[geom_name]
            if isinstance(geom, trimesh.Trimesh) and len(geom.faces):
                mesh = geom.copy()
                mesh.apply_transform(transform)
                out.append((f"{node}/{geom_name}", mesh))
    elif isinstance(loaded, trimesh.Trimesh) and len(loaded.faces):
        out.append((path.stem, loaded))
    if not out:
        raise SceneError(f"{path}: the file holds no triangles")
    return out


def _semantic_face_labels(path: Path, mesh, semantic_json: Path | None) -> np.ndarray | None:
    """Per-triangle class names from a PLY ``object_id`` face property and an info_semantic.json."""
    raw = mesh.metadata.get("_ply_raw", {}).get("face", {}).get("data", {})
    fields = raw.dtype.names or () if isinstance(raw, np.ndarray) else tuple(raw)
    if "object_id" not in fields:
        return None
    ids = np.asarray(raw["object_id"]).reshape(-1)
    n_tri = len(mesh.faces)
    if n_tri == 2 * len(ids):  # quads were split; trimesh lists all first halves, then all second halves
        ids = np.tile(ids, 2)
    elif n_tri != len(ids):
        raise SceneError(f"{path}: cannot map {len(ids)} face labels onto {n_tri} triangles (mixed polygons)")
    semantic_json = semantic_json or path.with_name("info_semantic.json")
    if not semantic_json.is_file():
        raise SceneError(
            f"{path}: faces carry object_id but {semantic_json} does not exist; pass semantic_json"
        )
    try:
        objects = json.loads(semantic_json.read_text())["objects"]
        names = {int(o["id"]): str(o.get("class_name", "")) for o in objects}
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise SceneError(
            f"{semantic_json}: not a semantic description with objects[].id/class_name ({e})"
        ) from e
    return np.array([names.get(int(i), "") for i in ids])


def _floor_mask(
    path: Path,
    names: list[str],
    tri: np.ndarray,
    normals: np.ndarray,
    owner: np.ndarray,
    labels: np.ndarray | None,
    floor_height: float | None,
    floor_label: str | None,
) -> tuple[np.ndarray, str]:
    """Which triangles are floor, and a description of the rule used."""
    up = normals[:, 2] > 0.9
    cz = tri[:, :, 2].mean(axis=1)
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    if floor_label is not None:
        key = floor_label.lower()
        by_name = np.array([key in n.lower() for n in names])
        mask = by_name[owner]
        rule = f"label {floor_label!r} (geometry names)"
        if not mask.any() and labels is not None:
            mask = np.array([key in s.lower() for s in labels])
            rule = f"label {floor_label!r} (semantic classes)"
        if not mask.any():
            known = sorted(set(names) | (set(labels.tolist()) if labels is not None else set()))
            raise SceneError(
                f"{path}: no geometry or semantic class matches floor label {floor_label!r}; found {known[:20]}"
            )
        return mask, rule
    if not up.any():
        raise SceneError(
            f"{path}: the scene has no floor (no upward-facing surface); check up_axis or pass floor_height"
        )
    if floor_height is not None:
        mask = up & (np.abs(cz - floor_height) < 0.05)
        if not mask.any():
            raise SceneError(f"{path}: no upward-facing surface within 5 cm of floor_height={floor_height}")
        return mask, f"height {floor_height}"
    lowest = cz[up].min()
    band = np.floor((cz - lowest) / 0.05).astype(np.int64)
    cand = up & (band < 20)
    totals = np.bincount(band[cand], weights=area[cand])
    best = int(np.argmax(totals))
    mask = up & (band == best)
    return mask, f"detected (largest upward area in the 5 cm band {best} above the lowest)"


def load_scene_file(
    path: str | Path,
    floor_height: float | None = None,
    floor_label: str | None = None,
    up_axis: UpAxis = "z",
    scale: float = 1.0,
    scene_id: str | None = None,
    semantic_json: str | Path | None = None,
    grid_cell: float = 0.05,
    wall_margin: float = 0.3,
    sdf_spacing: float = 0.015,
    atlas_size: int = 2048,
    seed: int = 0,
) -> Scene:
    """A :class:`Scene` from a mesh file, with its floor moved to z = 0 (see the module docstring).

    Args:
        path: .ply, .obj, .glb, .gltf, .off or .stl file.
        floor_height: height of the floor in the file (after ``up_axis`` and ``scale``).
        floor_label: semantic label of the floor (geometry name or Replica class name).
        up_axis: the file's up axis ("y" for glTF exports from most tools).
        scale: metres per file unit.
        semantic_json: Replica-style ``info_semantic.json`` (default: next to the file).
        grid_cell: walkable-grid cell size, metres.
        wall_margin: clearance a walkable cell needs from any surface, metres.
        sdf_spacing: surface sampling of the signed distance, metres.
        seed: colours of untextured geometry and the SDF's surface samples.
    """
    path = Path(path)
    if floor_height is not None and floor_label is not None:
        raise SceneError(f"{path}: give floor_height or floor_label, not both")
    geoms = _load_geometries(path)
    R = R_WORLD_REST if up_axis == "y" else np.eye(3)
    rng = np.random.default_rng(seed)

    positions, normals, uvs, colors, owners, labels = [], [], [], [], [], []
    images: list[np.ndarray] = []
    image_of: list[int] = []  # per corner block: index into images, or -1
    any_labels = False
    names = [name for name, _ in geoms]
    for gi, (_, mesh) in enumerate(geoms):
        v = np.asarray(mesh.vertices, np.float64) @ R.T * scale
        f = np.asarray(mesh.faces, np.int64)
        tri = v[f]
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
        positions.append(tri.reshape(-1, 3))
        normals.append(np.repeat(n, 3, axis=0))
        owners.append(np.full(len(f), gi))
        face_labels = _semantic_face_labels(path, mesh, Path(semantic_json) if semantic_json else None)
        any_labels |= face_labels is not None
        labels.append(face_labels if face_labels is not None else np.full(len(f), ""))
        uv, col, img = _appearance(mesh, f, rng)
        uvs.append(uv)
        colors.append(col)
        if img is not None:
            images.append(img)
            image_of.append(len(images) - 1)
        else:
            image_of.append(-1)

    tri_all = np.concatenate(positions).reshape(-1, 3, 3)
    n_all = np.concatenate(normals)[::3]
    owner = np.concatenate(owners)
    label_all = np.concatenate(labels) if any_labels else None
    mask, rule = _floor_mask(path, names, tri_all, n_all, owner, label_all, floor_height, floor_label)
    area = 0.5 * np.linalg.norm(
        np.cross(tri_all[:, 1] - tri_all[:, 0], tri_all[:, 2] - tri_all[:, 0]), axis=1
    )
    cz = tri_all[:, :, 2].mean(axis=1)
    order = np.argsort(cz[mask])
    cum = np.cumsum(area[mask][order])
    z_floor = float(cz[mask][order][np.searchsorted(cum, cum[-1] / 2)])  # area-weighted median height
    shift = np.array([0.0, 0.0, -z_floor])
    tri_all = tri_all + shift

    # --- atlas: a white cell for untextured geometry, then every texture image -----------
    sizes = np.array([[4, 4]] + [[img.shape[1], img.shape[0]] for img in images])
    limit = atlas_size
    while True:
        scaled = np.maximum(4, np.ceil(sizes * min(1.0, limit / max(1, sizes.max()))).astype(np.int64))
        cells = pack_shelves(scaled, atlas_size, gutter=4)
        if cells is not None:
            break
        limit = int(limit * 0.8)
    atlas = np.zeros((atlas_size, atlas_size, 3), np.uint8)
    atlas[cells[0].y : cells[0].y + 4, cells[0].x : cells[0].x + 4] = 255
    for img, cell in zip(images, cells[1:], strict=True):
        atlas[cell.y : cell.y + cell.height, cell.x : cell.x + cell.width] = cv2.resize(
            img, (cell.width, cell.height), interpolation=cv2.INTER_AREA
        )
    uv_all = []
    for uv, idx in zip(uvs, image_of, strict=True):
        cell = cells[0] if idx < 0 else cells[idx + 1]
        if idx < 0:
            uv_all.append(cell.uv(np.full(len(uv), 0.5), np.full(len(uv), 0.5), atlas_size))
        else:  # trimesh uv: v up (row 0 of the image is v = 1); wrap repeats into [0, 1)
            s, t = np.mod(uv[:, 0], 1.0), 1.0 - np.mod(uv[:, 1], 1.0)
            uv_all.append(cell.uv(s, t, atlas_size))
    render = SceneMesh(
        positions=tri_all.reshape(-1, 3),
        normals=np.concatenate(normals),
        uvs=np.concatenate(uv_all),
        colors=np.concatenate(colors),
        faces=np.arange(len(tri_all) * 3).reshape(-1, 3),
        atlas=atlas,
        double_sided=True,
    )

    sdf = MeshSDF(
        tri_all.reshape(-1, 3), np.arange(len(tri_all) * 3).reshape(-1, 3), spacing=sdf_spacing, seed=seed
    )
    floor = _floor_grid(tri_all[mask], sdf, grid_cell, wall_margin)
    if floor.area <= 0:
        raise SceneError(
            f"{path}: the floor ({rule}) has no cell with {wall_margin} m clearance from other surfaces; "
            "check the floor choice or lower wall_margin"
        )
    lo, hi = tri_all.reshape(-1, 3).min(axis=0), tri_all.reshape(-1, 3).max(axis=0)
    return Scene(
        scene_id=scene_id or path.stem,
        mesh=render,
        sdf=sdf,
        floor=floor,
        bounds=np.stack([lo - 0.01, hi + 0.01]),
        kind="file",
        source=str(path),
        seed=seed,
        description={
            "floor_rule": rule,
            "floor_height_in_file": z_floor,
            "up_axis": up_axis,
            "scale": scale,
            "geometries": len(geoms),
            "textures": len(images),
        },
    )


def _appearance(
    mesh, faces: np.ndarray, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Per-corner uv (3F, 2), colour (3F, 4) and the texture image (or None) of one geometry."""
    visual = mesh.visual
    n = len(faces) * 3
    kind = getattr(visual, "kind", None)
    if kind == "texture" and getattr(visual, "uv", None) is not None:
        material = visual.material
        image = getattr(material, "baseColorTexture", None) or getattr(material, "image", None)
        if image is not None and len(visual.uv) == len(mesh.vertices):
            img = np.asarray(image.convert("RGB"))
            uv = np.asarray(visual.uv, np.float64)[faces].reshape(-1, 2)
            return uv, np.tile([1.0, 1.0, 1.0, 0.0], (n, 1)), img
    if kind == "vertex":
        col = np.asarray(visual.vertex_colors, np.float64)[faces].reshape(-1, 4)[:, :3] / 255.0
        return np.zeros((n, 2)), np.concatenate([col, np.zeros((n, 1))], axis=1), None
    if kind == "face":
        col = np.repeat(np.asarray(visual.face_colors, np.float64)[:, :3] / 255.0, 3, axis=0)
        return np.zeros((n, 2)), np.concatenate([col, np.zeros((n, 1))], axis=1), None
    base = rng.uniform(0.35, 0.85, 3)
    return np.zeros((n, 2)), np.tile(np.append(base, 1.0), (n, 1)), None


def _floor_grid(floor_tri: np.ndarray, sdf: MeshSDF, cell: float, margin: float) -> FloorGrid:
    """Rasterise the floor triangles; walkable = support with enough clearance above it."""
    lo = floor_tri[:, :, :2].reshape(-1, 2).min(axis=0) - cell
    hi = floor_tri[:, :, :2].reshape(-1, 2).max(axis=0) + cell
    ncols, nrows = (np.ceil((hi - lo) / cell).astype(int) + 1).tolist()
    support = np.zeros((nrows, ncols), np.uint8)
    shift = 4  # cv2 sub-pixel bits
    pts = np.round((floor_tri[:, :, :2] - lo) / cell * (1 << shift) - 0.5 * (1 << shift)).astype(np.int32)
    cv2.fillPoly(support, list(pts), 1, lineType=cv2.LINE_8, shift=shift)
    support = support.astype(bool)
    rows, cols = np.nonzero(support)
    xy = lo + (np.stack([cols, rows], axis=1) + 0.5) * cell
    clear = np.ones(len(xy), bool)
    for z in (0.45, 0.95, 1.5):
        clear &= sdf(np.concatenate([xy, np.full((len(xy), 1), z)], axis=1)) > margin
    walkable = np.zeros_like(support)
    walkable[rows[clear], cols[clear]] = True
    return FloorGrid(origin=lo, cell=cell, walkable=walkable, support=support)
