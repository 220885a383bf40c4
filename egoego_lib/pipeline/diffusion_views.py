"""One window through the diffusion process, for looking at: the forward process that noises a real body
and the reverse process that turns noise into a body, step by step (notebook 50).

Both work on a single window (the first ``Stage2Options.window`` frames of a clip) in the model's own
normalized space and decode every state back to joint positions with the run's codec, so a reader sees
bodies, not 198 numbers:

* :func:`noised_bodies` decodes ``x_t = sqrt(a_t) x0 + sqrt(1 - a_t) eps`` of the clip's true window at
  chosen diffusion steps ``t`` (what the network is trained to undo);
* :func:`reverse_process` samples the window from its head condition and keeps the network's x0 estimate
  at the steps the sampler visits (DDPM: every one of the 1000; DDIM-k: k of them).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
from jaxtyping import Float

from egoego_lib.conventions import NUM_JOINTS, POSE_DIMS
from egoego_lib.models import HeadDiffusion, SamplerConfig
from egoego_lib.motion import MotionClip
from egoego_lib.pipeline.stage2 import Stage2Predictor, head_of

Array = np.ndarray


@dataclass(frozen=True)
class EncodedWindow:
    """A clip's first window as the model sees it."""

    x0: Float[Array, "T 198"]
    """The true body, normalized (what training noises)."""
    cond: Float[Array, "T C"]
    """The head condition, normalized."""
    p: Float[Array, "T 3"]
    R: Float[Array, "T 3 3"]
    frame: object
    """The codec's canonical frame of the window."""

    @property
    def num_frames(self) -> int:
        return len(self.p)


def _diffusion(predictor: Stage2Predictor) -> HeadDiffusion:
    model = predictor.run.model
    if not isinstance(model, HeadDiffusion):
        raise TypeError(f"{predictor.run.path}: a {predictor.method} run, not a diffusion model")
    return model


def encode_window(predictor: Stage2Predictor, clip: MotionClip) -> EncodedWindow:
    """The first ``predictor.options.window`` frames of ``clip`` (at least 2) in the run's representation."""
    T = min(clip.num_frames, predictor.options.window)
    if T < 2:
        raise ValueError(f"{clip.name}: {clip.num_frames} frame(s); a window needs at least 2")
    gt = clip.slice(0, T)
    p, R = (np.asarray(a, dtype=np.float64) for a in head_of(gt))
    codec = predictor.codec
    frame = codec.frame(p[0], R[0])
    x0 = np.asarray(
        codec.encode(gt.joints[None].astype(np.float64), gt.rotations[None].astype(np.float64), p, frame)
    )[0]
    cond = np.asarray(codec.cond(p, R, frame))
    assert x0.shape == (T, POSE_DIMS) and cond.shape[0] == T
    return EncodedWindow(x0=x0, cond=cond, p=p, R=R, frame=frame)


def decode_window(
    predictor: Stage2Predictor, w: EncodedWindow, x: Float[Array, "T 198"]
) -> Float[Array, "T 22 3"]:
    """Joint positions of a (normalized) window state, hung on the window's head as the codec decodes."""
    x = np.asarray(x, dtype=np.float64)
    assert x.shape == (w.num_frames, POSE_DIMS), x.shape
    joints, _ = predictor.codec.decode(x[None], w.p, w.R, w.frame)
    joints = np.asarray(joints)[0]
    assert joints.shape == (w.num_frames, NUM_JOINTS, 3)
    return joints


def noised_bodies(
    predictor: Stage2Predictor, clip: MotionClip, steps: Sequence[int], seed: int = 0
) -> dict[int, Float[Array, "T 22 3"]]:
    """The clip's true window after ``t`` steps of the forward process, decoded, for each ``t`` in
    ``steps`` (one noise draw shared by all steps, so the rows differ only in how much of it is mixed in)."""
    model = _diffusion(predictor)
    w = encode_window(predictor, clip)
    bad = [t for t in steps if not 0 <= t < model.timesteps]
    if bad:
        raise ValueError(f"diffusion steps must be in 0 .. {model.timesteps - 1}, got {bad}")
    x0 = torch.from_numpy(w.x0).float()[None]
    noise = torch.randn(x0.shape, generator=torch.Generator().manual_seed(seed))
    out = {}
    for t in steps:
        x_t = model.q_sample(x0, torch.tensor([t]), noise)
        out[int(t)] = decode_window(predictor, w, x_t[0].double().numpy())
    return out


def reverse_process(
    predictor: Stage2Predictor,
    clip: MotionClip,
    sampler: SamplerConfig,
    keep: Sequence[int],
    seed: int = 0,
) -> dict[int, Float[Array, "T 22 3"]]:
    """Sample the window of ``clip`` from its head condition with ``sampler`` and return the network's x0
    estimate, decoded, at the visited step nearest each step in ``keep`` (keys: the steps actually visited,
    in the order the sampler visits them: from high noise to none). The predictor's contact guidance, when
    it guides, acts on the estimates as it does in ``predictor.predict``."""
    model = _diffusion(predictor)
    w = encode_window(predictor, clip)
    L = predictor.options.window
    cond = np.zeros((L, w.cond.shape[1]))
    cond[: w.num_frames] = w.cond
    valid = np.zeros(L, dtype=bool)
    valid[: w.num_frames] = True
    seen: dict[int, torch.Tensor] = {}
    model.predict(
        torch.from_numpy(cond).float()[None],
        torch.from_numpy(valid)[None],
        generator=torch.Generator().manual_seed(seed),
        sampler=sampler,
        trace=lambda t, x0: seen.__setitem__(t, x0[0, : w.num_frames].clone()),
        guide=predictor.window_guide(w.p, w.frame),
    )
    visited = np.array(sorted(seen, reverse=True))
    chosen = []
    for k in keep:
        t = int(visited[np.argmin(np.abs(visited - k))])
        if t not in chosen:
            chosen.append(t)
    chosen.sort(reverse=True)
    return {t: decode_window(predictor, w, seen[t].double().numpy()) for t in chosen}


__all__ = ["EncodedWindow", "decode_window", "encode_window", "noised_bodies", "reverse_process"]
