"""Placing a motion in a scene, the ARES recipe (official ``utils/sample_humor_in_replica.py``).

1. Motions are cut into windows of ``window`` frames (150, as the official candidate clips).
2. A window's first pose goes to a random walkable floor point with a random yaw from
   {0, 20, ..., 340} degrees (the official set), its feet on the floor: the window is shifted
   vertically so that the body's lowest surface point touches the floor in its lowest fifth of
   frames (``floor_quantile`` = 0.2 of the per-frame lowest points). The official code keeps the
   clip's own floor (AMASS is floor-normalised); frame 0 alone is a poor reference (a raised
   foot, a jump, a clip that starts on a step), and the capsules' soles sit a few cm below the
   foot joints whatever floor convention an importer used; the quantile handles both.
3. Per frame, ``L_pen(t) = sum_i |min(d_i, 0)|`` over the capsule body's surface points
   (:mod:`egoego_lib.scene.body`, threshold rescaled from SMPL's 2). The window is cut at the first
   frame where ``L_pen`` exceeds the threshold, or where the walk leaves the scene (pelvis no longer
   above floor, or any joint outside the scene bounds); ``drop_frames`` (10) more frames are
   dropped before the cut (also at the end of a window that never gets cut, as the official code),
   and what is left is rejected if shorter than ``min_frames`` (70). The official code tests
   the 70 frames before dropping the 10 (its kept clips are 60-140 frames); here, as the issue
   asks, the test is after (kept clips are 70-140 frames).
4. Up to ``tries`` placements (10) are drawn per window; the first that keeps at least
   ``min_frames`` is accepted. Otherwise the window is rejected with the reason of the longest try.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from egoego_lib.conventions import PELVIS
from egoego_lib.geometry.gravity import yaw_rotation
from egoego_lib.motion.clip import MotionClip
from egoego_lib.scene.base import Scene
from egoego_lib.scene.body import OFFICIAL_PENETRATION_THRESHOLD, BodyPoints, capsule_body

CutReason = Literal["end", "penetration", "left_scene"]


@dataclass(frozen=True)
class PlacementConfig:
    """The placement and penetration filter."""

    window: int = 150
    """Frames per candidate sub-sequence (the official ``eval_qual_samp_len``)."""
    min_frames: int = 70
    """Shortest sequence kept after the cut and the drop."""
    drop_frames: int = 10
    """Frames dropped before the cut (and at the end of an uncut window)."""
    tries: int = 10
    """Random placements tried per window before it is rejected."""
    smpl_threshold: float = OFFICIAL_PENETRATION_THRESHOLD
    """The official L_pen threshold for SMPL's 6890 vertices; rescaled to our point density."""
    floor_quantile: float = 0.2
    """Share of a window's frames whose lowest body point may lie below the floor (see step 2)."""
    yaw_step_deg: float = 20.0
    """Yaws are drawn from multiples of this (official: 0, 20, ..., 340 degrees)."""
    point_spacing: float = 0.03
    """Spacing of the capsule body's surface points, metres (about 1950 points at 3 cm)."""
    chunk: int = 30
    """Frames evaluated at a time; evaluation stops at the first cut."""

    def __post_init__(self) -> None:
        if self.min_frames < 1 or self.window < self.min_frames + self.drop_frames:
            raise ValueError(
                f"window ({self.window}) must be at least min_frames + drop_frames "
                f"({self.min_frames} + {self.drop_frames})"
            )
        if self.tries < 1:
            raise ValueError(f"tries must be >= 1, got {self.tries}")

    @property
    def shortest_window(self) -> int:
        """A window shorter than this can never yield a sequence."""
        return self.min_frames + self.drop_frames


def motion_windows(num_frames: int, config: PlacementConfig) -> list[tuple[int, int]]:
    """Consecutive ``[start, stop)`` windows of ``config.window`` frames; the tail is a shorter window."""
    starts = range(0, num_frames, config.window)
    return [(s, min(s + config.window, num_frames)) for s in starts]


@dataclass(frozen=True)
class Cut:
    keep: int
    """Frames kept (from the window's first frame)."""
    cut_frame: int
    """First invalid frame (the window length if none)."""
    reason: CutReason


def cut_sequence(penetration: np.ndarray, inside: np.ndarray, threshold: float, drop_frames: int) -> Cut:
    """Where a window is cut, from its penetration trace and its inside-the-scene flags."""
    penetration = np.asarray(penetration, dtype=np.float64)
    inside = np.asarray(inside, dtype=bool)
    if penetration.shape != inside.shape or penetration.ndim != 1:
        raise ValueError(f"penetration {penetration.shape} and inside {inside.shape} must be equal 1D shapes")
    bad_pen = penetration > threshold
    bad = bad_pen | ~inside
    if not bad.any():
        n = len(penetration)
        return Cut(keep=max(0, n - drop_frames), cut_frame=n, reason="end")
    c = int(np.argmax(bad))
    reason: CutReason = "penetration" if bad_pen[c] else "left_scene"
    return Cut(keep=max(0, c - drop_frames), cut_frame=c, reason=reason)


@dataclass(frozen=True, eq=False)
class Placement:
    """One try (the accepted one, or the best rejected one)."""

    accepted: bool
    yaw: float
    """Radians about world z, applied about the world origin before the translation."""
    translation: np.ndarray
    """(3,) world translation: ``p_scene = R_yaw @ p_clip + translation``."""
    penetration: np.ndarray
    """(n,) L_pen of the frames evaluated (evaluation stops at the cut)."""
    threshold: float
    cut: Cut
    attempts: int
    """Tries drawn for this window (1-based index of the returned one's draw, or all if rejected)."""

    @property
    def rotation(self) -> np.ndarray:
        return yaw_rotation(np.asarray(self.yaw))

    def apply(self, clip: MotionClip) -> MotionClip:
        """The clip in the scene, cut to the kept frames."""
        placed = clip.with_rigid(self.rotation, self.translation)
        return placed.slice(0, self.cut.keep) if self.cut.keep > 0 else placed

    def to_json(self) -> dict:
        return {
            "accepted": self.accepted,
            "yaw_rad": self.yaw,
            "yaw_deg": float(np.degrees(self.yaw)),
            "translation": self.translation.tolist(),
            "transform": "p_scene = R_z(yaw) @ p_clip + translation",
            "kept_frames": self.cut.keep,
            "cut_frame": self.cut.cut_frame,
            "cut_reason": self.cut.reason,
            "penetration_threshold": self.threshold,
            "penetration_trace": [round(float(x), 5) for x in self.penetration],
            "attempts": self.attempts,
        }


class Placer:
    """Places windows of motion in one scene (holds the body model and the scene)."""

    def __init__(
        self, scene: Scene, config: PlacementConfig | None = None, body: BodyPoints | None = None
    ) -> None:
        self.scene = scene
        self.config = config or PlacementConfig()
        self.body = body or capsule_body(self.config.point_spacing)
        self.threshold = self.body.penetration_threshold(self.config.smpl_threshold)
        if scene.floor.area <= 0:
            raise ValueError(f"scene {scene.scene_id} has no walkable floor")

    def evaluate(self, clip: MotionClip, yaw: float, translation: np.ndarray) -> tuple[np.ndarray, Cut]:
        """Penetration trace and cut of a clip moved by (yaw, translation); stops at the first cut."""
        placed = clip.with_rigid(yaw_rotation(np.asarray(yaw)), translation)
        joints, rotations = placed.joints.astype(np.float64), placed.rotations.astype(np.float64)
        n = len(joints)
        trace = np.zeros(n)
        inside = np.ones(n, bool)
        for s in range(0, n, self.config.chunk):
            e = min(n, s + self.config.chunk)
            pts = self.body.world(joints[s:e], rotations[s:e])
            trace[s:e] = self.scene.sdf.penetration(pts).sum(axis=1)
            inside[s:e] = self.scene.floor.on_floor(joints[s:e, PELVIS, :2]) & self.scene.inside_bounds(
                joints[s:e]
            ).all(axis=1)
            if np.any(trace[s:e] > self.threshold) or not inside[s:e].all():
                cut = cut_sequence(trace[:e], inside[:e], self.threshold, self.config.drop_frames)
                return trace[:e], cut
        return trace, cut_sequence(trace, inside, self.threshold, self.config.drop_frames)

    def lift(self, clip: MotionClip) -> float:
        """Vertical shift that puts the clip's feet on the floor (module docstring, step 2)."""
        lowest = np.concatenate(
            [
                self.body.world(clip.joints[s : s + 64], clip.rotations[s : s + 64])[..., 2].min(axis=1)
                for s in range(0, clip.num_frames, 64)
            ]
        )
        return -float(np.quantile(lowest, self.config.floor_quantile))

    def attempts(self, clip: MotionClip, rng: np.random.Generator) -> Iterator[Placement]:
        """Every try (``tries`` of them) in draw order; ``accepted`` marks the ones that keep enough frames."""
        cfg = self.config
        lift = self.lift(clip)  # yaw does not change heights: the same lift for every try
        yaws = np.radians(np.arange(0.0, 360.0, cfg.yaw_step_deg))
        for attempt in range(1, cfg.tries + 1):
            yaw = float(yaws[rng.integers(0, len(yaws))])
            start = self.scene.floor.sample(rng, 1)[0]
            root0 = yaw_rotation(np.asarray(yaw)) @ clip.joints[0, PELVIS].astype(np.float64)
            translation = np.array([start[0] - root0[0], start[1] - root0[1], lift])
            trace, cut = self.evaluate(clip, yaw, translation)
            yield Placement(cut.keep >= cfg.min_frames, yaw, translation, trace, self.threshold, cut, attempt)

    def longest(self, clip: MotionClip, rng: np.random.Generator) -> Placement:
        """The try that keeps the most frames of all ``tries`` (how much of a long clip a scene can hold;
        :meth:`place` stops at the first try that keeps ``min_frames``)."""
        return max(self.attempts(clip, rng), key=lambda p: p.cut.keep)

    def place(self, clip: MotionClip, rng: np.random.Generator) -> Placement:
        """Try up to ``tries`` random placements; the first keeping ``min_frames`` wins.

        A rejected window reports its longest try (``attempts`` = ``tries``).
        """
        best: Placement | None = None
        for result in self.attempts(clip, rng):
            if result.accepted:
                return result
            if best is None or result.cut.keep > best.cut.keep:
                best = result
        assert best is not None
        return replace(best, attempts=self.config.tries)
