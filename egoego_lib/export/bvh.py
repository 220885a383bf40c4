"""BVH on the canonical SMPL-22 skeleton: SMPL joint names, Y up, centimetres or metres.

The hierarchy is the canonical skeleton (SMPL parents, the canonical rest offsets, T-pose at zero
rotation), rooted at ``pelvis`` with ``OFFSET 0 0 0`` and six channels (``Xposition Yposition Zposition``
= the pelvis position, then the rotations); every other joint has three rotation channels. Angles are
degrees, applied in the listed channel order as *intrinsic* rotations: with the default order ``ZYX``
the channels are ``Zrotation Yrotation Xrotation`` and ``R_local = Rz @ Ry @ Rx`` (the CMU convention,
what Blender, MotionBuilder and bvhio read). Leaf joints (head, wrists, toes) end in an ``End Site``
(:data:`~egoego_lib.export.common.END_SITES_M`). Axes: :mod:`egoego_lib.export.common`. Each angle
channel is unwrapped over time (no 360° jumps), which leaves every frame's rotation unchanged.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Literal

import numpy as np

from egoego_lib.atomic import atomic_write
from egoego_lib.body.skeleton import canonical_skeleton
from egoego_lib.conventions import JOINT_NAMES, NUM_JOINTS, PARENTS
from egoego_lib.export.common import (
    END_SITES_M,
    check_clip,
    depth_first_order,
    local_rotations_file,
    to_file_axes,
)
from egoego_lib.geometry.rotations import matrix_to_euler
from egoego_lib.motion.clip import MotionClip

BvhUnit = Literal["cm", "m"]
EulerOrder = Literal["ZYX", "ZXY", "YXZ", "YZX", "XYZ", "XZY"]
UNIT_PER_M: dict[str, float] = {"cm": 100.0, "m": 1.0}
DECIMALS = 6
"""Digits after the point: 1e-6 cm / 1e-6 degrees, far below the 1 mm round-trip budget."""


def bvh_text(clip: MotionClip, unit: BvhUnit = "cm", euler_order: EulerOrder = "ZYX") -> str:
    """The clip as BVH text (module docstring)."""
    check_clip(clip)
    if unit not in UNIT_PER_M:
        raise ValueError(f"BVH unit must be one of {list(UNIT_PER_M)}, got {unit!r}")
    k = UNIT_PER_M[unit]
    skel = canonical_skeleton()
    order = depth_first_order()
    chans = " ".join(f"{axis}rotation" for axis in euler_order)
    out = ["HIERARCHY"]

    def emit(j: int, depth: int) -> None:
        pad = "\t" * depth
        off = np.zeros(3) if PARENTS[j] < 0 else skel.offsets[j] * k
        out.append(f"{pad}{'ROOT' if PARENTS[j] < 0 else 'JOINT'} {JOINT_NAMES[j]}")
        out.append(pad + "{")
        out.append(f"{pad}\tOFFSET {_fmt(off)}")
        channels = f"6 Xposition Yposition Zposition {chans}" if PARENTS[j] < 0 else f"3 {chans}"
        out.append(f"{pad}\tCHANNELS {channels}")
        for c in skel.children[j]:
            emit(c, depth + 1)
        if not skel.children[j]:
            end = np.asarray(END_SITES_M[j]) * k
            out.extend([f"{pad}\tEnd Site", pad + "\t{", f"{pad}\t\tOFFSET {_fmt(end)}", pad + "\t}"])
        out.append(pad + "}")

    emit(0, 0)
    T = clip.num_frames
    angles = np.degrees(np.unwrap(matrix_to_euler(euler_order, local_rotations_file(clip)), axis=0))
    root = to_file_axes(clip.joints[:, 0]) * k
    values = np.concatenate([root, angles[:, list(order)].reshape(T, 3 * NUM_JOINTS)], axis=1)
    assert values.shape == (T, 3 + 3 * NUM_JOINTS)  # pelvis position, then 3 angles per joint
    out += ["MOTION", f"Frames: {T}", f"Frame Time: {1.0 / clip.fps:.10f}"]
    buf = io.StringIO()
    np.savetxt(buf, values, fmt=f"%.{DECIMALS}f", delimiter=" ")
    return "\n".join(out) + "\n" + buf.getvalue()


def _fmt(v: np.ndarray) -> str:
    return " ".join(f"{x:.{DECIMALS}f}" for x in v)


def write_bvh(
    clip: MotionClip, path: str | Path, unit: BvhUnit = "cm", euler_order: EulerOrder = "ZYX"
) -> Path:
    """Write :func:`bvh_text` atomically."""
    text = bvh_text(clip, unit, euler_order)
    with atomic_write(path, "w") as f:
        f.write(text)
    return Path(path)
