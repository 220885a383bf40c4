"""Cheap summaries of dense flow for a learned encoder (HeadNet's input, in place of RAFT + ResNet).

Per frame pair:

* ``grid`` (g, g, 2): the flow averaged over a g x g grid of cells (default 16 x 16), divided by
  the image width, so the numbers do not depend on the resolution (fraction of the image width per
  frame; multiply by ``width / fx`` for radians with a pinhole camera);
* ``stats`` (len(STAT_NAMES),): global statistics in the same units: mean and spread of (u, v),
  mean / median / 90th percentile of the magnitude, and the divergence, curl and shears of the
  least-squares affine flow ``(u, v) = A (x, y) + b`` over the image (x, y in image widths, centred):
  divergence ~ forward motion, curl ~ roll, ``mean_u`` / ``mean_v`` ~ yaw / pitch plus sideways motion;
  ``valid`` is the share of finite pixels (ground-truth flow has NaN where it is undefined).

:func:`flow_summaries` computes them straight from frames without keeping the dense flow.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from jaxtyping import Float, UInt8

from egoego_lib.flow.dis import DisFlowConfig, iter_flow

Array = np.ndarray

STAT_NAMES: tuple[str, ...] = (
    "mean_u",
    "mean_v",
    "std_u",
    "std_v",
    "mean_mag",
    "median_mag",
    "p90_mag",
    "divergence",
    "curl",
    "shear_a",
    "shear_b",
    "valid",
)


@dataclass(frozen=True, eq=False)
class FlowSummary:
    """Flow summaries of T - 1 frame pairs."""

    grid: Float[Array, "N G G 2"]
    """Cell-averaged flow, image widths per frame (NaN for cells without a finite pixel)."""
    stats: Float[Array, "N S"]
    """Global statistics, columns named by :data:`STAT_NAMES`."""
    width: int
    height: int

    @property
    def stat_names(self) -> tuple[str, ...]:
        return STAT_NAMES

    def stat(self, name: str) -> Float[Array, " N"]:
        return self.stats[:, STAT_NAMES.index(name)]

    def vectors(self) -> Float[Array, "N D"]:
        """(T - 1, g * g * 2 + len(STAT_NAMES)) float32 feature vectors (NaN cells -> 0)."""
        flat = np.nan_to_num(self.grid.reshape(len(self.grid), -1))
        return np.concatenate([flat, np.nan_to_num(self.stats)], axis=1).astype(np.float32)

    def __len__(self) -> int:
        return len(self.grid)


class _Summariser:
    """Precomputed cell indices and the affine design matrix for one image size and grid."""

    def __init__(self, height: int, width: int, grid: int) -> None:
        if grid < 1 or grid > min(height, width):
            raise ValueError(
                f"grid must be in [1, {min(height, width)}] for {width}x{height} flow, got {grid}"
            )
        self.h, self.w, self.g = height, width, grid
        rows = (np.arange(height) * grid) // height
        cols = (np.arange(width) * grid) // width
        self.cell = (rows[:, None] * grid + cols[None, :]).ravel()
        ys, xs = np.mgrid[0:height, 0:width]
        self.x = ((xs - (width - 1) / 2) / width).ravel()
        self.y = ((ys - (height - 1) / 2) / width).ravel()

    def __call__(self, flow: Array) -> tuple[Array, Array]:
        if flow.shape != (self.h, self.w, 2):
            raise ValueError(f"flow must be ({self.h}, {self.w}, 2), got {flow.shape}")
        uv = flow.reshape(-1, 2).astype(np.float64) / self.w
        ok = np.isfinite(uv).all(axis=1)
        n_cells = self.g * self.g
        count = np.bincount(self.cell[ok], minlength=n_cells)
        grid = np.full((n_cells, 2), np.nan)
        has = count > 0
        for c in range(2):
            grid[has, c] = np.bincount(self.cell[ok], weights=uv[ok, c], minlength=n_cells)[has] / count[has]
        stats = np.full(len(STAT_NAMES), np.nan)
        stats[-1] = ok.mean()
        if ok.sum() >= 3:
            u, v = uv[ok, 0], uv[ok, 1]
            mag = np.hypot(u, v)
            A = np.stack([self.x[ok], self.y[ok], np.ones(int(ok.sum()))], axis=1)
            (ux, uy, _), *_ = np.linalg.lstsq(A, u, rcond=None)
            (vx, vy, _), *_ = np.linalg.lstsq(A, v, rcond=None)
            stats[:-1] = [
                u.mean(),
                v.mean(),
                u.std(),
                v.std(),
                mag.mean(),
                np.median(mag),
                np.percentile(mag, 90),
                ux + vy,
                vx - uy,
                ux - vy,
                uy + vx,
            ]
        return grid.reshape(self.g, self.g, 2).astype(np.float32), stats.astype(np.float32)


def summarize_flow(flow: Float[Array, "N H W 2"], grid: int = 16) -> FlowSummary:
    """Summaries of dense flow (pixels; NaN allowed, e.g. ground-truth flow)."""
    flow = np.asarray(flow)
    if flow.ndim != 4 or flow.shape[-1] != 2:
        raise ValueError(f"flow must be (N, H, W, 2), got {flow.shape}")
    h, w = flow.shape[1:3]
    summarise = _Summariser(h, w, grid)
    parts = [summarise(f) for f in flow]
    return _stack(parts, grid, w, h)


def flow_summaries(
    frames: UInt8[Array, "T H W 3"], config: DisFlowConfig | None = None, grid: int = 16
) -> FlowSummary:
    """DIS flow of consecutive frames, summarised pair by pair (the dense flow is never stored)."""
    frames = np.asarray(frames)
    h, w = frames.shape[1:3]
    summarise = _Summariser(h, w, grid)
    return _stack([summarise(f) for f in iter_flow(frames, config)], grid, w, h)


def _stack(parts: list[tuple[Array, Array]], grid: int, width: int, height: int) -> FlowSummary:
    if not parts:
        return FlowSummary(
            np.zeros((0, grid, grid, 2), np.float32),
            np.zeros((0, len(STAT_NAMES)), np.float32),
            width,
            height,
        )
    return FlowSummary(np.stack([g for g, _ in parts]), np.stack([s for _, s in parts]), width, height)
