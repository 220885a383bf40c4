"""Dense optical flow between consecutive frames with OpenCV's DIS (Kroeger et al., ECCV 2016).

DIS on grey frames, MEDIUM preset by default: at 256 x 256 on 2 cores about 8 ms per pair and
0.29 px end-point error against ground-truth flow (reference/TOOLCHAIN.md section 5; RAFT, which the
paper uses, needs a GPU). The layout is OpenCV's: ``flow[t, y, x] = (du, dv)`` in pixels, the
displacement of pixel (x, y) of frame t into frame t + 1, float32, (T - 1, H, W, 2) for T frames.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Literal

import numpy as np
from jaxtyping import Float, UInt8

Array = np.ndarray
Preset = Literal["ultrafast", "fast", "medium"]


@dataclass(frozen=True)
class DisFlowConfig:
    """OpenCV DIS optical flow."""

    preset: Preset = "medium"
    """ultrafast (~1 ms / pair at 256²), fast (~3 ms) or medium (~8 ms, the accurate one)."""
    finest_scale: int | None = None
    """Override the preset's finest pyramid level (0 = full resolution; medium uses 1)."""
    variational_iterations: int | None = None
    """Override the preset's variational refinement iterations (medium: 5; 0 = off)."""
    progress: bool = True
    """Show a progress bar (tqdm) over frame pairs."""

    def create(self):
        """A configured ``cv2.DISOpticalFlow``."""
        import cv2

        presets = {
            "ultrafast": cv2.DISOPTICAL_FLOW_PRESET_ULTRAFAST,
            "fast": cv2.DISOPTICAL_FLOW_PRESET_FAST,
            "medium": cv2.DISOPTICAL_FLOW_PRESET_MEDIUM,
        }
        if self.preset not in presets:
            raise ValueError(f"preset must be one of {sorted(presets)}, got {self.preset!r}")
        dis = cv2.DISOpticalFlow_create(presets[self.preset])  # pyright: ignore[reportAttributeAccessIssue]
        if self.finest_scale is not None:
            dis.setFinestScale(int(self.finest_scale))
        if self.variational_iterations is not None:
            dis.setVariationalRefinementIterations(int(self.variational_iterations))
        return dis


def _grey(frame: Array) -> Array:
    import cv2

    frame = np.asarray(frame)
    if frame.dtype != np.uint8:
        raise ValueError(f"frames must be uint8, got {frame.dtype}")
    if frame.ndim == 2:
        return np.ascontiguousarray(frame)
    if frame.ndim == 3 and frame.shape[2] == 3:
        return cv2.cvtColor(frame, cv2.COLOR_RGB2GRAY)
    raise ValueError(f"a frame must be (H, W) grey or (H, W, 3) RGB, got {frame.shape}")


def iter_flow(
    frames: UInt8[Array, "T H W 3"], config: DisFlowConfig | None = None
) -> Iterator[Float[Array, "H W 2"]]:
    """Forward flow of each consecutive pair, one (H, W, 2) float32 array at a time (low memory)."""
    from egoego_lib.progress import tqdm

    config = config or DisFlowConfig()
    dis = config.create()
    n = len(frames)
    if n < 2:
        return
    prev = _grey(frames[0])
    for t in tqdm(range(1, n), desc="DIS flow", unit="pair", disable=not config.progress, leave=False):
        cur = _grey(frames[t])
        if cur.shape != prev.shape:
            raise ValueError(f"frame {t} is {cur.shape[::-1]}, frame {t - 1} is {prev.shape[::-1]}")
        yield dis.calc(prev, cur, None)
        prev = cur


def compute_flow(
    frames: UInt8[Array, "T H W 3"], config: DisFlowConfig | None = None
) -> Float[Array, "T-1 H W 2"]:
    """(T - 1, H, W, 2) float32 forward flow (pixels) for T frames (zero pairs for T < 2)."""
    frames = np.asarray(frames)
    if frames.ndim not in (3, 4):
        raise ValueError(f"frames must be (T, H, W[, 3]), got {frames.shape}")
    h, w = frames.shape[1:3]
    out = np.empty((max(len(frames) - 1, 0), h, w, 2), np.float32)
    for t, f in enumerate(iter_flow(frames, config)):
        out[t] = f
    return out


def end_point_error(
    flow: Float[Array, "*B H W 2"], reference: Float[Array, "*B H W 2"], border: int = 0
) -> Float[Array, " N"]:
    """Per-pixel end-point errors (pixels) where the reference is finite, ``border`` pixels cropped."""
    flow, reference = np.asarray(flow, np.float64), np.asarray(reference, np.float64)
    if flow.shape != reference.shape:
        raise ValueError(f"flow {flow.shape} and reference {reference.shape} differ")
    if border:
        crop = (..., slice(border, -border), slice(border, -border), slice(None))
        flow, reference = flow[crop], reference[crop]
    err = np.linalg.norm(flow - reference, axis=-1)
    return err[np.isfinite(err)]
