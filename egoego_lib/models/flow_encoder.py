"""HeadNet's input: per-frame-pair optical-flow features, in place of RAFT + a frozen ImageNet ResNet-18.

The paper encodes each RAFT flow field with a frozen ImageNet ResNet-18 (whose final layer the release
even replaces by a random, unseeded Linear; ``reference/EGOEGO_OFFICIAL.md`` section 6). Those weights
cannot be downloaded here, and a CNN trained from scratch on a few thousand tiny-ARES flow fields costs
far more CPU time than the notebook budget allows while having to learn what is already known in closed
form. So the features are hand-made and cheap, and HeadNet (a transformer over 60 of them) learns the rest:

1. **DIS flow** (OpenCV, MEDIUM preset) between consecutive frames, after resizing the frames to
   ``size`` pixels wide (default 112: 4x fewer pixels than ARES's 224, ~1.3 ms per pair on 2 cores);
2. the **flow summary** of :mod:`egoego_lib.flow.features` (a 16 x 16 grid of cell-mean flow and 12
   global statistics, in image widths per frame: 524 numbers);
3. two **rigid-motion fits** with the known intrinsics (``rigid_fit``, 9 numbers): the instantaneous
   motion field of a camera rotating by ``w`` and translating by ``t`` in front of a scene at inverse
   depth ``rho`` is linear in ``w`` and ``a = rho t`` (Longuet-Higgins and Prazdny 1980). Least squares
   of ``w`` alone (3) and of ``(w, a)`` with one constant inverse depth (6), in radians per frame: a
   direct, intrinsics-aware estimate of the head's angular velocity that the network refines.

The features depend on the intrinsics only through (3); (1)-(2) are in image widths, so a video with a
very different field of view than the training data (ARES: 90 degrees) is out of distribution.

4. optionally (``dense`` > 0), the **flow field itself** for a learned encoder (issue 19 item 4; HeadNet's
   ``encoder="cnn"``, the paper's RAFT -> ResNet-18 path in small): the flow pooled to ``dense x dense``
   cells in normalized image-plane units (pixels / focal length, so the same head rotation gives the same
   field whatever the resolution), followed by the cells' normalized centre coordinates
   ``(u - cx) / fx`` (``dense``) and ``(v - cy) / fy`` (``dense``), from which the encoder builds
   coordinate channels: the rotational flow is a fixed function of them, so the CNN can be
   intrinsics-aware without seeing ``K`` (:func:`dense_flow_field`, :func:`split_dense`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from jaxtyping import Float, UInt8

from egoego_lib.flow import DisFlowConfig, compute_flow, summarize_flow
from egoego_lib.flow.dis import Preset
from egoego_lib.flow.features import STAT_NAMES

Array = np.ndarray


@dataclass(frozen=True)
class FlowFeatureConfig:
    """How a video becomes per-pair feature vectors."""

    size: int = 112
    """Frames are resized to this width (height keeps the aspect ratio) before the flow; 0 = as they are."""
    preset: Preset = "medium"
    """DIS preset (ultrafast / fast / medium)."""
    grid: int = 16
    """Cells per side of the flow summary grid."""
    rigid_fit: bool = True
    """Append the two least-squares rigid-motion fits (9 numbers, radians per frame)."""
    fit_step: int = 2
    """Use every n-th pixel (in x and y) for the rigid fits."""
    dense: int = 0
    """Append the flow field pooled to dense x dense cells (and the cells' coordinates) for a learned
    encoder; 0 = none (the hand-made features only)."""

    @property
    def handmade_dim(self) -> int:
        """Dims of the hand-made part (flow summary and rigid fits), which comes first."""
        return 2 * self.grid * self.grid + len(STAT_NAMES) + (9 if self.rigid_fit else 0)

    @property
    def dense_dim(self) -> int:
        """Dims of the dense part: 2 flow channels of dense x dense cells, then 2 x dense coordinates."""
        return 2 * self.dense * self.dense + 2 * self.dense

    @property
    def dim(self) -> int:
        """Feature dims per frame pair."""
        return self.handmade_dim + self.dense_dim

    def cache_dict(self) -> dict[str, object]:
        """The fields that define the features, for cache keys: ``dense`` only when on, so the caches of
        features made before it existed stay valid (the values are the same)."""
        d = asdict(self)
        if not self.dense:
            del d["dense"]
        return d


def _resize(frames: Array, K: Array, size: int) -> tuple[Array, Array]:
    import cv2

    h, w = frames.shape[1:3]
    if not size or size == w:
        return frames, K
    nw, nh = int(size), max(2, round(size * h / w))
    sx, sy = nw / w, nh / h
    small = np.stack([cv2.resize(f, (nw, nh), interpolation=cv2.INTER_AREA) for f in frames])
    K2 = np.array(K, dtype=np.float64).copy()
    K2[0, 0] *= sx
    K2[1, 1] *= sy
    K2[0, 2] = (K[0, 2] + 0.5) * sx - 0.5
    K2[1, 2] = (K[1, 2] + 0.5) * sy - 0.5
    return small, K2


def rigid_motion_fit(
    flow: Float[Array, "N H W 2"], K: Float[Array, "3 3"], step: int = 2
) -> Float[Array, "N 9"]:
    """Least-squares camera rotation ``w`` (rad per frame, camera frame) from flow, alone (3) and jointly
    with a translation over a constant inverse depth (6); NaN flow pixels are treated as zero."""
    flow = np.asarray(flow, dtype=np.float64)[:, ::step, ::step]
    N, h, w = flow.shape[:3]
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    vs, us = np.mgrid[0:h, 0:w] * step
    x = ((us - cx) / fx).ravel()
    y = ((vs - cy) / fy).ravel()
    zeros, ones = np.zeros_like(x), np.ones_like(x)
    # u' = x y wx - (1 + x^2) wy + y wz + (-ax + x az);  v' = (1 + y^2) wx - x y wy - x wz + (-ay + y az)
    rows_u = np.stack([x * y, -(1 + x * x), y, -ones, zeros, x], axis=1)
    rows_v = np.stack([1 + y * y, -x * y, -x, zeros, -ones, y], axis=1)
    A = np.concatenate([rows_u, rows_v])  # (2M, 6)
    b = np.concatenate(
        [np.nan_to_num(flow[..., 0]).reshape(N, -1) / fx, np.nan_to_num(flow[..., 1]).reshape(N, -1) / fy],
        axis=1,
    ).T  # (2M, N)
    w_only = np.linalg.lstsq(A[:, :3], b, rcond=None)[0].T
    joint = np.linalg.lstsq(A, b, rcond=None)[0].T
    return np.concatenate([w_only, joint], axis=1)


def dense_flow_field(
    flow: Float[Array, "N H W 2"], K: Float[Array, "3 3"], cells: int
) -> Float[Array, "N D"]:
    """(N, 2 cells^2 + 2 cells) float32: the flow's cell means on a ``cells x cells`` grid in normalized
    image-plane units (u / fx, v / fy; channel-major: all u cells row by row, then all v cells), then the
    cells' normalized centre coordinates along x (cells) and along y (cells). NaN pixels are skipped; a
    cell without a finite pixel is 0. Frames smaller than ``cells`` pixels are refused."""
    flow = np.asarray(flow, dtype=np.float64)
    N, H, W = flow.shape[:3]
    if cells < 1 or H < cells or W < cells:
        raise ValueError(
            f"a {cells} x {cells} dense flow field needs frames of at least that size, got {H} x {W}"
        )
    ys = np.linspace(0, H, cells + 1).round().astype(int)
    xs = np.linspace(0, W, cells + 1).round().astype(int)
    finite = np.isfinite(flow).all(-1)
    f = np.where(finite[..., None], flow, 0.0)
    # cell sums through a summed-area table: exact cell means for any H, W (cells of unequal size)
    S = np.zeros((N, H + 1, W + 1, 3))
    S[:, 1:, 1:, :2] = f.cumsum(1).cumsum(2)
    S[:, 1:, 1:, 2] = finite.cumsum(1).cumsum(2)
    box = S[:, ys[1:]][:, :, xs[1:]] - S[:, ys[:-1]][:, :, xs[1:]] - S[:, ys[1:]][:, :, xs[:-1]]
    box = box + S[:, ys[:-1]][:, :, xs[:-1]]
    mean = box[..., :2] / np.maximum(box[..., 2:], 1.0)
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    field = np.stack([mean[..., 0] / fx, mean[..., 1] / fy], axis=1).reshape(N, -1)
    u = ((xs[:-1] + xs[1:]) / 2 - 0.5 - cx) / fx
    v = ((ys[:-1] + ys[1:]) / 2 - 0.5 - cy) / fy
    coords = np.broadcast_to(np.concatenate([u, v]), (N, 2 * cells))
    out = np.concatenate([field, coords], axis=1).astype(np.float32)
    assert out.shape == (N, 2 * cells * cells + 2 * cells)
    return out


def split_dense(
    features: Float[Array, "... D"], config: FlowFeatureConfig
) -> tuple[Float[Array, "... C C 2"], Float[Array, "... C"], Float[Array, "... C"]]:
    """The dense part of feature vectors (numpy or torch) as (flow field ``[..., row, col, (u, v)]``,
    x coordinates of the columns, y coordinates of the rows)."""
    c, h = config.dense, config.handmade_dim
    if not c:
        raise ValueError("these features have no dense flow field (FlowFeatureConfig.dense = 0)")
    lead = features.shape[:-1]
    field = features[..., h : h + 2 * c * c].reshape(*lead, 2, c, c)
    field = np.moveaxis(field, -3, -1) if isinstance(field, np.ndarray) else field.movedim(-3, -1)
    xs = features[..., h + 2 * c * c : h + 2 * c * c + c]
    ys = features[..., h + 2 * c * c + c : h + 2 * c * c + 2 * c]
    return field, xs, ys


def flow_features(
    frames: UInt8[Array, "T H W 3"],
    K: Float[Array, "3 3"],
    config: FlowFeatureConfig | None = None,
    progress: bool = False,
    block: int = 256,
) -> Float[Array, "N D"]:
    """(T - 1, config.dim) float32 features of T RGB frames with pinhole intrinsics ``K`` (pixels of
    these frames). Black or textureless frames give (near) zero flow, hence uninformative features.
    ``block``: frame pairs processed at a time (memory; the result does not depend on it)."""
    c = config or FlowFeatureConfig()
    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8:
        raise ValueError(f"frames must be (T, H, W, 3) uint8 RGB, got {frames.dtype} {frames.shape}")
    if len(frames) < 2:
        raise ValueError(f"flow features need at least 2 frames, got {len(frames)}")
    from egoego_lib.progress import tqdm

    # Blocks of frame pairs: DIS runs on each pair alone (no initial flow), so the features are the same as
    # in one piece, and the dense flow of at most `block` pairs is held at a time (a 4-minute video's flow
    # at 112 px would be 0.7 GB).
    n = len(frames) - 1
    out = np.empty((n, c.dim), np.float32)
    with tqdm(total=n, desc="flow features", unit="pair", disable=not progress, leave=False) as bar:
        for a in range(0, n, block):
            b = min(n, a + block)
            small, K2 = _resize(frames[a : b + 1], np.asarray(K, dtype=np.float64), c.size)
            flow = compute_flow(small, DisFlowConfig(preset=c.preset, progress=False))
            parts = [summarize_flow(flow, c.grid).vectors()]
            if c.rigid_fit:
                parts.append(rigid_motion_fit(flow, K2, c.fit_step).astype(np.float32))
            if c.dense:
                parts.append(dense_flow_field(flow, K2, c.dense))
            out[a:b] = np.concatenate(parts, axis=1)
            bar.update(b - a)
    assert out.shape == (len(frames) - 1, c.dim)
    return out
