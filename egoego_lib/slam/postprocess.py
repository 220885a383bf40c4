"""From a backend's reconstructions to one :class:`SlamResult`: ownership, gap filling, segments, checks.

1. Reconstructions (gauges) are ranked by how many frames they registered; each frame takes its pose
   from the largest one that has it. Reconstructions with fewer than ``min_model_frames`` frames are
   dropped (their gauge is too weakly constrained to be useful).
2. Gaps of at most ``max_gap`` frames (default 5 = 1/6 s at 30 fps) between two frames of the same
   gauge, with no pose from any gauge inside, are filled: positions linearly, rotations by slerp.
   Longer gaps are not filled: the trajectory is split there.
3. Segments are the maximal runs of consecutive frames with poses from one gauge.
4. Checks (never a silent garbage trajectory): nothing registered raises :class:`SlamError`; a low
   registered fraction, several segments, a high reprojection error, frames that see very few 3D
   points (weakly constrained; on ARES-style clips these went with 3-9 % ATE), or jumps (a step much longer
   than the segment's typical step, or a rotation faster than ``max_rotation_step_deg`` per frame)
   give a :class:`SlamQualityWarning` that says what is degraded, or raise with ``strict``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from jaxtyping import Float

from egoego_lib.geometry.rotations import relative_angle
from egoego_lib.slam.base import Segment, SlamError, SlamQualityWarning, SlamResult
from egoego_lib.slam.trajectory import interpolate_poses

Array = np.ndarray


@dataclass(frozen=True)
class QualityConfig:
    """Gap filling and the sanity checks every backend's result goes through."""

    max_gap: int = 5
    """Longest run of unregistered frames bridged by interpolation (5 frames = 1/6 s at 30 fps)."""
    min_model_frames: int = 5
    """Reconstructions with fewer registered frames are dropped."""
    min_registered_fraction: float = 0.8
    """Warn when fewer frames than this are registered."""
    max_reprojection_px: float = 1.5
    """Warn when the mean reprojection error of the main reconstruction is larger (pixels)."""
    jump_factor: float = 8.0
    """A step longer than this many times the segment's median step (and than 5 % of its extent) is a jump."""
    min_points_per_frame: int = 10
    """Registered frames that see fewer 3D points than this are weakly constrained (backends that
    report points per frame): dropped (then bridged like any gap) or, without ``drop_weak_frames``,
    kept with a warning. On the 150-frame bench clip, 15 such frames at its end carried 37 cm errors."""
    drop_weak_frames: bool = True
    """Drop the weakly constrained frames (see ``min_points_per_frame``) instead of keeping them."""
    max_rotation_step_deg: float = 25.0
    """A rotation between consecutive frames larger than this (degrees; 750 deg/s at 30 fps) is a jump."""
    strict: bool = False
    """Raise :class:`SlamError` instead of warning when a check fails."""

    def __post_init__(self) -> None:
        if self.max_gap < 0:
            raise ValueError(f"max_gap must be >= 0, got {self.max_gap}")
        if not 0.0 <= self.min_registered_fraction <= 1.0:
            raise ValueError(f"min_registered_fraction must be in [0, 1], got {self.min_registered_fraction}")


def _runs(values: Array) -> list[tuple[int, int, int]]:
    """(start, stop, value) of maximal runs of equal values >= 0."""
    out, start = [], 0
    for i in range(1, len(values) + 1):
        if i == len(values) or values[i] != values[start]:
            if values[start] >= 0:
                out.append((start, i, int(values[start])))
            start = i
    return out


def assemble(
    poses_per_model: list[Float[Array, "T 4 4"]],
    config: QualityConfig,
) -> tuple[Array, Array, Array, Array, tuple[Segment, ...], list[int]]:
    """Merge per-reconstruction poses (NaN = not in that reconstruction) into one track.

    Returns ``T_slam_cam``, ``registered``, ``interpolated``, ``segment``, the segments (largest
    first) and the order of the kept models (``gauge g`` = ``poses_per_model[order[g]]``).
    """
    if not poses_per_model:
        raise SlamError("no reconstruction")
    n = len(poses_per_model[0])
    counts = [int(np.isfinite(P).all(axis=(1, 2)).sum()) for P in poses_per_model]
    order = [
        i for i in np.argsort(counts, kind="stable")[::-1] if counts[i] >= max(config.min_model_frames, 1)
    ]
    T = np.full((n, 4, 4), np.nan)
    gauge = np.full(n, -1)
    for g, m in enumerate(order):
        has = np.isfinite(poses_per_model[m]).all(axis=(1, 2)) & (gauge < 0)
        T[has] = poses_per_model[m][has]
        gauge[has] = g
    registered = gauge >= 0
    interpolated = np.zeros(n, dtype=bool)
    for g in range(len(order)):
        mine = gauge == g
        filled_T, filled = interpolate_poses(
            np.where(mine[:, None, None], T, np.nan), mine, config.max_gap, fillable=gauge < 0
        )
        T[filled] = filled_T[filled]
        gauge[filled] = g
        interpolated |= filled
    runs = _runs(gauge)
    runs.sort(key=lambda r: (-(r[1] - r[0]), r[0]))
    segment = np.full(n, -1, dtype=np.int32)
    segments = []
    for k, (a, b, g) in enumerate(runs):
        segment[a:b] = k
        segments.append(Segment(k, a, b, g, int(registered[a:b].sum())))
    return T, registered, interpolated, segment, tuple(segments), [int(m) for m in order]


def find_jumps(T_slam_cam: Array, segment: Array, config: QualityConfig) -> list[str]:
    """Frames where the track jumps (see :class:`QualityConfig`), described per segment."""
    found = []
    for a, b, k in _runs(segment):
        if b - a < 3:
            continue
        p = T_slam_cam[a:b, :3, 3]
        step = np.linalg.norm(np.diff(p, axis=0), axis=1)
        extent = float(np.linalg.norm(p.max(0) - p.min(0)))
        limit = max(config.jump_factor * float(np.median(step)), 0.05 * extent)
        angle = np.degrees(relative_angle(T_slam_cam[a + 1 : b, :3, :3], T_slam_cam[a : b - 1, :3, :3]))
        bad_t = np.flatnonzero(step > limit) + a
        bad_r = np.flatnonzero(angle > config.max_rotation_step_deg) + a
        if len(bad_t):
            found.append(
                f"segment {k}: position jumps after frames {bad_t[:6].tolist()} "
                f"(step up to {step.max() / max(np.median(step), 1e-12):.0f}x the median)"
            )
        if len(bad_r):
            found.append(
                f"segment {k}: rotation jumps after frames {bad_r[:6].tolist()} (up to {angle.max():.0f} deg/frame)"
            )
    return found


def check(
    result: SlamResult,
    config: QualityConfig,
    reprojection_px: float | None = None,
    points_per_frame: Array | None = None,
    dropped: Array | None = None,
) -> SlamResult:
    """Run the checks; returns the result with ``warnings`` set (each also issued as a warning)."""
    if not result.registered.any():
        raise SlamError(
            f"{result.backend}: no frame could be registered (textureless or blurred video, wrong "
            "intrinsics, or too little motion between frames)"
        )
    n = result.num_frames
    found: list[str] = []
    frac = result.registered_fraction
    if frac < config.min_registered_fraction:
        found.append(
            f"only {int(result.registered.sum())} of {n} frames registered ({100 * frac:.0f} % < "
            f"{100 * config.min_registered_fraction:.0f} %)"
        )
    if len(result.segments) > 1:
        parts = ", ".join(f"{s.start}-{s.stop - 1} (gauge {s.gauge})" for s in result.segments[:6])
        found.append(
            f"the trajectory is in {len(result.segments)} segments, each in its own gauge: frames {parts}; "
            f"the main one covers {result.main_segment.num_frames} of {n} frames"
        )
    if reprojection_px is not None and reprojection_px > config.max_reprojection_px:
        found.append(f"mean reprojection error {reprojection_px:.2f} px > {config.max_reprojection_px} px")
    if points_per_frame is not None:
        weak = result.registered & (np.asarray(points_per_frame) < config.min_points_per_frame)
        if weak.any():
            idx = np.flatnonzero(weak)
            found.append(
                f"{len(idx)} registered frames see fewer than {config.min_points_per_frame} 3D points "
                f"(frames {idx[:8].tolist()}{' ...' if len(idx) > 8 else ''}): weakly constrained, the "
                "track there (and its scale) may be off"
            )
    if dropped is not None and dropped.any():
        idx = np.flatnonzero(dropped)
        found.append(
            f"{len(idx)} frames saw fewer than {config.min_points_per_frame} 3D points and were dropped as "
            f"weakly constrained (frames {idx[:8].tolist()}{' ...' if len(idx) > 8 else ''})"
        )
    found += find_jumps(result.T_slam_cam, result.segment, config)
    if found and config.strict:
        raise SlamError(f"{result.backend}: degraded result (strict): " + "; ".join(found))
    for text in found:
        warnings.warn(f"{result.backend}: {text}", SlamQualityWarning, stacklevel=3)
    return replace(result, warnings=tuple(found))


def build_result(
    poses_per_model: list[Float[Array, "T 4 4"]],
    backend: str,
    fps: float,
    config: QualityConfig,
    reprojection_px: float | None = None,
    points_per_frame_per_model: list[Array] | None = None,
    **fields: Any,
) -> tuple[SlamResult, list[int]]:
    """:func:`assemble` + :func:`check` into a :class:`SlamResult` (``fields`` go to its constructor)."""
    n = len(poses_per_model[0]) if poses_per_model else 0
    if not poses_per_model or not any(np.isfinite(P).all(axis=(1, 2)).any() for P in poses_per_model):
        raise SlamError(
            f"{backend}: no frame could be registered out of {n} (textureless or blurred video, wrong "
            "intrinsics, or too little motion between frames)"
        )
    weak = None
    if points_per_frame_per_model is not None and config.drop_weak_frames:
        weak = np.zeros(n, dtype=bool)
        kept = []
        for P, c in zip(poses_per_model, points_per_frame_per_model, strict=True):
            low = np.isfinite(P).all(axis=(1, 2)) & (np.asarray(c) < config.min_points_per_frame)
            weak |= low
            kept.append(np.where(low[:, None, None], np.nan, P))
        poses_per_model = kept
        if not any(np.isfinite(P).all(axis=(1, 2)).any() for P in kept):
            raise SlamError(
                f"{backend}: every registered frame saw fewer than {config.min_points_per_frame} 3D points"
            )
    T, registered, interpolated, segment, segments, order = assemble(poses_per_model, config)
    result = SlamResult(
        T_slam_cam=T,
        registered=registered,
        interpolated=interpolated,
        segment=segment,
        segments=segments,
        backend=backend,
        fps=fps,
        **fields,
    )
    points = None
    if points_per_frame_per_model is not None:  # each frame's count in the model its pose came from
        frame_gauge = np.full(n, -1)
        for seg in segments:
            frame_gauge[seg.start : seg.stop] = seg.gauge
        points = np.zeros(n, dtype=np.int64)
        for g, m in enumerate(order):
            mine = registered & (frame_gauge == g)
            points[mine] = np.asarray(points_per_frame_per_model[m])[mine]
        result.diagnostics["points_per_frame"] = points.tolist()
    dropped = None if weak is None else weak & ~registered  # weak everywhere it was registered
    return check(result, config, reprojection_px, points, dropped), order
