"""Study clips: every source of an example drawn in one style from one camera, as short H.264 videos.

A rater must judge the motion, not the drawing, so nothing here depends on the source: one colour
scheme (left limbs lighter, right limbs darker, for every source), one camera per *example* fitted
to the joints of all its sources together (:func:`fit_camera`), the same floor, shadow and size.
No text is drawn (no names, no legend, no clock).

The camera either stays put (``"fixed"``: frames every joint of every frame) or travels with the
example (``"follow"``: translates along the smoothed mean pelvis path of all its sources, never
rotates, and keeps every source's joints in view); both are shared by all sources of an example.
The floor grid is fixed in the world, so travel and foot sliding stay visible when it follows.

Drawing is a small perspective renderer on Pillow (2x supersampled lines and discs, bones drawn
far to near) rather than matplotlib 3D: ~2 ms a frame instead of ~20 ms, which is what lets the
tiny profile build the whole study in seconds. World z up, metres (:mod:`egoego_lib.conventions`).
Videos are H.264, yuv420p, ``+faststart`` (ffmpeg from ``imageio-ffmpeg``): what every browser plays.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import imageio_ffmpeg
import numpy as np
from jaxtyping import Float
from PIL import Image, ImageDraw
from scipy.ndimage import gaussian_filter1d

from egoego_lib.conventions import FPS, HEAD, NUM_JOINTS, PARENTS, PELVIS, assert_shape
from egoego_lib.motion.clip import MotionClip

Array = np.ndarray
BONES: tuple[tuple[int, int], ...] = tuple((p, j) for j, p in enumerate(PARENTS) if p >= 0)
"""The 21 (parent, child) joint pairs of the SMPL-22 tree."""
_LEFT = {1, 4, 7, 10, 13, 16, 18, 20}
_RIGHT = {2, 5, 8, 11, 14, 17, 19, 21}
_NEAR = 0.2
"""Metres: geometry closer to the camera plane than this is clipped."""


@dataclass(frozen=True)
class RenderStyle:
    """How every study clip looks (one style for all sources)."""

    width: int = 384
    """Pixels; even (yuv420p)."""
    height: int = 288
    """Pixels; even (yuv420p)."""
    fps: float = 15.0
    """Video frame rate; clips (30 fps) are subsampled to it and play in real time."""
    camera: Literal["fixed", "follow"] = "follow"
    """``fixed``: one viewpoint framing the whole example; ``follow``: travels with the example."""
    supersample: int = 2
    """Draw at this multiple of the size and downsample (anti-aliasing)."""
    fov_deg: float = 40.0
    """Vertical field of view."""
    elevation_deg: float = 14.0
    """Camera height above the horizon, seen from the body."""
    limb_radius: float = 0.028
    """Metres; bones are drawn this thick (scaled by perspective)."""
    body: str = "#3b6ea8"
    left: str = "#6f9fd6"
    right: str = "#23466e"
    background: str = "#f5f5f3"
    floor: str = "#e4e2dc"
    grid: str = "#c9c6bd"
    shadow: str = "#cbc8c0"
    grid_spacing: float = 0.5
    """Metres between floor grid lines."""
    crf: int = 26
    """x264 constant rate factor (lower = better quality, bigger files)."""

    def __post_init__(self) -> None:
        if self.width < 32 or self.height < 32 or self.width % 2 or self.height % 2:
            raise ValueError(
                f"RenderStyle: width and height must be even and >= 32, got {self.width}x{self.height}"
            )
        if not 0 < self.fps <= FPS:
            raise ValueError(f"RenderStyle.fps must be in (0, {FPS}], got {self.fps}")
        if self.supersample < 1:
            raise ValueError(f"RenderStyle.supersample must be >= 1, got {self.supersample}")
        if self.camera not in ("fixed", "follow"):
            raise ValueError(f"RenderStyle.camera must be 'fixed' or 'follow', got {self.camera!r}")

    @property
    def stride(self) -> int:
        """Clip frames per video frame."""
        return max(1, round(FPS / self.fps))

    @property
    def video_fps(self) -> float:
        return FPS / self.stride


@dataclass(frozen=True, eq=False)
class StudyCamera:
    """A pinhole camera that may translate but never turns: at frame t it sits at
    ``targets[t] - distance * -direction`` and looks along ``-direction`` (z-up world)."""

    targets: Float[Array, "T 3"]
    """Point looked at, per clip frame (all rows equal for a fixed camera)."""
    direction: Float[Array, " 3"]
    """Unit vector from the target towards the camera."""
    distance: float
    fov_deg: float
    aspect: float
    """Width / height."""

    def basis(self) -> tuple[Array, Array, Array]:
        forward = -self.direction
        right = np.cross(forward, [0.0, 0.0, 1.0])
        right = right / np.linalg.norm(right)
        return right, np.cross(right, forward), forward

    def position(self, t: int) -> Array:
        return self.targets[min(t, len(self.targets) - 1)] + self.distance * self.direction

    def project(self, points: Float[Array, "... 3"], height: int, t: int = 0) -> tuple[Array, Array]:
        """Pixel coordinates ``(..., 2)`` (x right, y down, image ``height * aspect`` x ``height``) and
        depths ``(...)`` of world points at clip frame ``t``."""
        right, up, forward = self.basis()
        d = np.asarray(points, dtype=np.float64) - self.position(t)
        z = d @ forward
        focal = (height / 2) / np.tan(np.radians(self.fov_deg) / 2)
        zs = np.maximum(z, 1e-3)
        width = height * self.aspect
        return np.stack([width / 2 + focal * (d @ right) / zs, height / 2 - focal * (d @ up) / zs], -1), z

    def to_json(self) -> dict:
        return {
            "direction": self.direction.tolist(),
            "distance": self.distance,
            "fov_deg": self.fov_deg,
            "target_first": self.targets[0].tolist(),
            "target_last": self.targets[-1].tolist(),
        }


def _view_direction(reference: MotionClip) -> Array:
    """Horizontal unit vector from the body towards the camera: across the direction of travel when
    the pelvis travels more than 0.5 m, else in front of the body and 35 degrees to its right."""
    pelvis = reference.joints[:, PELVIS, :2].astype(np.float64)
    travel = pelvis[-1] - pelvis[0]
    facing = (reference.rotations[0, PELVIS].astype(np.float64) @ [0.0, 0.0, 1.0])[:2]
    facing = facing / max(float(np.linalg.norm(facing)), 1e-9)
    if np.linalg.norm(travel) > 0.5:
        side = np.array([-travel[1], travel[0]]) / np.linalg.norm(travel)
        return side if side @ facing >= 0 else -side
    c, s = np.cos(np.radians(-35.0)), np.sin(np.radians(-35.0))
    return np.array([c * facing[0] - s * facing[1], s * facing[0] + c * facing[1]])


def _track(clips: Sequence[MotionClip], mode: str) -> Array:
    """(T, 3) camera targets: the mean pelvis of all clips, smoothed over 0.5 s (follow) or its middle."""
    T = max(c.num_frames for c in clips)
    pelvis = np.mean(
        [np.pad(c.joints[:, PELVIS], ((0, T - c.num_frames), (0, 0)), mode="edge") for c in clips], 0
    )
    tops = max(float(c.joints[..., 2].max()) for c in clips)
    height = max(tops, 1.0) / 2
    if mode == "fixed":
        points = np.concatenate([c.joints.reshape(-1, 3) for c in clips])
        lo, hi = points.min(0), points.max(0)
        return np.tile([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, height], (T, 1))
    xy = gaussian_filter1d(pelvis[:, :2].astype(np.float64), sigma=0.5 * FPS, axis=0, mode="nearest")
    return np.concatenate([xy, np.full((T, 1), height)], axis=1)


def fit_camera(
    clips: Sequence[MotionClip], style: RenderStyle = RenderStyle(), margin: float = 0.06
) -> StudyCamera:
    """The one camera of an example, for all its sources: seen from the side of the first clip's (the
    ground truth's) motion, as close as keeps every joint of every clip, and its shadow, in view."""
    if not clips:
        raise ValueError("fit_camera: need at least one clip")
    e = np.radians(style.elevation_deg)
    horizontal = _view_direction(clips[0])
    direction = np.array([np.cos(e) * horizontal[0], np.cos(e) * horizontal[1], np.sin(e)])
    targets = _track(clips, style.camera)
    aspect = style.width / style.height
    cam = StudyCamera(targets, direction, 1.0, style.fov_deg, aspect)
    right, up, forward = cam.basis()
    # Every joint of every clip and its shadow, relative to the target of its frame: in view at distance
    # d when z = rel.forward + d > 0.3 and focal * |rel.right| / z, focal * |rel.up| / z are inside the
    # image (height 1, width aspect) less the margin.
    rel = np.concatenate(
        [
            np.concatenate([c.joints, c.joints * [1.0, 1.0, 0.0]], axis=1) - targets[: c.num_frames, None]
            for c in clips
        ]
    ).reshape(-1, 3)
    x, y, z0 = np.abs(rel @ right), np.abs(rel @ up), rel @ forward
    focal = 0.5 / np.tan(np.radians(style.fov_deg) / 2)

    def fits(distance: float) -> bool:
        z = z0 + distance
        if not (z > 0.3).all():
            return False
        return bool(
            (focal * x <= aspect * (0.5 - margin) * z).all() and (focal * y <= (0.5 - margin) * z).all()
        )

    near, far = 0.5, 200.0
    if not fits(far):
        raise ValueError("fit_camera: the motion does not fit in view even from 200 m; check the clips")
    for _ in range(40):
        mid = (near + far) / 2
        near, far = (near, mid) if fits(mid) else (mid, far)
    return StudyCamera(targets, direction, far, style.fov_deg, aspect)


def _rgb(color: str) -> tuple[int, int, int]:
    c = color.lstrip("#")
    return int(c[0:2], 16), int(c[2:4], 16), int(c[4:6], 16)


class SkeletonRenderer:
    """Draws frames of clips for one camera and style: floor, grid, shadow, bones, head and gaze."""

    def __init__(self, camera: StudyCamera, style: RenderStyle = RenderStyle(), extent: Array | None = None):
        """``extent``: (2, 2) xy box of the floor (default: 3 m around the camera's path)."""
        self.camera, self.style = camera, style
        self.size = (style.width * style.supersample, style.height * style.supersample)
        if extent is None:
            xy = camera.targets[:, :2]
            extent = np.array([xy.min(0) - 3.0, xy.max(0) + 3.0])
        s = style.grid_spacing
        self.lo = np.floor((np.asarray(extent)[0] - 1.5) / s) * s
        self.hi = np.ceil((np.asarray(extent)[1] + 1.5) / s) * s
        self.focal = (self.size[1] / 2) / np.tan(np.radians(style.fov_deg) / 2)
        self._static = self._floor(0) if style.camera == "fixed" else None

    def _project(self, points: Array, t: int) -> tuple[Array, Array]:
        return self.camera.project(points, self.size[1], t)

    def _floor(self, t: int) -> Image.Image:
        s = self.style
        img = Image.new("RGB", self.size, _rgb(s.background))
        draw = ImageDraw.Draw(img)
        lo, hi = self.lo, self.hi
        corners = np.array([[lo[0], lo[1], 0], [hi[0], lo[1], 0], [hi[0], hi[1], 0], [lo[0], hi[1], 0]])
        polygon = self._clipped_polygon(corners, t)
        if len(polygon) >= 3:
            draw.polygon([tuple(p) for p in polygon], fill=_rgb(s.floor))
        ends = [((x, lo[1]), (x, hi[1])) for x in np.arange(lo[0], hi[0] + 1e-6, s.grid_spacing)]
        ends += [((lo[0], y), (hi[0], y)) for y in np.arange(lo[1], hi[1] + 1e-6, s.grid_spacing)]
        a = np.array([[*p, 0.0] for p, _ in ends])
        b = np.array([[*q, 0.0] for _, q in ends])
        (ua, za), (ub, zb) = self._project(a, t), self._project(b, t)
        color, width = _rgb(s.grid), max(1, s.supersample)
        for i in range(len(ends)):
            if za[i] < _NEAR and zb[i] < _NEAR:
                continue
            pa, pb = ua[i], ub[i]
            if za[i] < _NEAR or zb[i] < _NEAR:  # clip the segment at the near plane
                w = (_NEAR - za[i]) / (zb[i] - za[i])
                cut = a[i] + w * (b[i] - a[i])
                (pc,), _ = self._project(cut[None], t)
                pa, pb = (pc, ub[i]) if za[i] < _NEAR else (ua[i], pc)
            draw.line([tuple(pa), tuple(pb)], fill=color, width=width)
        return img

    def _clipped_polygon(self, corners: Array, t: int) -> Array:
        """Project a floor polygon, clipped to the part in front of the camera (Sutherland-Hodgman)."""
        _, z = self._project(corners, t)
        out = []
        for i in range(len(corners)):
            j = (i + 1) % len(corners)
            if z[i] >= _NEAR:
                out.append(corners[i])
            if (z[i] >= _NEAR) != (z[j] >= _NEAR):
                out.append(corners[i] + (corners[j] - corners[i]) * (_NEAR - z[i]) / (z[j] - z[i]))
        if len(out) < 3:
            return np.zeros((0, 2))
        return self._project(np.array(out), t)[0]

    def frame(
        self, joints: Float[Array, "22 3"], rotations: Float[Array, "22 3 3"] | None = None, t: int = 0
    ) -> Array:
        """One (height, width, 3) uint8 RGB frame of one pose at clip frame ``t`` (for the camera path)."""
        s = self.style
        joints = np.asarray(joints, dtype=np.float64)
        assert_shape("joints", joints, (NUM_JOINTS, 3))
        img = self._static.copy() if self._static is not None else self._floor(t)
        draw = ImageDraw.Draw(img)
        shadow_uv, shadow_z = self._project(joints * [1.0, 1.0, 0.0], t)
        uv, z = self._project(joints, t)
        radius = s.limb_radius * self.focal / np.maximum(z, 0.3)
        shadow_r = s.limb_radius * self.focal / np.maximum(shadow_z, 0.3)
        for p, c in BONES:
            w = max(2, round(shadow_r[p] + shadow_r[c]))
            draw.line([tuple(shadow_uv[p]), tuple(shadow_uv[c])], fill=_rgb(s.shadow), width=w)
        for p, c in sorted(BONES, key=lambda pc: -(z[pc[0]] + z[pc[1]])):  # far to near
            color = _rgb(s.left if c in _LEFT else s.right if c in _RIGHT else s.body)
            draw.line([tuple(uv[p]), tuple(uv[c])], fill=color, width=max(2, round(radius[p] + radius[c])))
            for j in (p, c):
                x, y, r = uv[j][0], uv[j][1], radius[j]
                draw.ellipse([x - r, y - r, x + r, y + r], fill=color)
        hx, hy = uv[HEAD]
        r = 2.6 * radius[HEAD]
        draw.ellipse([hx - r, hy - r, hx + r, hy + r], fill=_rgb(s.body))
        if rotations is not None:  # where the head looks: its rest-frame +z, 12 cm long
            tip = joints[HEAD] + np.asarray(rotations, dtype=np.float64)[HEAD] @ [0.0, 0.0, 0.12]
            (tuv,), _ = self._project(tip[None], t)
            draw.line([(hx, hy), tuple(tuv)], fill=_rgb(s.right), width=max(2, round(r / 2)))
        if s.supersample > 1:
            img = img.reduce(s.supersample)
        return np.asarray(img, dtype=np.uint8)

    def frames(self, clip: MotionClip) -> Iterable[Array]:
        """Every ``style.stride``-th frame of a clip."""
        for t in range(0, clip.num_frames, self.style.stride):
            yield self.frame(clip.joints[t], clip.rotations[t], t)


def floor_extent(clips: Sequence[MotionClip]) -> Float[Array, "2 2"]:
    """The xy box of every joint of every clip (the floor drawn under an example)."""
    points = np.concatenate([c.joints[..., :2].reshape(-1, 2) for c in clips]).astype(np.float64)
    return np.array([points.min(0), points.max(0)])


def write_video(frames: Iterable[Array], out_path: str | Path, fps: float, crf: int = 26) -> Path:
    """Write RGB uint8 frames (even width and height) as an H.264 / yuv420p mp4, atomically."""
    out_path = Path(out_path)
    if out_path.suffix.lower() != ".mp4":
        raise ValueError(f"{out_path}: study videos are .mp4")
    out_path.parent.mkdir(parents=True, exist_ok=True)
    partial = out_path.with_name(f".{out_path.stem}.partial.mp4")
    writer = None
    try:
        for frame in frames:
            if writer is None:
                h, w = frame.shape[:2]
                writer = imageio_ffmpeg.write_frames(
                    str(partial),
                    (w, h),
                    fps=fps,
                    codec="libx264",
                    pix_fmt_out="yuv420p",
                    quality=None,
                    macro_block_size=2,
                    output_params=["-crf", str(crf), "-preset", "veryfast", "-movflags", "+faststart"],
                )
                writer.send(None)
            writer.send(np.ascontiguousarray(frame))
        if writer is None:
            raise ValueError(f"{out_path}: no frames to write")
        writer.close()
        writer = None
        os.replace(partial, out_path)
    finally:
        if writer is not None:
            writer.close()
        partial.unlink(missing_ok=True)
    return out_path


def render_clip(renderer: SkeletonRenderer, clip: MotionClip, out_path: str | Path) -> Path:
    """One study clip as a video (the renderer fixes camera and style)."""
    return write_video(renderer.frames(clip), out_path, fps=renderer.style.video_fps, crf=renderer.style.crf)


def trim_video(
    src: str | Path, out_path: str | Path, start: int, stop: int, stride: int, crf: int = 26
) -> Path:
    """Frames ``[start, stop)`` of a video, every ``stride``-th, re-encoded as H.264: the ego video of a
    study-1 example, cut to the example's frames and played at the study's frame rate."""
    src = Path(src)
    if not src.is_file():
        raise FileNotFoundError(f"{src}: ego video missing")
    reader = imageio_ffmpeg.read_frames(str(src))
    meta = next(reader)
    w, h = meta["size"]
    fps = float(meta.get("fps") or FPS)

    def frames() -> Iterable[Array]:
        for i, raw in enumerate(reader):
            if i >= stop:
                break
            if i >= start and (i - start) % stride == 0:
                yield np.frombuffer(raw, dtype=np.uint8).reshape(h, w, 3)

    try:
        return write_video(frames(), out_path, fps=fps / stride, crf=crf)
    finally:
        reader.close()
