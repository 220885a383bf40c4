"""Joint positions as CSV, one row per frame, for spreadsheets and plotting.

Columns: ``frame``, ``time_s``, then ``<joint>_x``, ``<joint>_y``, ``<joint>_z`` for the 22 SMPL joints in
SMPL order (``pelvis_x`` ... ``right_wrist_z``). Values are the clip's stored joints in the workbook's
world: metres, **z up**, floor at z = 0 (not the Y-up axes of the BVH and glTF files), six decimals
(a micrometre). Comma-separated, ``\\n`` line ends, a header row, nothing else.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from egoego_lib.atomic import atomic_write
from egoego_lib.conventions import JOINT_NAMES, NUM_JOINTS
from egoego_lib.export.common import check_clip
from egoego_lib.motion.clip import MotionClip

DECIMALS = 6


def csv_header() -> list[str]:
    return ["frame", "time_s", *(f"{name}_{axis}" for name in JOINT_NAMES for axis in "xyz")]


def csv_text(clip: MotionClip) -> str:
    check_clip(clip)
    T = clip.num_frames
    body = clip.joints.astype(np.float64).reshape(T, 3 * NUM_JOINTS)
    table = np.concatenate([np.arange(T)[:, None], (np.arange(T) / clip.fps)[:, None], body], axis=1)
    buf = io.StringIO()
    fmt = ["%d"] + [f"%.{DECIMALS}f"] * (1 + 3 * NUM_JOINTS)
    np.savetxt(buf, table, fmt=fmt, delimiter=",", header=",".join(csv_header()), comments="")
    return buf.getvalue()


def read_positions_csv(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """``(time_s (T,), joints (T, 22, 3))`` from :func:`csv_text`'s format (checks the header)."""
    path = Path(path)
    with path.open() as f:
        header = f.readline().strip().split(",")
    if header != csv_header():
        raise ValueError(f"{path}: not a joint-positions CSV (header starts {header[:4]})")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return data[:, 1], data[:, 2:].reshape(len(data), NUM_JOINTS, 3)


def write_csv(clip: MotionClip, path: str | Path) -> Path:
    text = csv_text(clip)
    with atomic_write(path, "w") as f:
        f.write(text)
    return Path(path)
