"""Synthetic inputs for tests: BVH text in a given dialect, DeepMimic frames, AMASS-schema npz files.

They are built from the canonical skeleton so that the expected result of an import is known exactly.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from egoego_lib.body import canonical_skeleton, forward_kinematics
from egoego_lib.conventions import JOINT_NAMES, NUM_JOINTS, PARENTS, R_WORLD_REST
from egoego_lib.geometry.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from egoego_lib.motion.bvh_dialects import DIALECTS, UNITS_M


def random_local_rotations(T: int, seed: int = 0, scale: float = 0.3) -> np.ndarray:
    """(T, 22, 3, 3) smooth random local rotations (sinusoids in axis-angle)."""
    rng = np.random.default_rng(seed)
    amp = rng.normal(scale=scale, size=(NUM_JOINTS, 3))
    freq = rng.uniform(0.5, 2.0, size=(NUM_JOINTS, 3))
    phase = rng.uniform(0, 2 * np.pi, size=(NUM_JOINTS, 3))
    t = np.arange(T)[:, None, None] / 30.0
    return axis_angle_to_matrix(amp * np.sin(2 * np.pi * freq * t + phase))


def canonical_bvh_text(
    dialect: str,
    local_rot_model: np.ndarray,
    root_model: np.ndarray,
    unit: str = "cm",
    fps: float = 30.0,
    body_scale: float = 1.0,
) -> str:
    """A BVH whose skeleton *is* the canonical one (SMPL parents, canonical offsets), named in ``dialect``.

    ``local_rot_model``: (T, 22, 3, 3) local rotations in the model (y-up) frame; ``root_model``: (T, 3)
    pelvis positions in metres, model frame. Written with ZYX channels in ``unit``; ``body_scale``
    scales every bone (and the root trajectory) to make a bigger or smaller subject.
    """
    table = DIALECTS[dialect]
    if any("|" in v or v.endswith(" End Site") for v in table.values()):
        raise ValueError(f"dialect {dialect} has virtual joints; use a plain one for exact tests")
    skel = canonical_skeleton()
    k = 1.0 / UNITS_M[unit]
    offsets = skel.offsets * k * body_scale
    lines = ["HIERARCHY"]

    def emit(j: int, depth: int) -> None:
        pad = "  " * depth
        kind = "ROOT" if PARENTS[j] < 0 else "JOINT"
        off = np.zeros(3) if PARENTS[j] < 0 else offsets[j]
        lines.append(f"{pad}{kind} {table[JOINT_NAMES[j]]}")
        lines.append(pad + "{")
        lines.append(f"{pad}  OFFSET {off[0]:.6f} {off[1]:.6f} {off[2]:.6f}")
        chans = "6 Xposition Yposition Zposition" if PARENTS[j] < 0 else "3"
        lines.append(f"{pad}  CHANNELS {chans} Zrotation Yrotation Xrotation")
        kids = skel.children[j]
        for c in kids:
            emit(c, depth + 1)
        if not kids:
            lines.extend([f"{pad}  End Site", pad + "  {", f"{pad}    OFFSET 0 5.0 0", pad + "  }"])
        lines.append(pad + "}")

    emit(0, 0)
    T = len(local_rot_model)
    lines += ["MOTION", f"Frames: {T}", f"Frame Time: {1.0 / fps:.7f}"]
    from scipy.spatial.transform import Rotation

    order = _dfs_order()
    for t in range(T):
        vals = list(root_model[t] * k * body_scale)
        for j in order:
            vals += list(Rotation.from_matrix(local_rot_model[t, j]).as_euler("ZYX", degrees=True))
        lines.append(" ".join(f"{v:.6f}" for v in vals))
    return "\n".join(lines) + "\n"


def _dfs_order() -> list[int]:
    skel = canonical_skeleton()
    out: list[int] = []

    def visit(j: int) -> None:
        out.append(j)
        for c in skel.children[j]:
            visit(c)

    visit(0)
    return out


def canonical_world_motion(
    local_rot_model: np.ndarray, root_model: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """What a perfect import of :func:`canonical_bvh_text` must produce (before floor/centering):
    joints and global rotations in the z-up world."""
    # Model-frame FK, then the model -> world axis change applied on the left.
    joints_m, glob_m = forward_kinematics(local_rot_model, root_model)
    return joints_m @ R_WORLD_REST.T, np.einsum("ij,tkjl->tkil", R_WORLD_REST, glob_m)


def write_amass_npz(
    path: Path, T: int = 90, fps: float = 60.0, fps_key: str = "mocap_framerate", seed: int = 0
) -> dict:
    """An npz with the AMASS SMPL-H schema (poses (T,156), trans, framerate, betas, gender)."""
    local = random_local_rotations(T, seed, scale=0.2)
    # Stand the body up in a z-up world: AMASS root_orient includes the y-up -> z-up rotation.
    local[:, 0] = R_WORLD_REST @ local[:, 0]
    poses = np.zeros((T, 156))
    poses[:, :66] = matrix_to_axis_angle(local).reshape(T, 66)
    trans = np.stack([np.linspace(0, 1.0, T), np.zeros(T), np.full(T, 0.9)], -1)
    data = {
        "poses": poses,
        "trans": trans,
        fps_key: np.float64(fps),
        "betas": np.zeros(16),
        "gender": np.str_("neutral"),
    }
    np.savez(path, **data)
    return data
