"""glTF 2.0 binary (``.glb``): the canonical skeleton as a node hierarchy, one animation, a skinned capsule body.

What is in the file (glTF's own axes: Y up, metres, the asset faces +Z; :mod:`egoego_lib.export.common`):

- 22 joint nodes named as SMPL (``pelvis`` ... ``right_wrist``), each child's ``translation`` its canonical
  rest offset, so all-identity rotations are the T-pose; ``extras.virtual`` marks synthesized joints;
- one animation, ``motion``: LINEAR samplers at the clip's frame times (``t = i / fps``), a ``rotation``
  channel for every joint (local quaternions, x y z w, sign-continuous over time) and a ``translation``
  channel for the pelvis (its world position);
- with ``mesh="capsules"``: the workbook's capsule body (:func:`egoego_lib.scene.body.capsule_specs`) as
  one mesh skinned to those joints, each capsule's vertices bound rigidly (weight 1) to the joint it
  moves with, coloured by side (left blue, right red); the ``skin``'s inverse bind matrices are the rest
  pose. Viewers then show a body, Blender imports an armature with a bound mesh.

The writer is this module (a JSON chunk and a binary chunk, 4-byte aligned), so the tests read the file
with independent glTF libraries.
"""

from __future__ import annotations

import json
import struct
from pathlib import Path
from typing import Any, Literal

import numpy as np
import trimesh
from jaxtyping import Float

from egoego_lib.atomic import atomic_write
from egoego_lib.body.skeleton import canonical_skeleton
from egoego_lib.conventions import JOINT_NAMES, NUM_JOINTS, PARENTS
from egoego_lib.export.common import check_clip, local_rotations_file, to_file_axes
from egoego_lib.geometry.gravity import rotation_between
from egoego_lib.geometry.rotations import matrix_to_quat
from egoego_lib.motion.clip import MotionClip
from egoego_lib.scene.body import capsule_specs

Array = np.ndarray
GlbMesh = Literal["capsules", "none"]

FLOAT, UNSIGNED_BYTE, UNSIGNED_SHORT, UNSIGNED_INT = 5126, 5121, 5123, 5125
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963
_GLB_MAGIC, _JSON_CHUNK, _BIN_CHUNK = 0x46546C67, 0x4E4F534A, 0x004E4942
CAPSULE_SEGMENTS = 12
"""Vertices around each capsule (and rings per cap): a smooth-enough body in a few hundred kB."""
SIDE_COLOURS = {"left": (0.25, 0.45, 0.85), "right": (0.85, 0.35, 0.30), "centre": (0.80, 0.80, 0.78)}


class _Binary:
    """The binary chunk and the bufferViews/accessors that point into it."""

    def __init__(self) -> None:
        self.data = bytearray()
        self.views: list[dict[str, Any]] = []
        self.accessors: list[dict[str, Any]] = []

    def add(
        self, array: Array, component: int, kind: str, target: int | None = None, bounds: bool = False
    ) -> int:
        """Append ``array`` (count, components) and return its accessor index."""
        dtype = {FLOAT: "<f4", UNSIGNED_BYTE: "u1", UNSIGNED_SHORT: "<u2", UNSIGNED_INT: "<u4"}[component]
        a = np.ascontiguousarray(array, dtype=dtype)
        while len(self.data) % 4:
            self.data.append(0)
        view: dict[str, Any] = {"buffer": 0, "byteOffset": len(self.data), "byteLength": a.nbytes}
        if target is not None:
            view["target"] = target
        self.data += a.tobytes()
        self.views.append(view)
        acc: dict[str, Any] = {
            "bufferView": len(self.views) - 1,
            "componentType": component,
            "count": int(a.shape[0]),
            "type": kind,
        }
        if bounds:
            flat = a.reshape(a.shape[0], -1)
            acc["min"] = [float(x) for x in flat.min(0)]
            acc["max"] = [float(x) for x in flat.max(0)]
        self.accessors.append(acc)
        return len(self.accessors) - 1


def local_quaternions_xyzw(clip: MotionClip) -> Float[Array, "T 22 4"]:
    """glTF node rotations: local rotations in the file axes as x y z w, each joint's track sign-continuous
    (consecutive keys in the same hemisphere, so viewers interpolate the short way)."""
    q = matrix_to_quat(local_rotations_file(clip))  # wxyz
    q = np.concatenate([q[..., 1:], q[..., :1]], axis=-1)
    if len(q) > 1:
        flips = np.sign(np.sum(q[1:] * q[:-1], axis=-1))
        flips[flips == 0] = 1.0
        q[1:] *= np.cumprod(flips, axis=0)[..., None]
    return q


def _side(j: int) -> str:
    name = JOINT_NAMES[j]
    return "left" if name.startswith("left") else "right" if name.startswith("right") else "centre"


def capsule_mesh() -> tuple[Float[Array, "V 3"], Float[Array, "V 3"], Array, Array]:
    """The capsule body in the rest pose, model (= file) frame: ``(positions, normals, joint (V,), faces (F, 3))``."""
    rest = canonical_skeleton().rest_joints
    pos, nrm, joint, faces = [], [], [], []
    base = 0
    for a, b, frame, radius in capsule_specs():
        axis = b - a
        length = float(np.linalg.norm(axis))
        m = trimesh.creation.capsule(height=length, radius=radius, count=[CAPSULE_SEGMENTS, CAPSULE_SEGMENTS])
        R = rotation_between(np.array([0.0, 0.0, 1.0]), axis / length) if length > 1e-9 else np.eye(3)
        centre = rest[frame] + (a + b) / 2
        pos.append(np.asarray(m.vertices) @ R.T + centre)
        nrm.append(np.asarray(m.vertex_normals) @ R.T)
        joint.append(np.full(len(m.vertices), frame))
        faces.append(np.asarray(m.faces) + base)
        base += len(m.vertices)
    return np.concatenate(pos), np.concatenate(nrm), np.concatenate(joint), np.concatenate(faces)


def glb_document(clip: MotionClip, mesh: GlbMesh = "capsules") -> tuple[dict[str, Any], bytes]:
    """The glTF JSON and the binary chunk for a clip (module docstring)."""
    check_clip(clip)
    if mesh not in ("capsules", "none"):
        raise ValueError(f"mesh must be 'capsules' or 'none', got {mesh!r}")
    skel = canonical_skeleton()
    T = clip.num_frames
    buf = _Binary()
    nodes: list[dict[str, Any]] = []
    for j in range(NUM_JOINTS):
        node: dict[str, Any] = {
            "name": JOINT_NAMES[j],
            "translation": [float(x) for x in (skel.rest_joints[0] if PARENTS[j] < 0 else skel.offsets[j])],
            "extras": {"smpl_index": j, "virtual": bool(clip.virtual[j])},
        }
        if skel.children[j]:
            node["children"] = list(skel.children[j])
        nodes.append(node)

    times = np.arange(T, dtype=np.float64) / float(clip.fps)
    t_acc = buf.add(times[:, None], FLOAT, "SCALAR", bounds=True)
    quats = local_quaternions_xyzw(clip)
    samplers: list[dict[str, Any]] = []
    channels: list[dict[str, Any]] = []
    for j in range(NUM_JOINTS):
        samplers.append(
            {"input": t_acc, "output": buf.add(quats[:, j], FLOAT, "VEC4"), "interpolation": "LINEAR"}
        )
        channels.append({"sampler": len(samplers) - 1, "target": {"node": j, "path": "rotation"}})
    pelvis = to_file_axes(clip.joints[:, 0])
    samplers.append({"input": t_acc, "output": buf.add(pelvis, FLOAT, "VEC3"), "interpolation": "LINEAR"})
    channels.append({"sampler": len(samplers) - 1, "target": {"node": 0, "path": "translation"}})

    doc: dict[str, Any] = {
        "asset": {
            "version": "2.0",
            "generator": "egoego_lib.export.gltf",
            "extras": {
                "name": clip.name,
                "source": clip.source,
                "licence": clip.licence,
                "fps": float(clip.fps),
                "frames": T,
                "axes": "glTF Y up, metres; the EgoEgo world (z up) is (x, -z, y) of these",
            },
        },
        "scene": 0,
        "scenes": [{"name": clip.name or "motion", "nodes": [0]}],
        "nodes": nodes,
        "animations": [{"name": "motion", "samplers": samplers, "channels": channels}],
    }
    if mesh == "capsules":
        _add_skinned_body(doc, buf)
    doc["bufferViews"] = buf.views
    doc["accessors"] = buf.accessors
    doc["buffers"] = [{"byteLength": len(buf.data)}]
    return doc, bytes(buf.data)


def _add_skinned_body(doc: dict[str, Any], buf: _Binary) -> None:
    rest = canonical_skeleton().rest_joints
    pos, nrm, joint, faces = capsule_mesh()
    colours = np.array([SIDE_COLOURS[_side(int(j))] for j in joint])
    joints4 = np.zeros((len(joint), 4), dtype=np.uint8)
    joints4[:, 0] = joint
    weights4 = np.zeros((len(joint), 4))
    weights4[:, 0] = 1.0
    index_type = UNSIGNED_SHORT if len(pos) < 65535 else UNSIGNED_INT
    attributes = {
        "POSITION": buf.add(pos, FLOAT, "VEC3", ARRAY_BUFFER, bounds=True),
        "NORMAL": buf.add(nrm, FLOAT, "VEC3", ARRAY_BUFFER),
        "COLOR_0": buf.add(colours, FLOAT, "VEC3", ARRAY_BUFFER),
        "JOINTS_0": buf.add(joints4, UNSIGNED_BYTE, "VEC4", ARRAY_BUFFER),
        "WEIGHTS_0": buf.add(weights4, FLOAT, "VEC4", ARRAY_BUFFER),
    }
    indices = buf.add(faces.reshape(-1, 1), index_type, "SCALAR", ELEMENT_ARRAY_BUFFER)
    inverse_bind = np.tile(np.eye(4), (NUM_JOINTS, 1, 1))
    inverse_bind[:, :3, 3] = -rest  # the bind pose: every joint at its rest position, unrotated
    ibm = buf.add(np.swapaxes(inverse_bind, -1, -2).reshape(NUM_JOINTS, 16), FLOAT, "MAT4")  # column-major
    doc["meshes"] = [
        {
            "name": "capsule_body",
            "primitives": [{"attributes": attributes, "indices": indices, "material": 0}],
        }
    ]
    doc["materials"] = [
        {
            "name": "body",
            "pbrMetallicRoughness": {
                "baseColorFactor": [1, 1, 1, 1],
                "metallicFactor": 0.0,
                "roughnessFactor": 0.8,
            },
        }
    ]
    doc["skins"] = [
        {"name": "smpl22", "joints": list(range(NUM_JOINTS)), "inverseBindMatrices": ibm, "skeleton": 0}
    ]
    doc["nodes"].append({"name": "body", "mesh": 0, "skin": 0})
    doc["scenes"][0]["nodes"].append(len(doc["nodes"]) - 1)


def glb_bytes(doc: dict[str, Any], binary: bytes) -> bytes:
    """A GLB container: 12-byte header, the JSON chunk (space-padded), the BIN chunk (zero-padded)."""
    js = json.dumps(doc, separators=(",", ":")).encode("utf-8")
    js += b" " * (-len(js) % 4)
    bin_ = binary + b"\0" * (-len(binary) % 4)
    total = 12 + 8 + len(js) + 8 + len(bin_)
    return b"".join(
        [
            struct.pack("<III", _GLB_MAGIC, 2, total),
            struct.pack("<II", len(js), _JSON_CHUNK),
            js,
            struct.pack("<II", len(bin_), _BIN_CHUNK),
            bin_,
        ]
    )


def write_glb(clip: MotionClip, path: str | Path, mesh: GlbMesh = "capsules") -> Path:
    """Write the clip as ``.glb`` atomically."""
    data = glb_bytes(*glb_document(clip, mesh))
    with atomic_write(path, "wb") as f:
        f.write(data)
    return Path(path)
