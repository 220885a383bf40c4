"""Stage 2: full-body motion from a head trajectory (the head-only entry point).

Two representations (a run's ``data.representation``; :class:`WindowCodec`): ``head_relative`` (every
profile's default: the body relative to the head at each frame, so the given head is reproduced exactly,
nothing is clamped and nothing drifts with length; :mod:`egoego_lib.body.head_relative`) and ``official``
(the release's, described next).

Input: head positions ``p_head_world`` (T, 3) and rotations ``R_world_head`` (T, 3, 3) in the z-up world,
metres, 30 fps, floor at z = 0 (see :mod:`egoego_lib.conventions`), any T >= 2 (NaN, jumps over 2 m
between frames and non-rotation matrices are refused, naming the frame). Output: N sampled body
motions as joints (N, T, 22, 3) and global rotations (N, T, 22, 3, 3) in the same world, ready to become
:class:`~egoego_lib.motion.MotionClip` s (local rotations by global-to-local IK).

How (official ``p_sample_loop_sliding_window_w_canonical``, ``reference/EGOEGO_OFFICIAL.md`` section 5):
windows of 120 frames; each window is canonicalized from the input head at its first frame (yaw of the
head's left axis removed, head x, y moved to 0); the head goes into the 9 condition dims (position
normalized with the run's min-max statistics); for windows after the first, the first 10 frames
(``overlap``) are the previous window's result re-expressed in the new window's canonical frame and
written into the sample after every denoising step. Improvement over the release (``blend``, default 10;
0 = the release, stride 110): the next 10 shared frames are cross-faded from the previous window's result
to the new window's, which removes the jump the release leaves at every seam (stride 100). A window
shorter than 120 frames (a short input or the last window) is zero-padded and its padding masked. Decoding: de-normalize, 6D -> rotation matrix,
undo the canonical frame; joints by FK of the predicted rotations from the predicted root position
(``joints="fk"``, as the release evaluates) or the predicted joint positions (``joints="predicted"``).
The head-relative representation windows the same way (its windows carry no absolute position, so the
prefix is the previous result re-expressed relative to this window's head) and decodes onto the given
head.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, Protocol

import numpy as np
import torch
from jaxtyping import Float

from egoego_lib.body.head_relative import (
    COND_DIMS,
    HeadWindowFrame,
    ZScoreNormalizer,
    decode_body,
    encode_body,
)
from egoego_lib.body.head_relative import head_condition as head_relative_condition
from egoego_lib.body.kinematics import joints_from_global
from egoego_lib.body.representation import (
    CanonicalFrame,
    MinMaxNormalizer,
    canonical_frame,
    from_pose_vector,
    to_pose_vector,
)
from egoego_lib.conventions import FPS, HEAD, HEAD_POS_SLICE, HEAD_ROT6D_SLICE, NUM_JOINTS, POSE_DIMS, WINDOW
from egoego_lib.geometry.rotations import matrix_to_rot6d, orthonormalize, quat_to_matrix
from egoego_lib.models import HeadDiffusion, SamplerConfig
from egoego_lib.motion.clip import MotionClip
from egoego_lib.motion.foot_lock import foot_lock
from egoego_lib.pipeline.guidance import ContactGuidance, Guide, contact_guide, settle_body
from egoego_lib.progress import tqdm
from egoego_lib.train.checkpoint import LoadedRun, load_run

Array = np.ndarray


@dataclass(frozen=True)
class Stage2Options:
    """How a head trajectory becomes body motion."""

    sampler: SamplerConfig = field(default_factory=lambda: SamplerConfig(method="ddim", steps=50))
    """Diffusion sampler (ignored by the regression baselines). The paper: DDPM, 1000 steps."""
    window: int = WINDOW
    """Frames per window (official 120)."""
    overlap: int = 10
    """Frames of the previous window written into the next one as its known prefix (official 10)."""
    blend: int = 10
    """Further shared frames after the prefix, cross-faded from the previous window's result to the new
    window's (positions linearly, rotations linearly then re-orthonormalized). The release uses 0: the new
    window's own frames start right after the prefix, which leaves a jump at every seam (about 5x the
    joint acceleration elsewhere; bench_stage2_speed); 10 removes it. Set 0 for the official stitching."""
    joints: Literal["auto", "fk", "predicted"] = "auto"
    """Joint positions by FK of the predicted rotations (``official``: from the predicted root, as the
    release evaluates; ``head_relative``: hung from the given head), or as predicted. ``auto``: FK for
    ``official``, predicted for ``head_relative``."""
    foot_lock: Literal["auto", "on", "off"] = "auto"
    """Keep resting feet still by two-bone IK of the legs (:mod:`egoego_lib.motion.foot_lock`; not in
    the release). ``auto``: on for the head-relative representations, off for ``official``."""
    contact_guidance: ContactGuidance = field(default_factory=ContactGuidance)
    """Keep resting feet still *while* the diffusion model samples (:mod:`egoego_lib.pipeline.guidance`;
    not in the release). On by default for head-relative diffusion models; the release's representation
    and the regression baselines are not guided (``mode="after"`` corrects any model's finished body).
    ``ContactGuidance(strength=0)``: off."""
    device: Literal["cpu", "cuda", "auto"] = "cpu"
    """Where the model runs (``auto``: the GPU if there is one). Random draws are made on the CPU, so a
    seed gives the same samples on either device (up to floating point)."""

    def __post_init__(self) -> None:
        if self.overlap < 0 or self.blend < 0 or self.overlap + self.blend >= self.window:
            raise ValueError(
                f"need overlap >= 0, blend >= 0 and overlap + blend < window; got {self.overlap}, {self.blend}, {self.window}"
            )

    @property
    def stride(self) -> int:
        """Frames between window starts."""
        return self.window - self.overlap - self.blend


@dataclass(frozen=True, eq=False)
class BodySamples:
    """N body motions for one head trajectory, world frame."""

    joints: Float[Array, "N T 22 3"]
    rotations: Float[Array, "N T 22 3 3"]
    """Global joint rotations ``R_world_joint``."""
    method: str = ""

    @property
    def num_samples(self) -> int:
        return int(self.joints.shape[0])

    def clip(self, i: int = 0, name: str = "") -> MotionClip:
        """Sample ``i`` as a native clip (``MotionClip.local_rotations()`` gives the IK'd local rotations)."""
        return MotionClip(
            joints=self.joints[i],
            rotations=self.rotations[i],
            fps=FPS,
            name=name or f"{self.method} sample {i}",
            source=f"egoego_lib stage 2 ({self.method})",
        )

    def clips(self, name: str = "") -> list[MotionClip]:
        return [self.clip(i, f"{name} sample {i}" if name else "") for i in range(self.num_samples)]


def window_starts(num_frames: int, window: int = WINDOW, overlap: int = 10) -> list[int]:
    """First frame of each window: 0, stride, 2 stride, ... (stride = window - overlap, overlap counting
    prefix and blend frames) until the input is covered."""
    stride = window - overlap
    starts = [0]
    while starts[-1] + window < num_frames:
        starts.append(starts[-1] + stride)
    return starts


def head_condition(
    head_positions: Float[Array, "T 3"],
    head_rotations: Float[Array, "T 3 3"],
    frame: CanonicalFrame,
    normalizer,
) -> Float[Array, "T 198"]:
    """The 198-d condition of a window: canonicalized, normalized head in the 9 head dims, zeros elsewhere."""
    T = len(head_positions)
    x = np.zeros((T, POSE_DIMS))
    x[:, HEAD_POS_SLICE] = frame.apply_points(head_positions)
    x[:, HEAD_ROT6D_SLICE] = matrix_to_rot6d(frame.apply_rotations(head_rotations))
    return normalizer.normalize(x)


class WindowCodec(Protocol):
    """How a representation turns a window of head track into model input and model output into a body."""

    cond_dims: int

    def frame(self, p0: Array, R0: Array) -> object: ...

    def cond(self, p: Array, R: Array, frame) -> Array: ...

    def encode(self, joints: Array, rotations: Array, p: Array, frame) -> Array: ...

    def decode(self, x: Array, p: Array, R: Array, frame) -> tuple[Array, Array]: ...


class OfficialCodec:
    """The release's windows: first-head-pose canonical frame, min-max positions, 9 head condition dims."""

    cond_dims = POSE_DIMS

    def __init__(self, normalizer: MinMaxNormalizer) -> None:
        self.normalizer = normalizer

    def frame(self, p0: Array, R0: Array) -> CanonicalFrame:
        return canonical_frame(p0, R0)

    def cond(self, p: Array, R: Array, frame: CanonicalFrame) -> Array:
        return head_condition(p, R, frame, self.normalizer)

    def encode(self, joints: Array, rotations: Array, p: Array, frame: CanonicalFrame) -> Array:
        cj, cr = frame.apply(joints, rotations)
        return self.normalizer.normalize(to_pose_vector(cj, cr))

    def decode(self, x: Array, p: Array, R: Array, frame: CanonicalFrame) -> tuple[Array, Array]:
        wj, wr = from_pose_vector(self.normalizer.denormalize(x))
        return frame.invert(wj, wr)


class HeadRelativeCodec:
    """:mod:`egoego_lib.body.head_relative`: the body relative to the head, z-scored; the head is exact."""

    cond_dims = COND_DIMS

    def __init__(self, normalizer: ZScoreNormalizer) -> None:
        self.normalizer = normalizer

    def frame(self, p0: Array, R0: Array) -> HeadWindowFrame:
        return HeadWindowFrame.of(p0, R0)

    def cond(self, p: Array, R: Array, frame: HeadWindowFrame) -> Array:
        return self.normalizer.normalize_cond(head_relative_condition(p, R, frame))

    def encode(self, joints: Array, rotations: Array, p: Array, frame: HeadWindowFrame) -> Array:
        x = np.stack([encode_body(j, r, p, frame) for j, r in zip(joints, rotations, strict=True)])
        return self.normalizer.normalize(x)

    def decode(self, x: Array, p: Array, R: Array, frame: HeadWindowFrame) -> tuple[Array, Array]:
        return decode_body(self.normalizer.denormalize(x), p, R, frame)


def window_codec(run: LoadedRun) -> OfficialCodec | HeadRelativeCodec:
    """The codec of a stage-2 run's representation."""
    n = run.normalizer
    if isinstance(n, ZScoreNormalizer):
        return HeadRelativeCodec(n)
    if isinstance(n, MinMaxNormalizer):
        return OfficialCodec(n)
    raise ValueError(f"{run.path}: not a stage-2 run (no normalizer in its checkpoint)")


class Stage2Predictor:
    """A trained stage-2 model (diffusion or baseline) turned into a head -> body function."""

    def __init__(self, run: LoadedRun, options: Stage2Options | None = None) -> None:
        self.run = run
        self.options = o = options or Stage2Options()
        cuda = o.device == "cuda" or (o.device == "auto" and torch.cuda.is_available())
        self.device = torch.device("cuda" if cuda else "cpu")
        run.model.to(self.device)
        self.codec = window_codec(run)
        if o.contact_guidance.enabled and o.contact_guidance.mode == "after" and self.joints_mode == "fk":
            raise ValueError(
                "contact guidance mode 'after' moves joint positions, which joints='fk' recomputes from "
                "the rotations: use joints='predicted' (or the sampler mode)"
            )

    @classmethod
    def from_run(cls, run_dir: str | Path, options: Stage2Options | None = None, use_ema: bool = True):
        return cls(load_run(run_dir, use_ema=use_ema), options)

    @property
    def method(self) -> str:
        return self.run.config.kind

    @property
    def representation(self) -> str:
        return str(getattr(self.run.config.data, "representation", "official"))

    @property
    def stochastic(self) -> bool:
        return bool(getattr(self.run.model, "stochastic", False))

    @property
    def normalizer(self):
        return self.run.normalizer

    @property
    def joints_mode(self) -> Literal["fk", "predicted"]:
        """How joint positions are decoded (``Stage2Options.joints``; ``auto``: FK for ``official`` as the
        release, the predicted positions for ``head_relative``)."""
        j = self.options.joints
        if j == "auto":
            return "fk" if self.representation == "official" else "predicted"
        return j

    def _model_predict(
        self, cond: torch.Tensor, valid: torch.Tensor, prefix, generator, guide: Guide | None = None
    ) -> torch.Tensor:
        model = self.run.model
        if isinstance(model, HeadDiffusion):
            return model.predict(cond, valid, prefix, generator, sampler=self.options.sampler, guide=guide)
        return model.predict(cond, valid, prefix, generator)  # type: ignore[operator]

    def predict(
        self,
        head_positions: Float[Array, "T 3"],
        head_rotations: Float[Array, "T 3 3"],
        num_samples: int = 1,
        seed: int = 0,
        first_pose: tuple[Array, Array] | None = None,
        progress: bool = False,
    ) -> BodySamples:
        """``num_samples`` body motions following the head (a deterministic model repeats its one answer).

        ``first_pose``: a known first body pose ``(joints (22, 3), rotations (22, 3, 3))`` written into the
        first window as its one-frame prefix (Kinpoly's evaluation starts from the ground-truth pose).
        ``progress``: a bar over the sliding windows (long videos)."""
        p = np.asarray(head_positions, dtype=np.float64)
        R = np.asarray(head_rotations, dtype=np.float64)
        validate_head_track(p, R)
        validate_rotations(R)
        R = orthonormalize(R)
        if num_samples < 1:
            raise ValueError(f"num_samples must be >= 1, got {num_samples}")
        T = len(p)
        o = self.options
        codec = self.codec
        n_draw = num_samples if self.stochastic else 1
        gen = torch.Generator().manual_seed(seed)
        joints = np.zeros((n_draw, T, NUM_JOINTS, 3))
        rots = np.zeros((n_draw, T, NUM_JOINTS, 3, 3))
        if first_pose is not None:
            joints[:, 0], rots[:, 0] = first_pose
        covered = 0  # frames [0, covered) are decided
        starts = window_starts(T, o.window, o.overlap + o.blend)
        bar = tqdm(
            total=len(starts),
            desc="diffusion windows",
            unit="window",
            leave=False,
            disable=not progress or len(starts) < 3,
        )
        for k, s in enumerate(starts):
            e = min(s + o.window, T)
            frame = codec.frame(p[s], R[s])
            cond = np.zeros((o.window, codec.cond_dims))
            cond[: e - s] = codec.cond(p[s:e], R[s:e], frame)
            valid = np.zeros(o.window, dtype=bool)
            valid[: e - s] = True
            prefix = None
            K = (1 if first_pose is not None else 0) if k == 0 else min(o.overlap, e - s)
            if K:
                enc = codec.encode(joints[:, s : s + K], rots[:, s : s + K], p[s : s + K], frame)
                prefix = torch.from_numpy(np.asarray(enc)).float()
            x = self._model_predict(
                torch.from_numpy(cond).float().expand(n_draw, -1, -1).contiguous().to(self.device),
                torch.from_numpy(valid).expand(n_draw, -1).contiguous().to(self.device),
                None if prefix is None else prefix.to(self.device),
                gen,
                self.window_guide(p[s:e], frame),
            )
            wj, wr = codec.decode(x[:, : e - s].double().cpu().numpy(), p[s:e], R[s:e], frame)
            B = max(0, min(o.blend, covered - s - K))
            if B:  # cross-fade the shared frames from the previous window's result to this window's
                w = (np.arange(1, B + 1) / (B + 1))[None, :, None, None]
                old_j, old_r = joints[:, s + K : s + K + B], rots[:, s + K : s + K + B]
                wj[:, K : K + B] = (1 - w) * old_j + w * wj[:, K : K + B]
                wr[:, K : K + B] = orthonormalize(
                    (1 - w[..., None]) * old_r + w[..., None] * wr[:, K : K + B]
                )
            if self.joints_mode == "fk":
                if self.representation == "official":
                    wj = joints_from_global(wr, wj[..., 0, :])
                else:  # FK hung from the given head: bones canonical, the head exact
                    rel = joints_from_global(wr, np.zeros_like(wj[..., 0, :]))
                    wj = rel + (p[s:e] - rel[..., HEAD, :])[..., None, :]
            joints[:, s + K : e], rots[:, s + K : e] = wj[:, K:], wr[:, K:]
            covered = e
            bar.update(1)
        bar.close()
        g = o.contact_guidance
        if g.enabled and g.mode == "after":
            joints = settle_body(joints, g)
        if self.foot_locked:
            for i in range(n_draw):
                joints[i], rots[i], _ = foot_lock(joints[i], rots[i], fk=self.joints_mode == "fk")
        if n_draw < num_samples:
            joints = np.repeat(joints, num_samples, axis=0)
            rots = np.repeat(rots, num_samples, axis=0)
        return BodySamples(joints=joints, rotations=rots, method=self.method)

    @property
    def guided(self) -> bool:
        """Whether the sampler is guided: contact guidance in mode ``sampler`` on a head-relative diffusion
        model (the release's representation does not hang the body from the given head)."""
        g = self.options.contact_guidance
        return (
            g.enabled
            and g.mode == "sampler"
            and isinstance(self.run.model, HeadDiffusion)
            and isinstance(self.codec, HeadRelativeCodec)
        )

    def window_guide(self, p: Array, frame) -> Guide | None:
        """The contact guide of one window (head positions ``p``, the codec's frame), or None."""
        if not self.guided:
            return None
        model = self.run.model
        assert isinstance(model, HeadDiffusion) and isinstance(self.codec, HeadRelativeCodec)
        return contact_guide(self.options.contact_guidance, self.codec.normalizer, p, frame, model.timesteps)

    @property
    def foot_locked(self) -> bool:
        f = self.options.foot_lock
        return f == "on" or (f == "auto" and self.representation != "official")


MAX_HEAD_JUMP_M = 2.0
"""A head moving farther than this between two frames (60 m/s at 30 fps) is not a head track."""


def validate_head_track(p: Array, R: Array) -> None:
    """Shapes, at least 2 frames, finite values, rotation matrices and no jumps of more than
    :data:`MAX_HEAD_JUMP_M`; the error names the first bad frame."""
    T = len(p)
    if p.ndim != 2 or p.shape[1:] != (3,) or R.shape != (T, 3, 3):
        raise ValueError(
            f"head track must be (T, 3) positions and (T, 3, 3) rotations; got {p.shape}, {R.shape}"
        )
    if T < 2:
        raise ValueError(f"head track has {T} frame(s); stage 2 needs at least 2")
    bad = ~(np.isfinite(p).all(-1) & np.isfinite(R).all((-1, -2)))
    if bad.any():
        raise ValueError(f"head track contains NaN or Inf at frame {int(np.argmax(bad))}")
    jump = np.linalg.norm(np.diff(p, axis=0), axis=-1)
    if (jump > MAX_HEAD_JUMP_M).any():
        i = int(np.argmax(jump > MAX_HEAD_JUMP_M))
        raise ValueError(
            f"head track jumps {jump[i]:.2f} m between frames {i} and {i + 1} (more than {MAX_HEAD_JUMP_M} m): "
            "not one continuous head trajectory at 30 fps"
        )


def validate_rotations(R: Array, where: str = "head track") -> None:
    """Rotation matrices (orthonormal within 1e-3, determinant +1); the error names the first bad frame."""
    err = np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(3)).max((-1, -2))
    det = np.linalg.det(R)
    bad = (err > 1e-3) | (det < 0)
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(
            f"{where}: frame {i} is not a rotation matrix (|RᵀR - I| = {err[i]:.3g}, det = {det[i]:.3g})"
        )


def body_from_head(
    run: str | Path | LoadedRun,
    head_positions: Float[Array, "T 3"],
    head_rotations: Float[Array, "T 3 3"],
    num_samples: int = 1,
    seed: int = 0,
    options: Stage2Options | None = None,
) -> BodySamples:
    """Full-body samples for a head trajectory with the model of a run folder (see module docstring)."""
    loaded = run if isinstance(run, LoadedRun) else load_run(run)
    return Stage2Predictor(loaded, options).predict(head_positions, head_rotations, num_samples, seed)


def load_head_track(path: str | Path) -> tuple[Float[Array, "T 3"], Float[Array, "T 3 3"]]:
    """Head positions and rotations from a Trajectory npz (``t``, ``p``, ``q_wxyz``, ``frame``,
    ``scale_known``; DESIGN.md). The poses must be the head's in the z-up world at 30 fps."""
    path = Path(path)
    with np.load(path, allow_pickle=False) as d:
        missing = [k for k in ("t", "p", "q_wxyz") if k not in d.files]
        if missing:
            raise ValueError(
                f"{path}: not a Trajectory npz, missing {missing} (need t, p, q_wxyz, frame, scale_known)"
            )
        t, p, q = d["t"].astype(np.float64), d["p"].astype(np.float64), d["q_wxyz"].astype(np.float64)
        frame = str(d["frame"]) if "frame" in d.files else "world"
        scale_known = bool(d["scale_known"]) if "scale_known" in d.files else True
    if p.ndim != 2 or p.shape[1] != 3 or q.shape != (len(p), 4) or t.shape != (len(p),):
        raise ValueError(
            f"{path}: t (T,), p (T, 3), q_wxyz (T, 4) expected, got {t.shape}, {p.shape}, {q.shape}"
        )
    if frame not in ("world", "T_world_head"):
        raise ValueError(
            f"{path}: frame is {frame!r}; stage 2 needs the head pose in the z-up world ('world')"
        )
    if not scale_known:
        raise ValueError(f"{path}: scale_known is False; stage 2 needs metric head positions")
    if len(t) > 1:
        dt = np.diff(t)
        if np.abs(dt - 1.0 / FPS).max() > 0.25 / FPS:
            raise ValueError(
                f"{path}: frames are not at {FPS} fps (median dt {np.median(dt):.4f} s); resample first"
            )
    return p, quat_to_matrix(q)


def save_head_track(
    path: str | Path, head_positions: Float[Array, "T 3"], head_rotations: Float[Array, "T 3 3"]
) -> Path:
    """Write a head track as a Trajectory npz in the world frame at 30 fps (what :func:`load_head_track` reads)."""
    from egoego_lib.geometry.rotations import matrix_to_quat

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    p = np.asarray(head_positions, dtype=np.float64)
    np.savez(
        path,
        t=np.arange(len(p)) / FPS,
        p=p,
        q_wxyz=matrix_to_quat(np.asarray(head_rotations, dtype=np.float64)),
        frame=np.str_("world"),
        scale_known=np.bool_(True),
    )
    return path


def body_from_head_track(
    run: str | Path | LoadedRun, track: str | Path, num_samples: int = 1, seed: int = 0, options=None
) -> BodySamples:
    """:func:`body_from_head` on a head Trajectory npz (the head-only entry point)."""
    p, R = load_head_track(track)
    return body_from_head(run, p, R, num_samples, seed, options)


def head_of(clip: MotionClip) -> tuple[Float[Array, "T 3"], Float[Array, "T 3 3"]]:
    """The ground-truth head track of a clip (joint 15)."""
    return clip.joints[:, HEAD].astype(np.float64), clip.rotations[:, HEAD].astype(np.float64)
