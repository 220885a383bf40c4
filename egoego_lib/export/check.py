"""Reading exported files back: the round-trip errors notebook 00 and the tests report.

What is compared, per format:

- ``bvh``, ``amass``: the file is imported by this package's own importer
  (:func:`egoego_lib.motion.import_file`), which retargets, resamples to 30 fps and then normalizes:
  floor to z = 0 (:func:`~egoego_lib.motion.floor.estimate_floor_height`) and frame-0 pelvis x, y to the
  origin. The reference is what the file carries (FK of the clip's rotations from its pelvis, resampled
  to 30 fps if needed) moved by that same documented translation, computed on the reference itself.
  Joints: max distance over frames and joints; rotations: max geodesic angle.
- ``glb``: the file is parsed by :func:`read_glb_joints` (this module; the tests use pygltflib instead)
  and its node animation evaluated by FK at every key; compared with the carried joints directly.
- ``csv``: read back with numpy; compared with the clip's stored joints directly.
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from jaxtyping import Float

from egoego_lib.conventions import FPS, JOINT_NAMES, NUM_JOINTS, R_WORLD_REST
from egoego_lib.eval.report import markdown_table
from egoego_lib.export.common import fk_joints
from egoego_lib.export.positions_csv import read_positions_csv
from egoego_lib.geometry.rotations import quat_to_matrix
from egoego_lib.motion.clip import MotionClip
from egoego_lib.motion.floor import estimate_floor_height
from egoego_lib.motion.importer import ImportOptions, import_file
from egoego_lib.motion.resample import resample_motion

Array = np.ndarray


@dataclass(frozen=True)
class RoundTrip:
    """How closely a written file gives the clip back."""

    format: str
    path: Path
    bytes: int
    frames: int
    joint_error_mm: float
    """Max joint distance (module docstring for what is compared)."""
    rotation_error_deg: float | None
    """Max global-rotation angle (None where the format has no rotations: CSV)."""
    normalization_m: tuple[float, float, float]
    """The importer's translation that was applied to the reference (zero for glb and csv)."""


def geodesic_deg(Ra: Array, Rb: Array) -> Array:
    """Angle between rotations in degrees, accurate near zero (from the chord ``|Ra - Rb|_F``)."""
    chord = np.linalg.norm(np.asarray(Ra, np.float64) - np.asarray(Rb, np.float64), axis=(-2, -1))
    return np.degrees(2.0 * np.arcsin(np.clip(chord / (2.0 * np.sqrt(2.0)), 0.0, 1.0)))


def round_trip(clip: MotionClip, path: str | Path, fmt: str) -> RoundTrip:
    """Read ``path`` (written from ``clip`` in ``fmt``) back and measure the difference."""
    path = Path(path)
    shift = np.zeros(3)
    rot_err: float | None = None
    if fmt in ("bvh", "amass"):
        back, _ = import_file(path, ImportOptions(clean=False))
        joints, rot = resample_motion(
            clip.rotations.astype(np.float64), clip.joints[:, 0].astype(np.float64), clip.fps, FPS
        )
        shift = np.array([-joints[0, 0, 0], -joints[0, 0, 1], -estimate_floor_height(joints, FPS)])
        if back.num_frames != len(joints):
            raise ValueError(f"{path}: {back.num_frames} frames read back, {len(joints)} expected")
        err = np.linalg.norm(back.joints - (joints + shift), axis=-1).max()
        rot_err = float(geodesic_deg(back.rotations, rot).max())
    elif fmt == "glb":
        got = read_glb_joints(path)
        err = np.linalg.norm(got - fk_joints(clip), axis=-1).max()
    elif fmt == "csv":
        _, got = read_positions_csv(path)
        err = np.linalg.norm(got - clip.joints, axis=-1).max()
    else:
        raise ValueError(f"unknown format {fmt!r}")
    return RoundTrip(
        fmt,
        path,
        path.stat().st_size,
        clip.num_frames,
        float(err) * 1000.0,
        rot_err,
        (float(shift[0]), float(shift[1]), float(shift[2])),
    )


def export_and_check(
    clip: MotionClip, folder: str | Path, stem: str, formats: tuple[str, ...] | None = None
) -> list[RoundTrip]:
    """Write ``clip`` in every format (or ``formats``) as ``folder/stem.<ext>`` and read each file back."""
    from egoego_lib.export.exporter import FORMATS, export_clip, export_name

    folder = Path(folder)
    out = []
    for fmt in formats or FORMATS:
        written = export_clip(clip, fmt, folder / export_name(stem, fmt))
        out.append(round_trip(clip, written.path, fmt))
    return out


def round_trip_table(checks: list[RoundTrip]) -> str:
    """Markdown: format, file, size and the round-trip errors of each file."""
    return markdown_table(
        ("format", "file", "kB", "max joint error (mm)", "max rotation error (deg)"),
        [
            (
                r.format,
                r.path.name,
                f"{r.bytes / 1e3:.1f}",
                f"{r.joint_error_mm:.2g}",
                "-" if r.rotation_error_deg is None else f"{r.rotation_error_deg:.2g}",
            )
            for r in checks
        ],
    )


# --- a minimal glTF reader for our own files -----------------------------------------------------------
def _read_glb(path: Path) -> tuple[dict, bytes]:
    data = path.read_bytes()
    magic, version, length = struct.unpack_from("<III", data, 0)
    if magic != 0x46546C67 or version != 2 or length != len(data):
        raise ValueError(f"{path}: not a glTF 2.0 binary file")
    n_json, _ = struct.unpack_from("<II", data, 12)
    doc = json.loads(data[20 : 20 + n_json])
    n_bin, _ = struct.unpack_from("<II", data, 20 + n_json)
    return doc, data[28 + n_json : 28 + n_json + n_bin]


def _accessor(doc: dict, binary: bytes, index: int) -> Array:
    acc = doc["accessors"][index]
    view = doc["bufferViews"][acc["bufferView"]]
    width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}[acc["type"]]
    dtype = {5126: "<f4", 5121: "u1", 5123: "<u2", 5125: "<u4"}[acc["componentType"]]
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    return np.frombuffer(binary, dtype=dtype, count=acc["count"] * width, offset=start).reshape(
        acc["count"], width
    )


def read_glb_joints(path: str | Path) -> Float[Array, "T 22 3"]:
    """World joint positions (z-up world, metres) at every key of a GLB written by
    :mod:`egoego_lib.export.gltf`, by FK over its node translations and animated rotations."""
    doc, binary = _read_glb(Path(path))
    nodes = doc["nodes"]
    index = {n["name"]: i for i, n in enumerate(nodes)}
    parent = {c: i for i, n in enumerate(nodes) for c in n.get("children", [])}
    anim = doc["animations"][0]
    tracks: dict[tuple[int, str], Array] = {}
    for ch in anim["channels"]:
        sampler = anim["samplers"][ch["sampler"]]
        tracks[(ch["target"]["node"], ch["target"]["path"])] = _accessor(doc, binary, sampler["output"])
    T = len(next(iter(tracks.values())))
    world_R: dict[int, Array] = {}
    world_p: dict[int, Array] = {}
    for name in JOINT_NAMES:  # SMPL order has every parent before its children
        i = index[name]
        t = tracks.get((i, "translation"), np.broadcast_to(nodes[i].get("translation", [0, 0, 0]), (T, 3)))
        q = tracks.get((i, "rotation"), np.broadcast_to(nodes[i].get("rotation", [0, 0, 0, 1]), (T, 4)))
        R = quat_to_matrix(np.concatenate([q[:, 3:], q[:, :3]], axis=1).astype(np.float64))  # xyzw -> wxyz
        t = np.asarray(t, np.float64)
        if i in parent:
            Rp, pp = world_R[parent[i]], world_p[parent[i]]
            world_R[i], world_p[i] = Rp @ R, pp + np.einsum("tij,tj->ti", Rp, t)
        else:
            world_R[i], world_p[i] = R, t
    joints_file = np.stack([world_p[index[n]] for n in JOINT_NAMES], axis=1)
    assert joints_file.shape == (T, NUM_JOINTS, 3)
    return joints_file @ R_WORLD_REST.T
