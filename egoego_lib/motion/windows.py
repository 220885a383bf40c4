"""Stage-2 training windows: 120-frame pieces of native clips, as 198-d pose vectors: canonicalized by their
own frame-0 head pose exactly as the official release (``reference/EGOEGO_OFFICIAL.md`` section 2), or
relative to the head at every frame with a separate 15-d head condition (``head_relative``,
:mod:`egoego_lib.body.head_relative`). Augmentations: :func:`mirrored`, :func:`resampled` (speed),
:func:`yawed`.

Windows start every ``stride`` frames (60 = window // 2, official) and span ``[s, s + window)``; a window
that runs past the end of its clip is kept if it has at least ``min_frames`` (30) frames, zero-padded to
``window`` frames and marked by ``valid`` so losses can ignore the padding. Clips shorter than
``min_frames`` contribute nothing. Normalization is not applied here: fit a
:class:`~egoego_lib.body.MinMaxNormalizer` on the valid frames (:meth:`WindowSet.valid_frames`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
from jaxtyping import Bool, Float, Int

from egoego_lib.body.head_relative import COND_DIMS, HeadWindowFrame, encode_body, head_condition
from egoego_lib.body.kinematics import joints_from_global
from egoego_lib.body.representation import canonicalize, to_pose_vector
from egoego_lib.conventions import HEAD, JOINT_NAMES, MIN_WINDOW, POSE_DIMS, WINDOW, WINDOW_STRIDE
from egoego_lib.motion.clip import MotionClip

Array = np.ndarray
Representation = Literal["official", "head_relative"]
"""``official``: the release's 198-d windows canonicalized by their first head pose, min-max normalized,
the condition being the 9 head dims; ``head_relative``: :mod:`egoego_lib.body.head_relative` (the body
relative to the head at each frame, a separate 15-d head condition)."""


@dataclass(frozen=True)
class WindowConfig:
    """How clips are cut into training windows."""

    window: int = WINDOW
    """Frames per window (official 120)."""
    stride: int = WINDOW_STRIDE
    """Frames between window starts (official 60 = window // 2; smaller = more, overlapping windows)."""
    min_frames: int = MIN_WINDOW
    """A tail window is kept only if it has at least this many real frames (official 30)."""

    def __post_init__(self) -> None:
        if not (1 <= self.min_frames <= self.window and self.stride >= 1):
            raise ValueError(f"bad WindowConfig {self}: need 1 <= min_frames <= window and stride >= 1")


def _mirror_index() -> list[int]:
    """For each joint, its left/right counterpart (itself on the spine)."""
    swap = {"left_": "right_", "right_": "left_"}
    out = []
    for name in JOINT_NAMES:
        side = next((k for k in swap if name.startswith(k)), None)
        out.append(JOINT_NAMES.index(swap[side] + name[len(side) :]) if side else JOINT_NAMES.index(name))
    return out


MIRROR_INDEX: tuple[int, ...] = tuple(_mirror_index())
"""Joint j of a mirrored body is the mirror image of joint ``MIRROR_INDEX[j]``."""
_FLIP_X = np.diag([-1.0, 1.0, 1.0])


def mirrored(clip: MotionClip) -> MotionClip:
    """The clip reflected in the world's x = 0 plane with left and right swapped (a data augmentation, not
    in the release). Positions ``p' = M p``, rotations ``R' = M R M`` (M flips x in the world and in the
    rest frame, where +x is the body's left), so every rotation stays proper; joints are then recomputed by
    FK from the mirrored pelvis, so the clip stays exactly on the canonical body (whose own left/right
    asymmetry moves the other joints by up to ~1.5 cm from the exact mirror image)."""
    idx = list(MIRROR_INDEX)
    rotations = _FLIP_X @ clip.rotations.astype(np.float64)[:, idx] @ _FLIP_X
    joints = joints_from_global(rotations, clip.joints.astype(np.float64)[:, 0] @ _FLIP_X)
    return replace(
        clip, joints=joints, rotations=rotations, name=f"{clip.name} (mirrored)", virtual=clip.virtual[idx]
    )


def resampled(clip: MotionClip, speed: float) -> MotionClip:
    """The clip played ``speed`` times as fast (positions linearly, rotations by slerp, at the clip's fps):
    a speed augmentation (not in the release)."""
    from egoego_lib.motion.resample import resample_motion

    if not speed > 0:
        raise ValueError(f"speed must be positive, got {speed}")
    rot, root = clip.rotations.astype(np.float64), clip.joints.astype(np.float64)[:, 0]
    joints, rotations = resample_motion(rot, root, clip.fps * speed, clip.fps)
    return replace(clip, joints=joints, rotations=rotations, name=f"{clip.name} (x{speed:g})")


def yawed(clip: MotionClip, yaw: float) -> MotionClip:
    """The clip turned by ``yaw`` radians about the vertical through its first pelvis position (an
    augmentation; both representations are invariant to it by construction, see the property tests)."""
    from egoego_lib.geometry.gravity import yaw_rotation

    R = yaw_rotation(yaw)
    j = clip.joints.astype(np.float64)
    pivot = j[0, 0] * np.array([1.0, 1.0, 0.0])
    return replace(
        clip,
        joints=(j - pivot) @ R.T + pivot,
        rotations=np.einsum("ij,tkjl->tkil", R, clip.rotations.astype(np.float64)),
    )


def window_spans(num_frames: int, config: WindowConfig = WindowConfig()) -> list[tuple[int, int]]:
    """``(start, stop)`` of every window of a clip, ``stop - start`` real frames (<= window)."""
    spans = []
    for start in range(0, num_frames, config.stride):
        stop = min(start + config.window, num_frames)
        if stop - start >= config.min_frames:
            spans.append((start, stop))
        if stop == num_frames:
            break
    return spans


@dataclass(frozen=True, eq=False)
class WindowSet:
    """Canonicalized windows of a list of clips, as pose vectors."""

    x: Float[Array, "N W 198"]
    """Canonicalized, un-normalized pose vectors; zero on padded frames."""
    valid: Bool[Array, "N W"]
    """True on real frames, False on padding."""
    clip: Int[Array, " N"]
    """Index into :attr:`names` of the clip each window came from."""
    start: Int[Array, " N"]
    """First frame of each window in its clip."""
    names: tuple[str, ...]
    """Clip names, in the order the clips were given."""
    cond: Float[Array, "N W 15"] | None = None
    """``head_relative`` windows: the separate head condition (zero on padding); None for ``official``
    windows, whose condition is their own 9 head dims."""

    def __post_init__(self) -> None:
        n = len(self.x)
        assert self.x.ndim == 3 and self.x.shape[2] == POSE_DIMS, self.x.shape
        assert self.valid.shape == self.x.shape[:2] and self.clip.shape == (n,) and self.start.shape == (n,)
        assert self.cond is None or self.cond.shape == (*self.x.shape[:2], COND_DIMS)

    @property
    def representation(self) -> Representation:
        return "official" if self.cond is None else "head_relative"

    def __len__(self) -> int:
        return len(self.x)

    @property
    def window(self) -> int:
        return int(self.x.shape[1])

    @property
    def num_frames(self) -> int:
        """Real (unpadded) frames over all windows (overlapping frames counted once per window)."""
        return int(self.valid.sum())

    def valid_frames(self) -> Float[Array, "F 198"]:
        """Every real frame of every window, for fitting the normalizer (official: training windows)."""
        return self.x[self.valid]


def clip_windows(
    clip: MotionClip, config: WindowConfig = WindowConfig(), representation: Representation = "official"
) -> tuple[Array, Array, list[int], Array | None]:
    """``(x (n, W, 198), valid (n, W), starts, cond (n, W, 15) or None)`` of one clip; ``n`` may be 0."""
    spans = window_spans(clip.num_frames, config)
    x = np.zeros((len(spans), config.window, POSE_DIMS), dtype=np.float32)
    valid = np.zeros((len(spans), config.window), dtype=bool)
    cond = (
        np.zeros((len(spans), config.window, COND_DIMS), dtype=np.float32)
        if representation != "official"
        else None
    )
    joints = clip.joints.astype(np.float64)
    rotations = clip.rotations.astype(np.float64)
    for i, (start, stop) in enumerate(spans):
        j, r = joints[start:stop], rotations[start:stop]
        if cond is None:
            cj, cr, _frame = canonicalize(j, r)
            x[i, : stop - start] = to_pose_vector(cj, cr)
        else:
            frame = HeadWindowFrame.of(j[0, HEAD], r[0, HEAD])
            x[i, : stop - start] = encode_body(j, r, j[:, HEAD], frame)
            cond[i, : stop - start] = head_condition(j[:, HEAD], r[:, HEAD], frame, clip.fps)
        valid[i, : stop - start] = True
    return x, valid, [s for s, _ in spans], cond


def make_windows(
    clips: Sequence[MotionClip],
    config: WindowConfig = WindowConfig(),
    representation: Representation = "official",
) -> WindowSet:
    """Windows of every clip, in clip order. Raises if no clip is long enough for one window."""
    xs, valids, clip_ids, starts, conds = [], [], [], [], []
    for k, clip in enumerate(clips):
        x, valid, s, c = clip_windows(clip, config, representation)
        xs.append(x)
        valids.append(valid)
        conds.append(c)
        clip_ids += [k] * len(s)
        starts += s
    if not clip_ids:
        raise ValueError(
            f"no windows: all {len(clips)} clip(s) are shorter than min_frames={config.min_frames} frames"
        )
    return WindowSet(
        x=np.concatenate(xs),
        valid=np.concatenate(valids),
        clip=np.asarray(clip_ids, dtype=np.int64),
        start=np.asarray(starts, dtype=np.int64),
        names=tuple(c.name for c in clips),
        cond=None if representation == "official" else np.concatenate(conds),
    )
