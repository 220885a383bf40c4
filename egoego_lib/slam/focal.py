"""The focal length (and radial distortion) of a video that comes without intrinsics, by SLAM
self-calibration.

pycolmap's incremental mapper runs on the first seconds of the video with COLMAP's RADIAL camera (one focal
length, principal point fixed at the image centre, radial k1, k2) free in bundle adjustment, starting from
a guess of the field of view and no distortion; the refined camera is the estimate. A head-mounted camera
turns and moves a lot, which constrains it well.

Measured on a rendered walk at 224 x 224 (90-degree camera; ``tests/integration/test_slam_focal.py``):

- pinhole video: from starting guesses of 50, 75 and 100 degrees the estimate was within 3 % of the true
  focal (also for a 60-degree camera); the global mapper (GLOMAP) was off by up to 7 %, so it is not used;
- barrel-distorted video (OpenCV k1 = -0.1; and -0.3, k2 = 0.08): a pinhole self-calibration was 36 % and
  66 % off (the distortion shrinks the image towards the centre, which reads as a longer focal); with the
  radial model the focal was within 2.4 %, 0.4 % and 1.9 % of the truth (pinhole, k1 = -0.1,
  k1 = -0.3) and k1, k2 within 0.02 of the lens's; a distorted video is then undistorted with the estimate.

Where the incremental mapper cannot track the first seconds (a 128 x 128 walk of the tests: nothing
registered, even with the true intrinsics), the estimate is refused and the error asks for --intrinsics or
--fov: a wrong focal with a warning would be worse than a clear request.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from jaxtyping import UInt8

from egoego_lib.slam.intrinsics import Intrinsics

Array = np.ndarray

START_FOV_DEG = 75.0
"""The starting guess (vertical field of view): between a phone's ~60 and a head camera's ~100 degrees."""


@dataclass(frozen=True)
class FocalConfig:
    """How the focal length is estimated."""

    start_fov_deg: float = START_FOV_DEG
    max_frames: int = 90
    """Frames mapped (the first ones, every ``stride``-th): 90 at stride 2 cover the first 6 s at 30 fps."""
    stride: int = 2
    min_registered: float = 0.9
    """Below this share of the frames registered the estimate is refused: a partial model calibrates badly
    (on a hard 128 x 128 walk the global mapper registered 64 % and its focal was 28 % off)."""
    max_features: int = 2048


@dataclass(frozen=True)
class FocalEstimate:
    intrinsics: Intrinsics
    """Square pixels, principal point at the centre, the estimated focal."""
    k1: float
    k2: float
    """Estimated radial distortion (OpenCV's k1, k2; 0 for a pinhole video)."""
    start_fov_deg: float
    frames: int
    """Frames the mapper was given."""
    registered: float
    """Share of them it registered."""
    seconds: float

    @property
    def fov_deg(self) -> float:
        """Vertical field of view of the estimate."""
        return self.intrinsics.fov_y_deg

    def summary(self) -> dict[str, float | int]:
        return {
            "fx": round(self.intrinsics.fx, 2),
            "fov_deg": round(self.fov_deg, 2),
            "k1": round(self.k1, 4),
            "k2": round(self.k2, 4),
            "start_fov_deg": self.start_fov_deg,
            "frames": self.frames,
            "registered": round(self.registered, 3),
            "seconds": round(self.seconds, 1),
        }

    @property
    def distorted(self) -> bool:
        """Distortion large enough to undistort the frames for: more than 3 % at the image corner (a pinhole
        video's estimate reaches 1.4 %; OpenCV k1 = -0.1 makes 20 %)."""
        r2 = (self.intrinsics.width**2 + self.intrinsics.height**2) / (4 * self.intrinsics.fx**2)
        return abs(self.k1 * r2 + self.k2 * r2**2) > 0.03

    def note(self) -> str:
        return focal_note(self.summary())


def focal_note(summary: Mapping[str, Any]) -> str:
    """The warning for an estimate, from its :meth:`FocalEstimate.summary` (what summaries keep)."""
    return (
        f"no intrinsics given: the focal length was estimated by SLAM self-calibration, "
        f"fx = fy = {summary['fx']:.1f} px (vertical field of view {summary['fov_deg']:.1f} degrees, radial "
        f"k1 {summary['k1']:+.3f}, k2 {summary['k2']:+.3f}; from {summary['frames']} frames, "
        f"{100 * summary['registered']:.0f} % registered); pass --intrinsics or --fov (and --lens) if you "
        "know them"
    )


class FocalEstimateError(ValueError):
    """The focal length could not be estimated; the message says why and what to pass instead."""


def estimate_focal(
    frames: UInt8[Array, "T H W 3"], config: FocalConfig = FocalConfig(), num_threads: int = 1
) -> FocalEstimate:
    """Estimate the focal length of ``frames`` (see the module docstring); raises :class:`FocalEstimateError`
    when SLAM fails or registers too little of the first seconds to calibrate on. One thread by default:
    COLMAP is bit-reproducible then, so a rerun gets the same intrinsics (and finds its resume cache)."""
    from egoego_lib.slam.base import SlamError
    from egoego_lib.slam.colmap import ColmapBackend, ColmapConfig

    assert frames.ndim == 4 and frames.shape[-1] == 3, frames.shape
    h, w = frames.shape[1:3]
    sub = frames[:: config.stride][: config.max_frames]
    if len(sub) < 10:
        raise FocalEstimateError(
            f"{len(frames)} frames are too few to estimate the focal length from: pass --intrinsics or --fov"
        )
    start = Intrinsics.from_fov(config.start_fov_deg, w, h)
    slam = ColmapConfig(
        mapper="incremental",
        fallback=False,
        refine_focal=True,
        camera_model="RADIAL",
        chunk_frames=0,
        max_features=config.max_features,
        num_threads=num_threads,
    )
    t0 = time.perf_counter()
    import warnings

    with warnings.catch_warnings():  # a partial track is judged below by the registered share
        warnings.simplefilter("ignore")
        try:
            result = ColmapBackend(slam).run(sub, start)
        except SlamError as e:
            raise FocalEstimateError(
                f"SLAM failed on the first {len(sub)} frames ({e}), so there is nothing to estimate the focal "
                "length from: pass --intrinsics fx,fy,cx,cy or --fov DEG"
            ) from None
    params = (result.diagnostics.get("camera_params_after") or [None])[0]
    registered = float(result.registered.mean())
    if not params or registered < config.min_registered:
        raise FocalEstimateError(
            f"SLAM registered {100 * registered:.0f} % of the first {len(sub)} frames: too little to estimate "
            "the focal length from; pass --intrinsics fx,fy,cx,cy or --fov DEG"
        )
    scale = float(result.diagnostics.get("image_scale") or 1.0)  # frames downscaled for SLAM
    f = round(float(params[0]) / scale, 1)  # 0.1 px: stable across reruns (RADIAL: f, cx, cy, k1, k2)
    k1, k2 = round(float(params[3]), 4), round(float(params[4]), 4)
    K = Intrinsics(f, f, (w - 1) / 2.0, (h - 1) / 2.0, w, h)  # the centre, as Intrinsics.from_fov
    return FocalEstimate(K, k1, k2, config.start_fov_deg, len(sub), registered, time.perf_counter() - t0)
