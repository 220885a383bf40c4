"""Long videos in bounded time and memory: SLAM on overlapping chunks, merged by similarity transforms.

Global structure from motion over a whole video grows faster than linearly with its length (on the
long-walk test video, 3x the frames took 5x the time, mostly in global mapping), and every frame's image
and features are held at once. For a long video the backend instead maps **chunks** of ``chunk`` frames
that overlap by ``overlap`` frames, one after the other, each in its own gauge, and merges them:

1. :func:`chunk_ranges`: ``[a, b)`` windows of ``chunk`` frames, each starting ``chunk - overlap`` after
   the previous; the last one is stretched to the end instead of leaving a short tail.
2. :func:`align_to_track`: the similarity (Sim(3)) that maps a chunk's gauge into the merged track's, by
   Umeyama on the camera centres of the frames both have; accepted only when at least ``min_common``
   frames are shared and the aligned cameras agree in position (residual <= ``max_residual`` of the shared
   path's extent) and orientation (median <= ``max_rotation_deg``); between those and the loose limits
   (``loose_residual``, ``loose_rotation_deg``) it is joined **loosely** (recorded, and the backend warns):
   a split would leave every later frame outside the main segment, which stage 1 only dead-reckons. A chunk
   beyond the loose limits starts a new gauge: the merged result then has several segments, and the usual
   checks say so. (On the 2-minute long walk, one overlap of 30 mapped frames disagreed by 19 % of its
   extent at a chunk border, where structure from motion is weakest.)
3. :func:`merge_chunks`: in an overlap, frames before its middle keep the earlier chunk's pose and later
   frames take the new chunk's (each pose is then at least ``overlap / 2`` frames from its chunk's border,
   where structure from motion is weakest).

Time and memory then grow linearly with the video (a chunk's cost is fixed); drift between chunks is
what the similarity fits leave, and is reported per minute by ``bench/bench_infer.py``. Frame strides
(mapping every k-th frame and interpolating the rest) are :func:`expand_strided`.

Everything here is plain numpy on pose arrays (``NaN`` = no pose), so it is tested without pycolmap.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from jaxtyping import Float

from egoego_lib.geometry.rotations import relative_angle
from egoego_lib.geometry.transforms import Sim3, umeyama
from egoego_lib.slam.trajectory import interpolate_poses

Array = np.ndarray


def chunk_ranges(num_frames: int, chunk: int, overlap: int) -> list[tuple[int, int]]:
    """``[a, b)`` chunks covering ``num_frames`` (module docstring, step 1); one chunk if it is short."""
    if chunk < 2 or not 0 <= overlap < chunk:
        raise ValueError(f"need chunk >= 2 and 0 <= overlap < chunk, got chunk={chunk}, overlap={overlap}")
    if num_frames <= chunk:
        return [(0, num_frames)]
    step = chunk - overlap
    out = []
    a = 0
    while True:
        b = a + chunk
        if b >= num_frames or num_frames - (b - overlap) < chunk // 2:
            out.append((a, num_frames))  # the last chunk takes the tail rather than leave a short one
            return out
        out.append((a, b))
        a += step


def _finite(T: Array) -> Array:
    return np.isfinite(T).all(axis=(1, 2))


def apply_sim3(S: Sim3, T: Float[Array, "T 4 4"]) -> Float[Array, "T 4 4"]:
    """Camera poses moved by a similarity: ``R' = S.R R``, ``p' = s S.R p + t`` (NaN stays NaN)."""
    out = np.array(T, dtype=np.float64)
    out[:, :3, :3] = S.apply_rotation(T[:, :3, :3])
    out[:, :3, 3] = S.apply(T[:, :3, 3])
    return out


@dataclass(frozen=True)
class ChunkAlignment:
    """How one chunk joined the merged track."""

    sim3: Sim3 | None
    """Chunk gauge -> merged gauge; None when it did not align (a new gauge starts)."""
    common: int
    """Frames both had a pose for."""
    residual: float
    """RMS camera-centre residual after the fit / extent of the shared path (NaN when not fitted)."""
    rotation_deg: float
    """Median orientation disagreement after the fit, degrees (NaN when not fitted)."""
    reason: str
    """Why it was rejected ("" when it aligned; "loose: ..." when it was joined loosely)."""

    @property
    def loose(self) -> bool:
        return self.sim3 is not None and self.reason.startswith("loose")


def align_to_track(
    track: Float[Array, "T 4 4"],
    chunk: Float[Array, "T 4 4"],
    min_common: int = 10,
    max_residual: float = 0.05,
    max_rotation_deg: float = 5.0,
    loose_residual: float | None = None,
    loose_rotation_deg: float | None = None,
) -> ChunkAlignment:
    """The Sim(3) taking ``chunk``'s gauge into ``track``'s, from the frames both have (module docstring).
    Without loose limits, only the strict ones apply."""
    both = np.flatnonzero(_finite(track) & _finite(chunk))
    if len(both) < min_common:
        return ChunkAlignment(None, len(both), np.nan, np.nan, f"{len(both)} shared frames < {min_common}")
    dst, src = track[both, :3, 3], chunk[both, :3, 3]
    extent = float(np.linalg.norm(dst.max(0) - dst.min(0)))
    if extent < 1e-9:
        return ChunkAlignment(None, len(both), np.nan, np.nan, "the shared frames do not move")
    # Rotation from the orientations (well posed even on a straight shared path), then scale and
    # translation from the centres given it.
    M = np.einsum("nij,nkj->ik", track[both, :3, :3], chunk[both, :3, :3])
    U, _, Vt = np.linalg.svd(M)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    R = U @ D @ Vt
    xs, xd = src - src.mean(0), dst - dst.mean(0)
    denom = float((xs**2).sum())
    if denom < 1e-18:
        return ChunkAlignment(None, len(both), np.nan, np.nan, "the chunk's shared frames do not move")
    s = float(np.einsum("ni,ni->", xd, xs @ R.T)) / denom
    if s <= 0:
        S = umeyama(src, dst)
    else:
        S = Sim3(s, R, dst.mean(0) - s * R @ src.mean(0))
    moved = apply_sim3(S, chunk[both])
    rms = float(np.sqrt(np.mean(np.sum((moved[:, :3, 3] - dst) ** 2, axis=1))))
    residual = rms / extent
    rot = float(np.degrees(np.median(relative_angle(moved[:, :3, :3], track[both, :3, :3]))))
    spread = float(np.sqrt(np.mean(np.sum(xd**2, axis=1))))
    if rms > 0.5 * spread:  # the fit explains little of the shared path (e.g. collapsed it to a point)
        return ChunkAlignment(
            None, len(both), residual, rot, f"the shared frames do not fit ({rms / spread:.2f})"
        )
    problems = []
    if residual > max_residual:
        problems.append(f"residual {residual:.3f} > {max_residual}")
    if rot > max_rotation_deg:
        problems.append(f"rotation {rot:.1f} deg > {max_rotation_deg}")
    if not problems:
        return ChunkAlignment(S, len(both), residual, rot, "")
    lr = max_residual if loose_residual is None else loose_residual
    lrot = max_rotation_deg if loose_rotation_deg is None else loose_rotation_deg
    if residual <= lr and rot <= lrot:
        return ChunkAlignment(S, len(both), residual, rot, "loose: " + ", ".join(problems))
    return ChunkAlignment(None, len(both), residual, rot, ", ".join(problems))


@dataclass(frozen=True)
class JoinLimits:
    """When a chunk joins the track (:func:`align_to_track`'s limits)."""

    min_common: int = 10
    max_residual: float = 0.05
    max_rotation_deg: float = 5.0
    loose_residual: float | None = 0.3
    loose_rotation_deg: float | None = 10.0


class ChunkMerger:
    """Chunks added one at a time (module docstring, steps 2-3): :meth:`trial` says how the next chunk
    would join without changing anything, :meth:`add` joins it (or starts a new gauge)."""

    def __init__(self, limits: JoinLimits | None = None) -> None:
        self.limits = limits or JoinLimits()
        self.models: list[Array] = []
        """The merged models (full length, NaN where they have no pose)."""
        self.into: list[int] = []
        """The model each chunk went into."""
        self.alignments: list[ChunkAlignment] = []
        self._prev_stop = 0

    def trial(self, chunk: Float[Array, "T 4 4"]) -> ChunkAlignment:
        """The alignment ``chunk`` would get (the identity for the first chunk)."""
        if not self.models:
            return ChunkAlignment(Sim3.identity(), int(_finite(chunk).sum()), 0.0, 0.0, "")
        lim = self.limits
        return align_to_track(
            self.models[-1],
            chunk,
            lim.min_common,
            lim.max_residual,
            lim.max_rotation_deg,
            lim.loose_residual,
            lim.loose_rotation_deg,
        )

    def add(
        self, chunk: Float[Array, "T 4 4"], frames: tuple[int, int], alignment: ChunkAlignment | None = None
    ) -> ChunkAlignment:
        """Join ``chunk`` (mapped frames ``frames = (a, b)``) with ``alignment`` (default: :meth:`trial`'s)."""
        al = self.trial(chunk) if alignment is None else alignment
        self.alignments.append(al)
        a, b = frames
        if not self.models or al.sim3 is None:
            self.models.append(np.array(chunk, dtype=np.float64))
        else:
            current = self.models[-1]
            moved = apply_sim3(al.sim3, chunk)
            switch = a + (self._prev_stop - a) // 2  # the middle of the overlap
            take = _finite(moved) & ((np.arange(len(moved)) >= switch) | ~_finite(current))
            current[take] = moved[take]
        self.into.append(len(self.models) - 1)
        self._prev_stop = b
        return al


def merge_chunks(
    chunks: list[Float[Array, "T 4 4"]],
    ranges: list[tuple[int, int]],
    limits: JoinLimits | None = None,
) -> tuple[list[Array], list[int], list[ChunkAlignment]]:
    """Merge each chunk's main model (full-length arrays, NaN outside the chunk) into as few gauges as
    alignment allows (module docstring, steps 2-3; :class:`ChunkMerger` all at once).

    Returns the merged models (full length), the model each chunk went into, and each chunk's alignment
    (the first chunk's is the identity).
    """
    if len(chunks) != len(ranges) or not chunks:
        raise ValueError(f"need one pose array per range, got {len(chunks)} and {len(ranges)}")
    merger = ChunkMerger(limits)
    for chunk, frames in zip(chunks, ranges, strict=True):
        merger.add(chunk, frames)
    return merger.models, merger.into, merger.alignments


def expand_strided(
    T_sub: Float[Array, "M 4 4"], frames: Array, num_frames: int
) -> tuple[Float[Array, "T 4 4"], Array]:
    """Poses of every frame from poses of the frames ``frames`` (a strided subset): the frames in between
    are interpolated (positions linearly, rotations by slerp) when both neighbours have a pose.

    Returns the (num_frames, 4, 4) poses and a (num_frames,) mask of the interpolated frames.
    """
    frames = np.asarray(frames, dtype=np.int64)
    if len(frames) != len(T_sub):
        raise ValueError(f"{len(T_sub)} poses for {len(frames)} frames")
    T = np.full((num_frames, 4, 4), np.nan)
    T[frames] = T_sub
    gap = int(np.max(np.diff(frames))) - 1 if len(frames) > 1 else 0
    known = _finite(T)
    filled_T, filled = interpolate_poses(T, known, max(gap, 0))
    # Only bridge gaps between two consecutive strided frames, never a gap SLAM itself left.
    strided = np.zeros(num_frames, dtype=bool)
    strided[frames] = True
    ok = np.zeros(num_frames, dtype=bool)
    for a, b in itertools.pairwise(frames):
        if known[a] and known[b]:
            ok[a + 1 : b] = True
    filled &= ok & ~strided
    T[filled] = filled_T[filled]
    return T, filled
