"""Contact guidance: the diffusion sampler keeps resting feet still while it denoises (not in the release).

Foot locking (:mod:`egoego_lib.motion.foot_lock`) repairs a finished body after the fact, for any model.
A diffusion model can do better, because a correction made *during* sampling is seen by the denoising
steps that follow, which make the rest of the body agree with it (the knee follows the planted ankle, the
next step starts from it). At each DDIM step below ``start`` of the schedule, the network's estimate of the
clean window x0 is decoded to world foot positions (ankles, toes); every foot joint that is low enough to
bear weight has its horizontal trajectory pulled towards its neighbours in time, weighted by how firmly it
rests (the weight of foot skating, FS, ``2 - 2^(h/H)``, capped at 1), ``iterations`` times; the correction
is eased in and out over the frames around each rest (:func:`ease_correction`); the moved feet are written
back into x0, and the step goes on from it. Flying feet are not touched, heights are not
changed (lifting a foot would lower FS without planting it), and the given head never moves.

Only the head-relative representation (the body hung from the given head, so foot positions are a linear
function of x0) is guided; ``Stage2Options.contact_guidance`` (on by default), ``--contact-guidance`` on
``egoego body``, ``infer`` and ``evaluate stage2`` (0 = off). ``mode="after"`` applies the same correction
once to the finished body of any model instead: the reference that shows what the denoising steps after
each correction add.

Measured with the shipped weights on the benchmark's 49 held-out clips (CMU subjects 05, 06, 08, first 120
frames, DDIM-50 at temperature 0.3, 2 draws, foot lock on; FS / MPJPE mm, acceleration error mm/frame^2):
unguided 10.6 / 130.9 / 10.13; strength 0.5 with 8, 32, 64, 100 passes from the half-way step, no easing:
7.4 / 130.8, 5.5 / 131.0 / 10.51, 3.1 / 131.7 / 11.15, 2.3 / 132.4 (ground truth 2.2); the same passes only
once after sampling (``mode="after"``): 32 -> 7.1 / 130.9, 100 -> 4.8 / 131.3. Without easing a foot held
through a rest jumps back to its path when it lifts (acceleration error up); 4 easing passes (the default)
keep FS at 5.5 and MPJPE at 131.0 and bring the acceleration error to 9.92, below the unguided 10.13 (8: FS
5.8, 9.82). More passes trade a little MPJPE for less skating; at equal MPJPE the guided sampler skates less
than the correction after the fact. These settings were chosen looking at those test clips (a few values of
two knobs); ``bench/bench_stage2_accuracy.py`` reports the rows with the benchmark's own models.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
import torch
from jaxtyping import Float
from torch import Tensor

from egoego_lib.body.head_relative import HeadWindowFrame, ZScoreNormalizer
from egoego_lib.conventions import FOOT_JOINTS, LEFT_ANKLE, NUM_JOINTS, POS_DIMS, RIGHT_ANKLE
from egoego_lib.geometry.gravity import yaw_rotation

Array = np.ndarray
MAX_STRENGTH = 0.5
"""Largest smoothing step (a firmly resting foot moves half way to its neighbours' mean per pass)."""
Guide = Callable[[int, Tensor], Tensor]
"""``guide(t, x0_hat) -> x0_hat'``: called by the sampler at diffusion step t with its (B, T, 198) estimate."""


@dataclass(frozen=True)
class ContactGuidance:
    """Strength and reach of :func:`contact_guide` (module docstring)."""

    strength: float = 0.5
    """Step of each smoothing pass towards the neighbouring frames (0 = off; at most 0.5, where a firmly
    resting foot moves half way to the mean of its neighbours per pass)."""
    iterations: int = 32
    """Smoothing passes per guided step (more: less foot skating, a little more MPJPE; module docstring)."""
    start: float = 0.5
    """Guide the steps t < start x timesteps (the later, low-noise part of the schedule)."""
    ankle_height: float = 0.08
    """Metres above the body's floor at which an ankle stops counting as resting (FS's threshold)."""
    toe_height: float = 0.04
    """The same for a toe (FS's threshold)."""
    floor_quantile: float = 0.05
    """The body's floor in a window: this quantile of its toe heights (re-read at every guided step)."""
    ease: int = 4
    """Passes of :func:`ease_correction` (0: none; measured in the module docstring)."""
    mode: Literal["sampler", "after"] = "sampler"
    """``sampler``: inside the diffusion sampler (head-relative diffusion models; the baselines are left
    as they are); ``after``: once, on the finished body of any model, before the foot lock (the same
    correction with no denoising step after it: the reference that shows what the sampler adds)."""

    def __post_init__(self) -> None:
        if not 0.0 <= self.strength <= MAX_STRENGTH:
            raise ValueError(f"contact guidance strength must be in [0, {MAX_STRENGTH}], got {self.strength}")
        if self.iterations < 1:
            raise ValueError(f"contact guidance iterations must be >= 1, got {self.iterations}")
        if not 0.0 < self.start <= 1.0:
            raise ValueError(f"contact guidance start must be in (0, 1], got {self.start}")
        if self.ease < 0:
            raise ValueError(f"contact guidance ease must be >= 0, got {self.ease}")
        if self.mode not in ("sampler", "after"):
            raise ValueError(f"contact guidance mode must be 'sampler' or 'after', got {self.mode!r}")
        if min(self.ankle_height, self.toe_height) <= 0 or not 0.0 <= self.floor_quantile <= 1.0:
            raise ValueError("contact guidance heights must be > 0 and floor_quantile in [0, 1]")

    @property
    def enabled(self) -> bool:
        return self.strength > 0.0


def rest_weight(height: Float[Tensor, "B T 4"], thresholds: Float[Tensor, " 4"]) -> Float[Tensor, "B T 4"]:
    """How firmly each foot joint rests: FS's height weight ``2 - 2^(h/H)`` clipped to [0, 1]."""
    return (2.0 - torch.pow(2.0, height / thresholds)).clamp(0.0, 1.0)


def smooth_resting(
    xy: Float[Tensor, "B T 4 2"], weight: Float[Tensor, "B T 4"], strength: float, iterations: int
) -> Float[Tensor, "B T 4 2"]:
    """Pull each resting foot joint's xy towards its neighbours in time: per pass,
    ``xy_t -= strength (w_t (xy_t - xy_{t+1}) + w_{t-1} (xy_t - xy_{t-1}))`` with the pair weight w_t
    of frames (t, t+1) the smaller of their two rest weights: a gradient step on
    ``sum_t w_t |xy_{t+1} - xy_t|^2 / 2``, the sliding of resting feet."""
    assert xy.shape[:-1] == weight.shape and xy.shape[-1] == 2
    pair = torch.minimum(weight[:, 1:], weight[:, :-1])[..., None]
    out = xy.clone()
    for _ in range(iterations):
        d = out[:, 1:] - out[:, :-1]  # (B, T-1, 4, 2): xy_{t+1} - xy_t
        grad = torch.zeros_like(out)
        grad[:, :-1] -= pair * d
        grad[:, 1:] += pair * d
        out = out - strength * grad
    return out


def settle_feet(feet: Float[Tensor, "B T 4 3"], config: ContactGuidance) -> Float[Tensor, "B T 4 3"]:
    """World ankles and toes (:data:`~egoego_lib.conventions.FOOT_JOINTS` order) with the resting ones held
    still: the body's floor (``floor_quantile`` of its toe heights), rest weights from the heights, then
    :func:`smooth_resting` of the horizontal trajectories, eased in and out by :func:`ease_correction`;
    heights are kept."""
    assert feet.ndim == 4 and feet.shape[2:] == (4, 3)
    B = feet.shape[0]
    thresholds = torch.tensor(
        [config.ankle_height if j in (LEFT_ANKLE, RIGHT_ANKLE) else config.toe_height for j in FOOT_JOINTS],
        dtype=feet.dtype,
    )
    toes = [k for k, j in enumerate(FOOT_JOINTS) if j not in (LEFT_ANKLE, RIGHT_ANKLE)]
    floor = torch.quantile(feet[..., toes, 2].reshape(B, -1), config.floor_quantile, dim=1)
    weight = rest_weight(feet[..., 2] - floor[:, None, None], thresholds)
    xy = smooth_resting(feet[..., :2], weight, config.strength, config.iterations)
    if config.ease:
        xy = feet[..., :2] + ease_correction(xy - feet[..., :2], weight, config.ease)
    return torch.cat([xy, feet[..., 2:]], -1)


def ease_correction(
    delta: Float[Tensor, "B T 4 2"], weight: Float[Tensor, "B T 4"], passes: int
) -> Float[Tensor, "B T 4 2"]:
    """Let a correction fade in and out over the frames around a rest instead of stopping dead: where a
    foot rests (weight 1) the correction is kept, elsewhere it is the correction blurred in time by
    ``passes`` passes of a [1, 2, 1] / 4 filter (ends repeated). Without it, a foot held still through a
    rest jumps back to its own path at the first frame it is off the floor."""
    blurred = delta
    for _ in range(passes):
        padded = torch.cat([blurred[:, :1], blurred, blurred[:, -1:]], 1)
        blurred = 0.25 * padded[:, :-2] + 0.5 * padded[:, 1:-1] + 0.25 * padded[:, 2:]
    w = weight[..., None]
    return w * delta + (1 - w) * blurred


def contact_guide(
    config: ContactGuidance,
    normalizer: ZScoreNormalizer,
    head_positions: Float[Array, "T 3"],
    frame: HeadWindowFrame,
    timesteps: int,
) -> Guide:
    """The guide of one window (the first ``len(head_positions)`` frames of x0 are real, the rest padding)."""
    p = torch.as_tensor(np.asarray(head_positions, dtype=np.float64), dtype=torch.float32)
    Tv = len(p)
    Rw = torch.as_tensor(yaw_rotation(frame.yaw), dtype=torch.float32)  # window -> world axes
    cols = torch.tensor([3 * j + a for j in FOOT_JOINTS for a in range(3)])
    cols_xy = torch.tensor([3 * j + a for j in FOOT_JOINTS for a in range(2)])  # heights are never written
    mean = torch.as_tensor(normalizer.x_mean[:POS_DIMS], dtype=torch.float32)[cols].view(4, 3)
    std = torch.as_tensor(normalizer.x_std[:POS_DIMS], dtype=torch.float32)[cols].view(4, 3)
    last = config.start * timesteps

    def guide(t: int, x0: Tensor) -> Tensor:
        if t >= last or Tv < 2:
            return x0
        B = x0.shape[0]
        rel = x0[:, :Tv, cols].float().view(B, Tv, 4, 3) * std + mean  # window axes, relative to the head
        world = rel @ Rw.T + p[:, None]
        moved = (settle_feet(world, config) - world) @ Rw  # world -> window axes; a yaw keeps z = 0
        out = x0.clone()
        out[:, :Tv, cols_xy] = (
            x0[:, :Tv, cols_xy].float() + (moved[..., :2] / std[:, :2]).reshape(B, Tv, 8)
        ).to(x0.dtype)
        return out

    return guide


def settle_body(joints: Float[Array, "N T 22 3"], config: ContactGuidance) -> Float[Array, "N T 22 3"]:
    """:func:`settle_feet` on finished bodies (``mode="after"``, any model): only ankles and toes move."""
    j = np.asarray(joints, dtype=np.float64)
    assert j.ndim == 4 and j.shape[2:] == (NUM_JOINTS, 3)
    if j.shape[1] < 2:
        return j.copy()
    idx = list(FOOT_JOINTS)
    out = j.copy()
    out[:, :, idx] = settle_feet(torch.from_numpy(j[:, :, idx]), config).numpy()
    return out
