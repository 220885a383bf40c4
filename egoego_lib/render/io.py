"""Video and depth files: mp4 through imageio-ffmpeg (libx264, yuv420p), depth as 16-bit millimetres.

Videos are encoded with a fixed quality (CRF, default 18, visually lossless for these textures),
``-preset veryfast`` and ``-tune``-free settings so the stream is reproducible, and one encoder
thread (rendering already occupies the other core). Frames are streamed to the encoder as they
are rendered (:class:`VideoWriter`), so encoding overlaps rendering.

Depth is stored as ``depth.npz``: ``depth_mm`` (T, H, W) uint16 millimetres (0 = no surface,
saturating at 65.535 m) plus ``scale`` = 0.001 metres per unit; compressed with zlib level 1
(fast; planar rooms compress about 3x).
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
from jaxtyping import Float

from egoego_lib.conventions import FPS

Array = np.ndarray


class VideoWriter:
    """Stream RGB frames (H, W, 3) uint8 into an mp4 file."""

    def __init__(
        self,
        path: str | Path,
        width: int,
        height: int,
        fps: float = FPS,
        crf: int = 18,
        preset: str = "veryfast",
    ) -> None:
        import imageio_ffmpeg

        if width % 2 or height % 2:
            raise ValueError(f"yuv420p video needs even sizes, got {width}x{height}")
        self.path = Path(path)
        self.size = (int(width), int(height))
        self.frames = 0
        self._gen = imageio_ffmpeg.write_frames(
            str(self.path),
            self.size,
            fps=fps,  # pyright: ignore[reportArgumentType]  (imageio-ffmpeg takes any number)
            codec="libx264",
            quality=None,  # pyright: ignore[reportArgumentType]  (None: use our -crf, not -qscale)
            pix_fmt_out="yuv420p",
            macro_block_size=2,
            output_params=["-crf", str(int(crf)), "-preset", preset, "-threads", "1", "-g", "30", "-bf", "0"],
        )
        self._gen.send(None)

    def write(self, frames: Array) -> None:
        """One frame (H, W, 3) or a batch (n, H, W, 3) of uint8 RGB."""
        frames = np.asarray(frames)
        if frames.ndim == 3:
            frames = frames[None]
        if frames.dtype != np.uint8 or frames.shape[1:] != (self.size[1], self.size[0], 3):
            raise ValueError(
                f"frames must be uint8 (n, {self.size[1]}, {self.size[0]}, 3), got {frames.dtype} {frames.shape}"
            )
        for f in frames:
            self._gen.send(np.ascontiguousarray(f))
        self.frames += len(frames)

    def close(self) -> None:
        self._gen.close()

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def write_video(path: str | Path, frames: Array, fps: float = FPS, crf: int = 18) -> Path:
    """Encode (T, H, W, 3) uint8 RGB frames as an mp4."""
    frames = np.asarray(frames)
    with VideoWriter(path, frames.shape[2], frames.shape[1], fps=fps, crf=crf) as writer:
        writer.write(frames)
    return Path(path)


def read_video(path: str | Path) -> Float[Array, "T H W 3"]:
    """Decode an mp4 into (T, H, W, 3) uint8 RGB frames."""
    import imageio_ffmpeg

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such video")
    gen = imageio_ffmpeg.read_frames(str(path))
    meta = gen.__next__()
    w, h = meta["size"]
    frames = [np.frombuffer(f, np.uint8).reshape(h, w, 3) for f in gen]
    return np.stack(frames) if frames else np.zeros((0, h, w, 3), np.uint8)


def save_depth(path: str | Path, depth: Float[Array, "T H W"]) -> Path:
    """Write depth (metres) as uint16 millimetres in an npz (zlib level 1)."""
    path = Path(path)
    depth = np.asarray(depth, dtype=np.float32)
    mm = np.clip(np.round(depth * 1000.0), 0, 65535).astype(np.uint16)
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as zf:
        for name, arr in (("depth_mm", mm), ("scale", np.float64(0.001))):
            with zf.open(f"{name}.npy", "w", force_zip64=True) as f:
                np.lib.format.write_array(f, np.asanyarray(arr), allow_pickle=False)
    return path


def load_depth(path: str | Path) -> Float[Array, "T H W"]:
    """Depth in metres (float32) from :func:`save_depth`'s file."""
    with np.load(Path(path), allow_pickle=False) as data:
        return data["depth_mm"].astype(np.float32) * np.float32(data["scale"])
