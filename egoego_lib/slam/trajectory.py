"""The trajectory file (DESIGN.md's contract) and its conversions.

A trajectory is a timed sequence of poses ``T_<frame>_<body>``: ``p`` is the body's position in
``frame`` and ``q_wxyz`` its orientation (body -> frame, scalar-first, :mod:`egoego_lib.conventions`).
The file is an ``.npz`` with ``t`` (T,) seconds, ``p`` (T, 3), ``q_wxyz`` (T, 4), ``frame`` (str, e.g.
``"world"`` or ``"slam"``), ``scale_known`` (bool: are ``p``'s units metres?) and, optionally,
``segment`` (T,) int32. Frames without a pose have NaN in ``p`` and ``q_wxyz`` and segment -1.

Segments: a monocular SLAM run can break into pieces that each live in their own similarity gauge
(own origin, rotation and scale). ``segment[i] = k`` puts frame i in piece k; only poses with the same
segment id may be compared with each other. A trajectory without ``segment`` is one piece.

Head <-> camera: ``T_frame_head = T_frame_cam @ inv(T_head_cam)``. The extrinsic's translation (eyes
8 cm above, 9 cm in front of the head joint) is in metres, so in a frame of unknown scale it must be
multiplied by the frame's units per metre; :meth:`Trajectory.camera_to_head` asks for that number
instead of silently mixing units.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from jaxtyping import Float, Int

from egoego_lib.atomic import atomic_write
from egoego_lib.conventions import FPS, assert_shape
from egoego_lib.geometry.rotations import matrix_to_quat, quat_slerp, quat_to_matrix
from egoego_lib.geometry.transforms import invert_transform, make_transform

Array = np.ndarray

TRAJECTORY_KEYS = ("t", "p", "q_wxyz", "frame", "scale_known")
"""Keys every trajectory file has (``segment`` is optional)."""


class TrajectoryError(ValueError):
    """A trajectory (or its file) is malformed; the message names the file and the field."""


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Poses over time in one named frame; NaN rows are frames without a pose."""

    t: Float[Array, " T"]
    """(T,) timestamps, seconds."""
    p: Float[Array, "T 3"]
    """(T, 3) positions in ``frame`` (metres if ``scale_known``, else arbitrary units)."""
    q_wxyz: Float[Array, "T 4"]
    """(T, 4) unit quaternions, body -> ``frame``, scalar first."""
    frame: str = "world"
    """The frame the poses live in: ``world`` (z up, metres), ``slam`` (an arbitrary similarity gauge)..."""
    scale_known: bool = True
    """Whether ``p`` is in metres."""
    segment: Int[Array, " T"] | None = field(default=None)
    """(T,) piece of each frame (-1 = no pose); None = one piece (0 where a pose exists)."""

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=np.float64)
        p = np.asarray(self.p, dtype=np.float64)
        q = np.asarray(self.q_wxyz, dtype=np.float64)
        n = len(t)
        try:
            assert_shape("t", t, (n,))
            assert_shape("p", p, (n, 3))
            assert_shape("q_wxyz", q, (n, 4))
        except ValueError as e:
            raise TrajectoryError(f"trajectory: {e}") from None
        missing_p, missing_q = ~np.isfinite(p).all(1), ~np.isfinite(q).all(1)
        if np.any(missing_p != missing_q):
            raise TrajectoryError("trajectory: p and q_wxyz must be NaN on the same frames")
        norms = np.linalg.norm(q[~missing_q], axis=1)
        if len(norms) and np.abs(norms - 1.0).max() > 1e-3:
            raise TrajectoryError(
                f"trajectory: q_wxyz must be unit quaternions (|q| up to {norms.max():.4f})"
            )
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "p", p)
        object.__setattr__(self, "q_wxyz", q)
        object.__setattr__(self, "frame", str(self.frame))
        object.__setattr__(self, "scale_known", bool(self.scale_known))
        if self.segment is not None:
            seg = np.asarray(self.segment)
            if seg.shape != (n,) or not np.issubdtype(seg.dtype, np.integer):
                raise TrajectoryError(
                    f"trajectory: segment must be (T,) integers, got {seg.dtype} {seg.shape}"
                )
            if np.any((seg < 0) != missing_p):
                raise TrajectoryError("trajectory: segment must be -1 exactly on the frames without a pose")
            object.__setattr__(self, "segment", seg.astype(np.int32))

    # --- construction ----------------------------------------------------------------------------
    @classmethod
    def from_matrices(
        cls,
        T_frame_body: Float[Array, "T 4 4"],
        fps: float = FPS,
        frame: str = "world",
        scale_known: bool = True,
        t: Float[Array, " T"] | None = None,
        segment: Int[Array, " T"] | None = None,
    ) -> Trajectory:
        """From (T, 4, 4) poses (NaN matrices = no pose); timestamps ``t`` default to ``i / fps``."""
        T = np.asarray(T_frame_body, dtype=np.float64)
        assert_shape("T_frame_body", T, (None, 4, 4))
        ok = np.isfinite(T).all(axis=(1, 2))
        p = np.full((len(T), 3), np.nan)
        q = np.full((len(T), 4), np.nan)
        p[ok] = T[ok, :3, 3]
        q[ok] = matrix_to_quat(T[ok, :3, :3])
        times = np.arange(len(T)) / float(fps) if t is None else np.asarray(t, dtype=np.float64)
        return cls(times, p, q, frame, scale_known, segment)

    # --- views -----------------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.t)

    @property
    def valid(self) -> Array:
        """(T,) bool: frames with a pose."""
        return np.asarray(np.isfinite(self.p).all(axis=1))

    @property
    def segments(self) -> Int[Array, " T"]:
        """(T,) segment ids, -1 without a pose (0 everywhere else when the file had none)."""
        if self.segment is not None:
            return self.segment
        return np.where(self.valid, 0, -1).astype(np.int32)

    def matrices(self) -> Float[Array, "T 4 4"]:
        """(T, 4, 4) ``T_frame_body``; NaN matrices where there is no pose."""
        out = np.full((len(self), 4, 4), np.nan)
        ok = self.valid
        out[ok] = make_transform(quat_to_matrix(self.q_wxyz[ok]), self.p[ok])
        return out

    def select(self, mask_or_index: Array | slice) -> Trajectory:
        """The frames picked by a boolean mask, an index array or a slice (timestamps kept)."""
        seg = None if self.segment is None else self.segment[mask_or_index]
        return replace(
            self,
            t=self.t[mask_or_index],
            p=self.p[mask_or_index],
            q_wxyz=self.q_wxyz[mask_or_index],
            segment=seg,
        )

    def split_segments(self) -> list[Trajectory]:
        """One trajectory per segment (frames of that segment only), largest first."""
        seg = self.segments
        ids = [int(k) for k in np.unique(seg) if k >= 0]
        ids.sort(key=lambda k: -int(np.sum(seg == k)))
        return [self.select(seg == k) for k in ids]

    # --- head <-> camera -------------------------------------------------------------------------
    def camera_to_head(
        self, T_head_cam: Float[Array, "4 4"], units_per_metre: float | None = None
    ) -> Trajectory:
        """``T_frame_head = T_frame_cam @ inv(T_head_cam)`` for a camera trajectory.

        ``units_per_metre``: how many of this frame's length units make a metre (1 for metric frames;
        for SLAM, e.g. ``Sim3.scale`` of the ground-truth -> SLAM alignment, or 1 / HeadNet's scale).
        Required when ``scale_known`` is False, because the eye offset is in metres.
        """
        return self._rebase(invert_transform(np.asarray(T_head_cam, dtype=np.float64)), units_per_metre)

    def head_to_camera(
        self, T_head_cam: Float[Array, "4 4"], units_per_metre: float | None = None
    ) -> Trajectory:
        """``T_frame_cam = T_frame_head @ T_head_cam`` for a head trajectory (see :meth:`camera_to_head`)."""
        return self._rebase(np.asarray(T_head_cam, dtype=np.float64), units_per_metre)

    def _rebase(self, T_body_new: Array, units_per_metre: float | None) -> Trajectory:
        assert_shape("T_head_cam", T_body_new, (4, 4))
        if units_per_metre is None:
            if not self.scale_known:
                raise TrajectoryError(
                    f"trajectory in frame {self.frame!r} has unknown scale: pass units_per_metre "
                    "(e.g. the Sim(3) scale to ground truth, or from a scale estimator) to move the camera "
                    "to the head; the rotation alone does not need it"
                )
            units_per_metre = 1.0
        T = T_body_new.copy()
        T[:3, 3] *= float(units_per_metre)
        return Trajectory.from_matrices(
            self.matrices() @ T,
            frame=self.frame,
            scale_known=self.scale_known,
            t=self.t,
            segment=self.segment,
        )

    # --- files -----------------------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """Write the ``.npz`` atomically (a crash never leaves a partial file)."""
        path = Path(path)
        if path.suffix != ".npz":
            raise TrajectoryError(f"{path}: a trajectory file must end in .npz")
        arrays = {
            "t": self.t,
            "p": self.p,
            "q_wxyz": self.q_wxyz,
            "frame": np.str_(self.frame),
            "scale_known": np.bool_(self.scale_known),
        }
        if self.segment is not None:
            arrays["segment"] = self.segment
        with atomic_write(path, "wb") as f:
            np.savez(f, **arrays)  # pyright: ignore[reportArgumentType]
        return path

    @classmethod
    def load(cls, path: str | Path) -> Trajectory:
        """Read a trajectory ``.npz`` (no pickles); errors name the file and the missing field."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no such trajectory file")
        with np.load(path, allow_pickle=False) as data:
            missing = [k for k in TRAJECTORY_KEYS if k not in data]
            if missing:
                raise TrajectoryError(
                    f"{path}: missing field(s) {missing} (a trajectory needs {TRAJECTORY_KEYS})"
                )
            try:
                return cls(
                    data["t"],
                    data["p"],
                    data["q_wxyz"],
                    str(data["frame"]),
                    bool(data["scale_known"]),
                    data["segment"] if "segment" in data else None,
                )
            except TrajectoryError as e:
                raise TrajectoryError(f"{path}: {e}") from None


def interpolate_poses(
    T_frame_body: Float[Array, "T 4 4"], known: Array, max_gap: int, fillable: Array | None = None
) -> tuple[Float[Array, "T 4 4"], Array]:
    """Fill runs of at most ``max_gap`` unknown frames between two known frames.

    Positions are interpolated linearly, rotations by slerp, in the frame index. Runs longer than
    ``max_gap`` and frames before the first / after the last known frame stay NaN (no extrapolation).
    With ``fillable`` (T,) bool, a gap is filled only if every frame in it is fillable.
    Returns the filled poses and a (T,) mask of the frames that were filled.
    """
    T = np.array(T_frame_body, dtype=np.float64)
    known = np.asarray(known, dtype=bool)
    assert_shape("T_frame_body", T, (len(known), 4, 4))
    fillable = np.ones(len(known), dtype=bool) if fillable is None else np.asarray(fillable, dtype=bool)
    filled = np.zeros(len(known), dtype=bool)
    idx = np.flatnonzero(known)
    for a, b in itertools.pairwise(idx):
        gap = int(b - a - 1)
        if gap == 0 or gap > max_gap or not fillable[a + 1 : b].all():
            continue
        w = (np.arange(a + 1, b) - a) / (b - a)
        qa, qb = matrix_to_quat(T[a, :3, :3]), matrix_to_quat(T[b, :3, :3])
        R = quat_to_matrix(quat_slerp(np.broadcast_to(qa, (gap, 4)), np.broadcast_to(qb, (gap, 4)), w))
        p = (1.0 - w)[:, None] * T[a, :3, 3] + w[:, None] * T[b, :3, 3]
        T[a + 1 : b] = make_transform(R, p)
        filled[a + 1 : b] = True
    return T, filled
