"""Optional DROID-SLAM adapter (the paper's SLAM; needs a CUDA GPU, never required here).

DROID-SLAM (Teed & Deng, NeurIPS 2021; https://github.com/princeton-vl/DROID-SLAM) is not on PyPI.
To use it: clone the repository with ``--recursive``, build its extensions (``python setup.py
install``, CUDA toolkit matching your torch), download ``droid.pth``, and put the repository's
``droid_slam`` folder on ``PYTHONPATH`` so that ``import droid`` works. Then::

    egoego slam video.mp4 --out traj.npz --fov 90 --backend droid --droid-weights droid.pth

Without it, :class:`DroidSlamBackend` raises :class:`~egoego_lib.slam.base.BackendUnavailable` with
these instructions; use the default ``colmap`` backend instead.

Frames are fed as in DROID-SLAM's ``demo.py``: BGR, resized to about 384 x 512 pixels and cropped to
a multiple of 8, as a ``(1, 3, H, W)`` uint8 tensor (the demo's ``image[None]``: DROID's frontend
indexes the batch dimension), with ``[fx, fy, cx, cy]`` scaled to the resized image as a float32
tensor; ``Droid.terminate`` gets the same stream again and returns every frame's camera -> world pose
as ``[tx, ty, tz, qx, qy, qz, qw]`` (lietorch order, scalar last). ``tests/unit/test_slam_droid_contract.py``
checks this against a stand-in ``droid`` module.

:func:`droid_array_to_poses` reads such T x 7 arrays, e.g. the official EgoEgo release's precomputed
files, which that release reads as **wxyz** (likely a misreading: on its demo sequence that reading
leaves a residual rotation against the ground truth, ``eval.paper_numbers.RELEASE_DEMO``);
``quat_order="wxyz"`` reproduces that reading.
"""

from __future__ import annotations

import importlib
import time
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace
from typing import Literal

import numpy as np
from jaxtyping import Float, UInt8

from egoego_lib.conventions import FPS
from egoego_lib.geometry.rotations import quat_to_matrix, xyzw_to_wxyz
from egoego_lib.geometry.transforms import make_transform
from egoego_lib.slam.base import BackendUnavailable, SlamResult
from egoego_lib.slam.inputs import check_frames
from egoego_lib.slam.intrinsics import Intrinsics
from egoego_lib.slam.postprocess import QualityConfig, build_result

Array = np.ndarray

INSTALL_HINT = (
    "DROID-SLAM is not installed (`import droid` failed). It is optional and needs a CUDA GPU: clone "
    "https://github.com/princeton-vl/DROID-SLAM --recursive, run `python setup.py install` in it, download "
    "droid.pth, and add its droid_slam/ folder to PYTHONPATH. Otherwise use --backend colmap (the default)."
)


def droid_available() -> bool:
    """Whether ``import droid`` (DROID-SLAM's package) and torch with CUDA are usable."""
    try:
        importlib.import_module("droid")
        import torch

        return bool(torch.cuda.is_available())
    except ImportError:
        return False


def droid_array_to_poses(
    array: Float[Array, "T 7"], quat_order: Literal["xyzw", "wxyz"] = "xyzw"
) -> Float[Array, "T 4 4"]:
    """(T, 4, 4) ``T_slam_cam`` from DROID-SLAM's ``[t, q]`` rows (``xyzw``: DROID's own order)."""
    a = np.asarray(array, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 7:
        raise ValueError(f"DROID-SLAM trajectories are (T, 7) [tx ty tz q...], got {a.shape}")
    q = xyzw_to_wxyz(a[:, 3:]) if quat_order == "xyzw" else a[:, 3:]
    return make_transform(quat_to_matrix(q), a[:, :3])


@dataclass(frozen=True)
class DroidConfig:
    """DROID-SLAM's demo.py settings (its defaults)."""

    weights: str = "droid.pth"
    """Path to the network weights."""
    buffer: int = 512
    """Keyframe buffer size."""
    beta: float = 0.3
    filter_thresh: float = 2.4
    warmup: int = 8
    keyframe_thresh: float = 4.0
    frontend_thresh: float = 16.0
    frontend_window: int = 25
    frontend_radius: int = 2
    frontend_nms: int = 1
    backend_thresh: float = 22.0
    backend_radius: int = 2
    backend_nms: int = 3
    pixels: int = 384 * 512
    """Frames are resized to about this many pixels."""
    quality: QualityConfig = field(default_factory=QualityConfig)


class DroidSlamBackend:
    """DROID-SLAM behind the SLAM backend protocol; importing this module never needs DROID-SLAM."""

    name = "droid"

    def __init__(self, config: DroidConfig | None = None) -> None:
        self.config = config or DroidConfig()

    def _import(self):
        try:
            droid = importlib.import_module("droid")
            import torch
        except ImportError as e:
            raise BackendUnavailable(f"{INSTALL_HINT} ({e})") from None
        if not torch.cuda.is_available():
            raise BackendUnavailable("DROID-SLAM needs a CUDA GPU; none is available. Use --backend colmap.")
        if not Path(self.config.weights).is_file():
            raise BackendUnavailable(
                f"{self.config.weights}: DROID-SLAM weights not found (download droid.pth)"
            )
        return droid.Droid, torch

    def run(self, frames: UInt8[Array, "T H W 3"], K: Intrinsics, fps: float = FPS) -> SlamResult:
        Droid, torch = self._import()
        import cv2

        check_frames(frames, source="droid input")
        cfg = self.config
        h0, w0 = frames.shape[1:3]
        k = np.sqrt(cfg.pixels / (h0 * w0))
        h1, w1 = int(h0 * k), int(w0 * k)
        intr = torch.as_tensor(
            [K.fx * w1 / w0, K.fy * h1 / h0, K.cx * w1 / w0, K.cy * h1 / h0], dtype=torch.float32
        )

        def stream():
            for t, f in enumerate(frames):
                img = cv2.resize(cv2.cvtColor(f, cv2.COLOR_RGB2BGR), (w1, h1))[: h1 - h1 % 8, : w1 - w1 % 8]
                image = torch.as_tensor(np.ascontiguousarray(img)).permute(2, 0, 1)[None]  # (1, 3, H, W)
                assert image.shape == (1, 3, h1 - h1 % 8, w1 - w1 % 8) and image.dtype == torch.uint8
                yield t, image, intr

        args = SimpleNamespace(
            **{k: v for k, v in cfg.__dict__.items() if k not in ("pixels", "quality")},
            image_size=[h1 - h1 % 8, w1 - w1 % 8],
            disable_vis=True,
            stereo=False,
            upsample=False,
        )
        t0 = time.perf_counter()
        droid = None
        for t, image, intrinsics in stream():
            if droid is None:
                droid = Droid(args)
            droid.track(t, image, intrinsics=intrinsics)
        assert droid is not None
        traj = np.asarray(droid.terminate(stream()))
        if traj.shape != (len(frames), 7):
            raise RuntimeError(f"DROID-SLAM returned a {traj.shape} trajectory for {len(frames)} frames")
        poses = droid_array_to_poses(traj, "xyzw")
        result, _ = build_result(
            [poses],
            self.name,
            fps,
            cfg.quality,
            None,
            timings={"total": time.perf_counter() - t0},
            diagnostics={"image_size": [h1, w1]},
        )
        return result
