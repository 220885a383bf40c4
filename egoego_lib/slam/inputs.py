"""What SLAM reads: a video file, a synthetic sequence folder, or a folder of frames; and frame checks.

* **video file** (``.mp4``, ``.mov``, ``.avi``, ``.mkv``, ``.webm``): decoded with imageio-ffmpeg;
  intrinsics from ``--intrinsics`` or ``--fov``.
* **sequence folder** (what ``egoego synth`` writes: ``video.mp4`` + ``camera.json``): intrinsics
  from camera.json, and the ground truth (``camera_trajectory.npz``'s ``T_world_cam``, or
  ``motion.npz`` + ``T_head_cam``) for evaluation. Read here with numpy + json, not through
  :mod:`egoego_lib.synth` (which sits above SLAM in the layering).
* **frames folder**: ``*.png`` / ``*.jpg`` sorted by name; a ``camera.json`` beside them is used if
  present.

:func:`check_frames` flags black and textureless frames (nothing for features to hold on to); a
video where every frame is such raises, a few such frames give a :class:`SlamQualityWarning`.
"""

from __future__ import annotations

import itertools
import json
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from jaxtyping import Float, UInt8

from egoego_lib.conventions import FPS
from egoego_lib.render.camera import camera_poses
from egoego_lib.slam.base import SlamInputError, SlamQualityWarning
from egoego_lib.slam.intrinsics import Intrinsics, IntrinsicsError, resolve_intrinsics
from egoego_lib.slam.lens import Lens, undistort_frames, with_lens_note


class FocalEstimateWarning(UserWarning):
    """The video came without intrinsics: its focal length was estimated (the message has the estimate)."""


Array = np.ndarray

VIDEO_SUFFIXES = (".mp4", ".mov", ".avi", ".mkv", ".webm", ".m4v")
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")
BLACK_MEAN = 10.0
"""A frame whose mean grey level (0-255) is below this is black."""
TEXTURELESS_GRADIENT = 0.5
"""A frame whose mean gradient magnitude (Sobel (|dx| + |dy|) / 8 after a 3x3 blur, grey levels per
pixel) is below this is textureless. Rendered ARES frames measure 1.0-4.6 (1.0: a blurred wall 30 cm
away); a flat grey frame with +-1 noise 0.06."""


@dataclass(frozen=True, eq=False)
class SlamInput:
    """Frames to track, their intrinsics, and the ground truth when the source has it."""

    frames: UInt8[Array, "T H W 3"]
    """(T, H, W, 3) uint8 RGB."""
    intrinsics: Intrinsics
    fps: float
    source: Path
    kind: Literal["video", "sequence", "frames"]
    T_world_cam: Float[Array, "T 4 4"] | None = None
    """Ground-truth camera poses (OpenCV camera -> world, metres), if known."""
    T_head_cam: Float[Array, "4 4"] | None = None
    """Camera -> head extrinsic, if known (sequence folders)."""
    notes: list[str] = field(default_factory=list)
    lens: str | None = None
    """The lens the frames were undistorted from (``Lens.spec()``), None for a pinhole video."""
    recorded_intrinsics: Intrinsics | None = None
    """The video's own intrinsics before undistortion (``intrinsics`` are the undistorted pinhole's)."""
    focal_estimate: dict[str, Any] | None = None
    """How the focal length was estimated when no intrinsics came with the video (``FocalEstimate.summary``)."""

    @property
    def num_frames(self) -> int:
        return len(self.frames)


@dataclass(frozen=True)
class FrameCheck:
    """Per-frame brightness and texture, and which frames are unusable for tracking."""

    mean: Float[Array, " T"]
    """Mean grey level, 0-255."""
    texture: Float[Array, " T"]
    """Mean gradient magnitude, grey levels per pixel."""
    black: Array
    """(T,) bool."""
    textureless: Array
    """(T,) bool (includes black frames that are also flat)."""

    @property
    def unusable(self) -> Array:
        return self.black | self.textureless


def _ranges(mask: Array) -> str:
    idx = np.flatnonzero(mask)
    if not len(idx):
        return "none"
    runs, start = [], idx[0]
    for a, b in itertools.pairwise(idx):
        if b != a + 1:
            runs.append((start, a))
            start = b
    runs.append((start, idx[-1]))
    text = ", ".join(f"{a}" if a == b else f"{a}-{b}" for a, b in runs[:8])
    return text + (" ..." if len(runs) > 8 else "")


def check_frames(
    frames: UInt8[Array, "T H W 3"], source: str = "input", raise_if_all: bool = True
) -> FrameCheck:
    """Measure every frame; raise if fewer than 2 frames or (``raise_if_all``) if none is usable,
    warn (:class:`SlamQualityWarning`) naming the unusable frames otherwise."""
    import cv2

    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8:
        raise SlamInputError(
            f"{source}: frames must be (T, H, W, 3) uint8 RGB, got {frames.dtype} {frames.shape}"
        )
    if len(frames) < 2:
        raise SlamInputError(f"{source}: SLAM needs at least 2 frames, got {len(frames)}")
    mean = np.empty(len(frames))
    texture = np.empty(len(frames))
    for i, f in enumerate(frames):
        g = cv2.GaussianBlur(cv2.cvtColor(f, cv2.COLOR_RGB2GRAY), (3, 3), 0).astype(np.float32)
        mean[i] = g.mean()
        texture[i] = (
            np.abs(cv2.Sobel(g, cv2.CV_32F, 1, 0)) + np.abs(cv2.Sobel(g, cv2.CV_32F, 0, 1))
        ).mean() / 8.0
    check = FrameCheck(mean, texture, mean < BLACK_MEAN, texture < TEXTURELESS_GRADIENT)
    bad = check.unusable
    if bad.all() and raise_if_all:
        raise SlamInputError(
            f"{source}: every frame is black or textureless (mean grey {mean.mean():.1f}, texture "
            f"{texture.mean():.2f} < {TEXTURELESS_GRADIENT}): there is nothing to track; check the video"
        )
    if bad.any():
        warnings.warn(
            f"{source}: {int(bad.sum())} of {len(frames)} frames are black or textureless (frames {_ranges(bad)}); "
            "SLAM will not register them",
            SlamQualityWarning,
            stacklevel=2,
        )
    return check


def read_video_file(path: Path) -> tuple[UInt8[Array, "T H W 3"], float]:
    """Decode a video into (T, H, W, 3) uint8 RGB frames and its frame rate."""
    import imageio_ffmpeg

    if not path.is_file():
        raise SlamInputError(f"{path}: no such video file")
    if path.stat().st_size == 0:
        raise SlamInputError(f"{path}: empty file (0 bytes), not a video: copy or record it again")
    try:
        gen = imageio_ffmpeg.read_frames(str(path))
        meta = gen.__next__()
        w, h = meta["size"]
        fps = float(meta.get("fps") or FPS)
        # Decoded straight into one array (grown by half when the duration was an underestimate): a list
        # of frames stacked at the end would hold the video twice (2 GB for 4 minutes at 224 x 224).
        estimate = int(float(meta.get("duration") or 0.0) * fps * 1.02) + 8
        capacity = max(16, min(estimate, 2**32 // (h * w * 3)))  # a wrong duration cannot reserve > 4 GB
        frames = np.empty((capacity, h, w, 3), np.uint8)
        n = 0
        for f in gen:
            if n == len(frames):
                grown = np.empty((len(frames) + len(frames) // 2, h, w, 3), np.uint8)
                grown[:n] = frames
                frames = grown
            frames[n] = np.frombuffer(f, np.uint8).reshape(h, w, 3)
            n += 1
    except (RuntimeError, OSError, StopIteration, KeyError, ValueError) as e:
        raise SlamInputError(
            f"{path}: not a readable video (ffmpeg: {_ffmpeg_reason(str(e))}): check that it is a video file "
            "(.mp4, .mov, ...) and that it was copied completely"
        ) from None
    if n < len(frames) // 2:
        return frames[:n].copy(), fps  # the duration overstated the length: do not keep the slack
    return frames[:n], fps


@dataclass(frozen=True)
class VideoStream:
    """What ffmpeg's ``showinfo`` filter reports for every decoded frame of a video's first video stream."""

    sizes: list[tuple[int, int]]
    """(width, height) per frame, as coded (before any scaling)."""
    pts: Float[Array, " T"]
    """Presentation time per frame, seconds."""

    @property
    def num_frames(self) -> int:
        return len(self.sizes)


_SHOWINFO = re.compile(r"\bpts_time:\s*(-?[0-9.]+).*?\bs:(\d+)x(\d+)")


def probe_video(path: Path) -> VideoStream | None:
    """Every frame's coded size and timestamp (one decoding pass with ffmpeg's ``showinfo``), or None when
    ffmpeg cannot tell (then :func:`read_video_file` reports what is wrong with the file)."""
    import subprocess

    import imageio_ffmpeg

    cmd = [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-nostats", "-i", str(path)]
    cmd += ["-map", "0:v:0", "-vf", "showinfo", "-f", "null", "-"]
    try:
        run = subprocess.run(cmd, capture_output=True, text=True, errors="replace", check=False)
    except OSError:
        return None
    sizes, pts = [], []
    for line in run.stderr.splitlines():
        if "Parsed_showinfo" in line and " n:" in line:
            m = _SHOWINFO.search(line)
            if m:
                pts.append(float(m.group(1)))
                sizes.append((int(m.group(2)), int(m.group(3))))
    return VideoStream(sizes, np.asarray(pts)) if sizes else None


TIMING_TOLERANCE = 0.5
"""A frame interval more than this share away from the median interval (a dropped, doubled or held frame)
makes a video's timing variable: SLAM, HeadNet and stage 2 all assume one frame rate."""


def check_video_stream(stream: VideoStream, path: Path) -> None:
    """Refuse a video whose resolution changes mid-stream or whose frame timing varies, naming the frame
    and the fix, before any frame is decoded for real."""
    first = stream.sizes[0]
    for i, size in enumerate(stream.sizes):
        if size != first:
            raise SlamInputError(
                f"{path}: the resolution changes at frame {i} ({first[0]}x{first[1]} -> {size[0]}x{size[1]}); "
                "one video needs one camera model: split it there or re-encode it at one size "
                f"(ffmpeg -i {path.name} -vf scale={first[0]}:{first[1]} out.mp4, if the camera is the same)"
            )
    if stream.num_frames < 3:
        return
    dt = np.diff(stream.pts)
    median = float(np.median(dt))
    if median <= 0:
        return
    off = np.abs(dt - median) > TIMING_TOLERANCE * median
    if off.any():
        i = int(np.argmax(off))
        raise SlamInputError(
            f"{path}: variable frame timing: frame {i + 1} comes {1000 * dt[i]:.0f} ms after frame {i} "
            f"(the median interval is {1000 * median:.1f} ms; {int(off.sum())} interval(s) differ by more "
            f"than {100 * TIMING_TOLERANCE:.0f} %); re-encode it at a constant rate first: "
            f"ffmpeg -i {path.name} -vf fps={1 / median:.3g} -fps_mode cfr out.mp4"
        )


def _ffmpeg_reason(text: str) -> str:
    """The line of an imageio-ffmpeg error that says what is wrong, without ffmpeg's version and build
    banner or imageio's guesses about how the file got damaged."""
    err = text.split("=== stderr ===", 1)[-1]
    banner = ("ffmpeg version", "built with", "configuration:", "lib", "Input #", "Duration:", "Stream #")
    lines = [ln.strip() for ln in err.splitlines() if ln.strip() and not ln.strip().startswith(banner)]
    if lines:
        last = lines[-1]
        return last.split(": ", 1)[1] if last.startswith(("[", "/")) and ": " in last else last
    return text.split("\n", 1)[0].split(". ", 1)[0] or "unknown error"


def read_frames_folder(folder: Path) -> UInt8[Array, "T H W 3"]:
    """Images of a folder sorted by name, as RGB; all must have the same size."""
    import cv2

    files = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise SlamInputError(f"{folder}: no video.mp4, camera.json or {'/'.join(IMAGE_SUFFIXES)} images here")
    frames = []
    for p in files:
        img = cv2.imread(str(p), cv2.IMREAD_COLOR)
        if img is None:
            raise SlamInputError(f"{p}: cannot read this image")
        if frames and img.shape != frames[0].shape:
            raise SlamInputError(f"{p}: size {img.shape[1]}x{img.shape[0]} differs from the first frame's")
        frames.append(cv2.cvtColor(img, cv2.COLOR_BGR2RGB))
    return np.stack(frames)


def _sequence_ground_truth(folder: Path, cam: dict) -> tuple[Array | None, Array | None]:
    T_head_cam = np.asarray(cam["T_head_cam"], dtype=np.float64) if "T_head_cam" in cam else None
    traj = folder / str(cam.get("trajectory", "camera_trajectory.npz"))
    if traj.is_file():
        with np.load(traj, allow_pickle=False) as data:
            if "T_world_cam" in data:
                return np.asarray(data["T_world_cam"], dtype=np.float64), T_head_cam
    motion = folder / "motion.npz"
    if motion.is_file() and T_head_cam is not None:
        with np.load(motion, allow_pickle=False) as data:
            return camera_poses(data["joints"], data["rotations"], T_head_cam), T_head_cam
    return None, T_head_cam


def load_input(
    source: str | Path,
    intrinsics: str | None = None,
    fov: float | None = None,
    fps: float | None = None,
    max_frames: int | None = None,
    stride: int = 1,
    lens: str | Lens | None = None,
    estimate_focal: bool = True,
) -> SlamInput:
    """Read a video, a sequence folder or a frames folder (see the module docstring).

    ``intrinsics`` (``"fx,fy,cx,cy"``) or ``fov`` (vertical, degrees) override camera.json; a
    video without any of them gets its focal length estimated by SLAM self-calibration
    (:mod:`egoego_lib.slam.focal`, a warning and ``SlamInput.focal_estimate``; ``estimate_focal=False``
    raises "pass --intrinsics or --fov" instead). ``stride`` keeps every n-th frame
    (the frame rate is divided accordingly); ``max_frames`` keeps the first frames after striding.
    ``lens`` (``opencv:k1,k2,p1,p2`` / ``fisheye:k1,k2,k3,k4``, :mod:`egoego_lib.slam.lens`; or camera.json's
    ``lens``): the frames are undistorted to a pinhole camera on input, and ``intrinsics`` are that camera's.
    """
    source = Path(source)
    if stride < 1:
        raise SlamInputError(f"stride must be >= 1, got {stride}")
    cam_json: dict | None = None
    T_world_cam = T_head_cam = None
    notes: list[str] = []
    if source.is_dir():
        if (source / "camera.json").is_file():
            cam_json = json.loads((source / "camera.json").read_text())
        if (source / "video.mp4").is_file():
            kind: Literal["video", "sequence", "frames"] = "sequence"
            frames, video_fps = read_video_file(source / "video.mp4")
            if cam_json is not None:
                T_world_cam, T_head_cam = _sequence_ground_truth(source, cam_json)
                video_fps = float(cam_json.get("fps", video_fps))
        else:
            kind = "frames"
            frames, video_fps = (
                read_frames_folder(source),
                float(cam_json.get("fps", FPS) if cam_json else FPS),
            )
    elif source.is_file():
        if source.suffix.lower() not in VIDEO_SUFFIXES:
            raise SlamInputError(f"{source}: not a video ({'/'.join(VIDEO_SUFFIXES)}) nor a folder")
        kind = "video"
        stream = probe_video(source)
        if stream is not None:
            check_video_stream(stream, source)
        frames, video_fps = read_video_file(source)
    else:
        raise SlamInputError(f"{source}: no such file or folder")
    if T_world_cam is not None and len(T_world_cam) != len(frames):
        notes.append(f"ground truth has {len(T_world_cam)} poses for {len(frames)} frames: not used")
        T_world_cam = None
    frames = frames[::stride]
    if T_world_cam is not None:
        T_world_cam = T_world_cam[::stride]
    if max_frames is not None:
        frames = frames[:max_frames]
        T_world_cam = None if T_world_cam is None else T_world_cam[:max_frames]
    if len(frames) < 2:
        raise SlamInputError(f"{source}: SLAM needs at least 2 frames, got {len(frames)}")
    h, w = frames.shape[1:3]
    from_file = Intrinsics.from_camera_json(cam_json, str(source / "camera.json")) if cam_json else None
    if lens is None and cam_json is not None and cam_json.get("lens"):
        lens = str(cam_json["lens"])
    lens_model = Lens.parse(lens) if isinstance(lens, str) else lens
    estimate = None
    if intrinsics is None and fov is None and from_file is None and estimate_focal:
        if lens_model is not None and not lens_model.is_pinhole:
            raise IntrinsicsError(
                f"{source}: a {lens_model.model} lens needs the intrinsics its coefficients belong to: pass "
                "--intrinsics fx,fy,cx,cy (or --fov) with --lens"
            )
        from egoego_lib.slam.focal import FocalEstimateError
        from egoego_lib.slam.focal import estimate_focal as estimate_focal_length

        try:
            estimate = estimate_focal_length(frames)
        except FocalEstimateError as e:
            raise IntrinsicsError(f"{source} has no camera intrinsics and {e}") from None
        K = estimate.intrinsics
        notes.append(estimate.note())
        warnings.warn(notes[-1], FocalEstimateWarning, stacklevel=2)
        if estimate.distorted:  # undistorted below with the estimated lens, as a given one would be
            lens_model = Lens("opencv", (estimate.k1, estimate.k2, 0.0, 0.0))
    else:
        K = resolve_intrinsics(w, h, intrinsics, fov, from_file, source=str(source))
    recorded = None
    if lens_model is not None and not lens_model.is_pinhole:
        recorded = K
        frames, K = undistort_frames(frames, K, lens_model)
        notes.append(with_lens_note(recorded, lens_model, K))
    return SlamInput(
        frames=frames,
        intrinsics=K,
        fps=float(fps or video_fps) / stride,
        source=source,
        kind=kind,
        T_world_cam=T_world_cam,
        T_head_cam=T_head_cam,
        notes=notes,
        lens=None if recorded is None or lens_model is None else lens_model.spec(),
        recorded_intrinsics=recorded,
        focal_estimate=None if estimate is None else estimate.summary(),
    )
