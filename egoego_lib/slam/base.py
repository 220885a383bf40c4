"""The SLAM backend protocol and its result.

A backend turns frames plus intrinsics into camera poses **up to a similarity transform**:
``T_slam_cam`` maps OpenCV camera coordinates into the backend's own frame ("slam": arbitrary origin,
orientation and scale; gravity unknown). Downstream (GravityNet, HeadNet's scale) resolves that gauge.

Pieces and gauges: when tracking breaks, a backend may return several reconstructions, each in its
own gauge. :class:`SlamResult` keeps one pose per frame (from the largest reconstruction that has
it), fills short gaps by interpolation and splits the rest into :class:`Segment` s: maximal runs of
consecutive frames with poses from one gauge. Poses of different gauges must not be compared.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np
from jaxtyping import Bool, Float, Int, UInt8

from egoego_lib.atomic import atomic_write
from egoego_lib.conventions import FPS
from egoego_lib.geometry.transforms import Sim3
from egoego_lib.slam.intrinsics import Intrinsics
from egoego_lib.slam.trajectory import Trajectory

Array = np.ndarray


class SlamError(RuntimeError):
    """SLAM failed (nothing registered), or a strict quality check failed; the message says why."""


class SlamInputError(ValueError):
    """Unusable SLAM input (unreadable video, too few frames, nothing to track); says what to do."""


class SlamQualityWarning(UserWarning):
    """A SLAM input or result is degraded (black frames, few frames registered, jumps...)."""


class BackendUnavailable(ImportError):
    """An optional backend's package is not installed; the message says how to get it."""


@dataclass(frozen=True)
class Segment:
    """A run of consecutive frames whose poses share one gauge."""

    index: int
    start: int
    """First frame."""
    stop: int
    """One past the last frame."""
    gauge: int
    """Which reconstruction the poses come from (0 = the largest); equal gauges share one frame."""
    registered: int
    """Frames in the run that the backend registered (the rest were interpolated)."""

    @property
    def num_frames(self) -> int:
        return self.stop - self.start


@dataclass(frozen=True, eq=False)
class SlamResult:
    """Per-frame camera poses in the SLAM frame, what was registered, and how it went."""

    T_slam_cam: Float[Array, "T 4 4"]
    """Camera -> SLAM frame; NaN matrices for frames without a pose."""
    registered: Bool[Array, " T"]
    """Frames the backend itself localised."""
    interpolated: Bool[Array, " T"]
    """Frames filled by interpolation across a short gap (see ``QualityConfig.max_gap``)."""
    segment: Int[Array, " T"]
    """Segment index per frame, -1 without a pose."""
    segments: tuple[Segment, ...]
    """Largest first."""
    backend: str
    fps: float = FPS
    points: Float[Array, "N 3"] = field(default_factory=lambda: np.zeros((0, 3), np.float32))
    """Sparse 3D points (for visualisation), each in the gauge ``points_gauge`` says."""
    points_gauge: Int[Array, " N"] = field(default_factory=lambda: np.zeros(0, np.int32))
    points_rgb: UInt8[Array, "N 3"] = field(default_factory=lambda: np.zeros((0, 3), np.uint8))
    timings: dict[str, float] = field(default_factory=dict)
    """Seconds per stage (``total`` included)."""
    diagnostics: dict[str, Any] = field(default_factory=dict)
    """Backend-specific facts (mapper used, reprojection error, models...); JSON-serialisable."""
    warnings: tuple[str, ...] = ()
    """What the quality checks found degraded (also issued as :class:`SlamQualityWarning`)."""
    scale_known: bool = False
    """Monocular SLAM never knows the metric scale."""
    true_gauge: Sim3 | None = None
    """Simulated backends only: the world -> SLAM similarity (``p_slam = s R p_world + t``)."""

    @property
    def num_frames(self) -> int:
        return len(self.registered)

    @property
    def valid(self) -> Bool[Array, " T"]:
        """Frames with a pose (registered or interpolated)."""
        return self.segment >= 0

    @property
    def registered_fraction(self) -> float:
        return float(np.mean(self.registered))

    @property
    def main_segment(self) -> Segment:
        if not self.segments:
            raise SlamError(f"{self.backend}: no frame has a pose")
        return self.segments[0]

    def trajectory(self, main_only: bool = False) -> Trajectory:
        """The camera trajectory (frame ``"slam"``, scale unknown) with segment ids;
        ``main_only`` keeps only the largest segment's poses (NaN elsewhere)."""
        T = self.T_slam_cam.copy()
        seg = self.segment.copy()
        if main_only:
            keep = seg == self.main_segment.index
            T[~keep] = np.nan
            seg = np.where(keep, 0, -1)
        return Trajectory.from_matrices(
            T, fps=self.fps, frame="slam", scale_known=self.scale_known, segment=seg
        )

    def summary(self) -> dict[str, Any]:
        """A JSON-friendly digest (what the CLI prints)."""
        return {
            "backend": self.backend,
            "frames": self.num_frames,
            "registered": int(self.registered.sum()),
            "interpolated": int(self.interpolated.sum()),
            "segments": [
                {"start": s.start, "stop": s.stop, "gauge": s.gauge, "registered": s.registered}
                for s in self.segments
            ],
            "points": len(self.points),
            "timings_s": {k: round(v, 3) for k, v in self.timings.items()},
            "warnings": list(self.warnings),
            **{
                k: v
                for k, v in self.diagnostics.items()
                if k in ("mapper", "reprojection_error_px", "fallback", "stride", "mapped_frames", "chunks")
            },
        }

    def save(self, path: str | Path) -> Path:
        """Everything (poses, masks, segments, points, timings, diagnostics) in one ``.npz``, atomically."""
        meta = {
            "backend": self.backend,
            "fps": self.fps,
            "segments": [asdict(s) for s in self.segments],
            "timings": self.timings,
            "diagnostics": self.diagnostics,
            "warnings": list(self.warnings),
            "scale_known": self.scale_known,
            "true_gauge": None
            if self.true_gauge is None
            else {
                "scale": self.true_gauge.scale,
                "R": self.true_gauge.R.tolist(),
                "t": self.true_gauge.t.tolist(),
            },
        }
        arrays = {
            "T_slam_cam": self.T_slam_cam,
            "registered": self.registered,
            "interpolated": self.interpolated,
            "segment": self.segment,
            "points": self.points,
            "points_gauge": self.points_gauge,
            "points_rgb": self.points_rgb,
            "meta": np.str_(json.dumps(meta, default=_json_default)),
        }
        with atomic_write(path, "wb") as f:
            np.savez_compressed(f, **arrays)  # pyright: ignore[reportArgumentType]
        return Path(path)

    @classmethod
    def load(cls, path: str | Path) -> SlamResult:
        with np.load(Path(path), allow_pickle=False) as data:
            meta = json.loads(str(data["meta"]))
            g = meta["true_gauge"]
            return cls(
                T_slam_cam=data["T_slam_cam"],
                registered=data["registered"],
                interpolated=data["interpolated"],
                segment=data["segment"],
                segments=tuple(Segment(**s) for s in meta["segments"]),
                backend=meta["backend"],
                fps=float(meta["fps"]),
                points=data["points"],
                points_gauge=data["points_gauge"],
                points_rgb=data["points_rgb"],
                timings=meta["timings"],
                diagnostics=meta["diagnostics"],
                warnings=tuple(meta["warnings"]),
                scale_known=bool(meta["scale_known"]),
                true_gauge=None
                if g is None
                else Sim3(float(g["scale"]), np.asarray(g["R"]), np.asarray(g["t"])),
            )


def _json_default(value: Any) -> Any:
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON-serialisable: {type(value).__name__}")


@runtime_checkable
class SlamBackend(Protocol):
    """Frames + intrinsics -> camera trajectory up to a similarity transform."""

    name: str

    def run(self, frames: UInt8[Array, "T H W 3"], K: Intrinsics, fps: float = FPS) -> SlamResult:
        """Track (T, H, W, 3) uint8 RGB frames; raise :class:`SlamError` if nothing is registered."""
        ...
