"""The native motion clip: the one format every importer writes and every stage reads.

``.npz`` with ``joints`` (T, 22, 3) float32 world positions, ``rotations`` (T, 22, 3, 3) float32
global joint rotations of the canonical skeleton, ``fps``, ``name``, ``source``, ``licence`` and
``virtual`` (22,) bool for joints synthesized rather than measured. World z-up, floor at z = 0.
Files are read with ``allow_pickle=False`` and written atomically (temp file + rename).
"""

from __future__ import annotations

import io
import zipfile
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import BinaryIO

import numpy as np

from egoego_lib.atomic import atomic_write
from egoego_lib.body.kinematics import global_to_local, joints_from_global
from egoego_lib.conventions import FPS, HEAD, NUM_JOINTS
from egoego_lib.errors import npz_problem

REQUIRED_KEYS = ("joints", "rotations", "fps", "name", "source", "licence", "virtual")


class ClipError(ValueError):
    """A clip (or the file it came from) is malformed; the message names the file and the problem."""


@dataclass(frozen=True, eq=False)
class MotionClip:
    joints: np.ndarray
    """(T, 22, 3) world joint positions, metres, z up, floor at 0."""
    rotations: np.ndarray
    """(T, 22, 3, 3) global rotations R_world_joint of the canonical skeleton."""
    fps: float = FPS
    name: str = ""
    source: str = ""
    """Where the motion came from (file, dataset)."""
    licence: str = ""
    virtual: np.ndarray = field(default_factory=lambda: np.zeros(NUM_JOINTS, dtype=bool))
    """(22,) True for joints synthesized (interpolated), not measured."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "joints", np.asarray(self.joints, dtype=np.float32))
        object.__setattr__(self, "rotations", np.asarray(self.rotations, dtype=np.float32))
        object.__setattr__(self, "virtual", np.asarray(self.virtual, dtype=bool))
        problem = validation_problem(self.joints, self.rotations, self.fps, self.virtual)
        if problem:
            raise ClipError(f"clip {self.name or '<unnamed>'}: {problem}")

    @property
    def num_frames(self) -> int:
        return int(self.joints.shape[0])

    @property
    def seconds(self) -> float:
        return self.num_frames / float(self.fps)

    @property
    def head_position(self) -> np.ndarray:
        """(T, 3) head joint (15) positions."""
        return self.joints[:, HEAD]

    @property
    def head_rotation(self) -> np.ndarray:
        """(T, 3, 3) head global rotations."""
        return self.rotations[:, HEAD]

    def local_rotations(self) -> np.ndarray:
        return global_to_local(self.rotations.astype(np.float64))

    def slice(self, start: int, stop: int) -> MotionClip:
        if not 0 <= start < stop <= self.num_frames:
            raise ValueError(f"bad slice [{start}, {stop}) of a {self.num_frames}-frame clip {self.name}")
        return replace(self, joints=self.joints[start:stop], rotations=self.rotations[start:stop])

    def with_rigid(self, R: np.ndarray, t: np.ndarray) -> MotionClip:
        """The clip moved by ``p -> R p + t`` (R should be a yaw if the floor is to stay at z = 0)."""
        R = np.asarray(R, dtype=np.float64)
        return replace(
            self,
            joints=self.joints.astype(np.float64) @ R.T + np.asarray(t),
            rotations=np.einsum("ij,tkjl->tkil", R, self.rotations.astype(np.float64)),
        )

    def fk_residual(self) -> float:
        """Max distance (m) between stored joints and FK of the stored rotations: the clip's self-consistency."""
        fk = joints_from_global(self.rotations.astype(np.float64), self.joints[:, 0].astype(np.float64))
        return float(np.abs(fk - self.joints).max()) if self.num_frames else 0.0

    # --- io --------------------------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """Write atomically: a crash never leaves a partial ``.npz`` under the final name."""
        path = Path(path)
        with atomic_write(path, "wb") as f:
            write_npz_deterministic(
                f,
                joints=self.joints,
                rotations=self.rotations,
                fps=np.float64(self.fps),
                name=np.str_(self.name),
                source=np.str_(self.source),
                licence=np.str_(self.licence),
                virtual=self.virtual,
            )
        return path

    @classmethod
    def load(cls, path: str | Path) -> MotionClip:
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as data:
                missing = [k for k in REQUIRED_KEYS if k not in data.files]
                if missing:
                    raise ClipError(f"{path}: not a native clip, missing keys {missing}")
                fields = {k: data[k] for k in REQUIRED_KEYS}
        except ClipError:
            raise
        except (OSError, ValueError, EOFError) as e:
            raise ClipError(
                f"{path}: unreadable npz: {npz_problem(e, path)}: check the file (re-export it)"
            ) from None
        try:
            return cls(
                joints=fields["joints"],
                rotations=fields["rotations"],
                fps=float(fields["fps"]),
                name=str(fields["name"]),
                source=str(fields["source"]),
                licence=str(fields["licence"]),
                virtual=fields["virtual"],
            )
        except ClipError as e:
            raise ClipError(f"{path}: {e}") from e


def write_npz_deterministic(f: BinaryIO, **arrays: np.ndarray) -> None:
    """Like ``np.savez_compressed`` but byte-identical for identical arrays (fixed zip timestamps),
    so manifests can carry stable sha256 sums."""
    with zipfile.ZipFile(f, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for key, value in arrays.items():
            info = zipfile.ZipInfo(f"{key}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.asanyarray(value), allow_pickle=False)
            zf.writestr(info, buf.getvalue())


def validation_problem(
    joints: np.ndarray, rotations: np.ndarray, fps: float, virtual: np.ndarray
) -> str | None:
    """A one-line description of what is wrong with these arrays, or None."""
    if joints.ndim != 3 or joints.shape[1:] != (NUM_JOINTS, 3):
        return f"joints must be (T, 22, 3), got {joints.shape}"
    if rotations.shape != (joints.shape[0], NUM_JOINTS, 3, 3):
        return f"rotations must be ({joints.shape[0]}, 22, 3, 3), got {rotations.shape}"
    if joints.shape[0] == 0:
        return "zero-length clip"
    if not (np.isfinite(joints).all() and np.isfinite(rotations).all()):
        return "contains NaN or Inf"
    if not np.isfinite(fps) or fps <= 0:
        return f"fps must be positive, got {fps}"
    if virtual.shape != (NUM_JOINTS,):
        return f"virtual must be (22,), got {virtual.shape}"
    det = np.linalg.det(rotations.reshape(-1, 3, 3).astype(np.float64))
    if np.abs(det - 1.0).max() > 1e-2:
        return "rotations are not proper rotation matrices (det != 1)"
    return None
