"""Stage 1: a metric, gravity-aligned head trajectory from an egocentric video (paper Sec. 3.1, Tables 2
and 4; ``reference/EGOEGO_OFFICIAL.md`` sections 6 and 11).

Evidence (:func:`gather_evidence`): monocular SLAM's camera track (one gauge: the largest segment),
HeadNet's per-pair head angular velocity and camera step length from optical-flow features, GravityNet's
up vector from the SLAM poses, HeadNet's scale ``s = mean(predicted step) / mean(|SLAM increment|)``
(metres per SLAM unit, one per sequence, official). Head poses in the SLAM frame:
``T_slam_head = T_slam_cam @ inv(T_head_cam)`` with the eye offset in metres (so in SLAM units it is
divided by ``s``).

The hybrid track (:func:`hybrid_tracks`), Table 4's rows:

* ``slam``: the SLAM head track, SLAM units taken as metres;
* ``slam+S``: rescaled by HeadNet's scale;
* ``slam+S+G``: rescaled, and gravity from GravityNet;
* ``full``: ``slam+S+G``'s translation, HeadNet's rotations (integrated angular velocity).

Beyond the paper, never in place of its rows (:data:`FUSED_ROW`, issue 19 item 4): ``fused`` has
``full``'s translation and a rotation integrated from the start of SLAM's rows (``official``: the
ground-truth head rotation at SLAM's first frame, as ``load_slam_res_and_align_first``; ``gt_free``: the
same start as ``full``), frame pair by frame pair, from SLAM's relative head rotation where SLAM's
tracking is consistent (both frames in its main segment and its rotation step within
:data:`FUSION_TOLERANCE_DEG` of HeadNet's), across SLAM's outlier frames from SLAM's poses on either side
when HeadNet or SLAM's neighbouring steps agree with them, and from HeadNet's angular velocity elsewhere
(a jump of SLAM's map, lost frames; :func:`fused_angular_velocity`). Inside one consistent stretch the
product of SLAM's steps is SLAM's own rotation, so ``fused`` equals SLAM there.

Two protocols (every table says which):

* ``official`` (what the release does at test time, section 11 of the reference): the ``slam`` and
  ``slam+S`` tracks are rotated and translated onto the ground-truth first head pose (official
  ``load_slam_res_and_align_first``); for ``slam+S+G`` / ``full`` the GravityNet-aligned translation is
  yaw-aligned to the ground-truth track (Umeyama on x-y, rotation kept, official ``align_xy_plane_traj``;
  when the ground-truth path has under 5 cm of horizontal spread the yaw of the first head pose is used
  instead, since the fit is then undetermined) and started at the ground-truth first head position;
  ``full`` integrates HeadNet from the ground-truth first head rotation. Rotations of the first three rows
  are SLAM's (first-frame aligned), as the paper's equal O_head in Table 4's first three rows.
* ``gt_free`` (no ground truth at all; what ``egoego head`` and user videos get): the world is built from
  an up estimate in the SLAM frame: the *level-first-frame prior* (the first camera looks horizontally,
  no roll) for ``slam`` and ``slam+S``, GravityNet for ``slam+S+G`` and ``full``. Heading convention: the
  first head pose faces world -y (as the canonical rest pose, :mod:`egoego_lib.conventions`); frame 0
  sits at x = y = 0 and at the **height prior** (HeadNet's ``height_prior``: the median first-frame head
  height of its training sequences). ``full`` integrates HeadNet from the gravity-aligned SLAM first
  head rotation.

Metrics zero each track's frame-0 x, y (official) but are still yaw-sensitive, so ``gt_free`` tracks are
also reported **after yaw alignment** (:func:`yaw_aligned`: the constant heading offset that best matches
the ground-truth head orientations, applied about frame 0), clearly labelled: what a ground-truth
heading would buy, not a GT-free number.

Frames without a SLAM pose in the main segment: the evaluation uses the frames SLAM covers; the track a
user gets (:func:`estimate_head`) fills them by dead reckoning (HeadNet's steps along the head's heading)
and says so in a warning.
"""

from __future__ import annotations

import itertools
import sys
import warnings
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import tyro
from jaxtyping import Float

from egoego_lib.atomic import dumps_strict, write_json_atomic
from egoego_lib.conventions import FPS, R_WORLD_REST
from egoego_lib.errors import check_writable_file
from egoego_lib.geometry.gravity import gravity_alignment, yaw_rotation
from egoego_lib.geometry.rotations import (
    axis_angle_to_matrix,
    matrix_to_axis_angle,
    orthonormalize,
    relative_angle,
)
from egoego_lib.geometry.transforms import invert_transform, make_transform
from egoego_lib.models import GravityNet, HeadNet, flow_features, integrate_numpy
from egoego_lib.models.gravitynet import GravityMode
from egoego_lib.render.camera import T_HEAD_CAM
from egoego_lib.slam.base import SlamError, SlamInputError, SlamQualityWarning, SlamResult
from egoego_lib.slam.colmap import ColmapBackend, ColmapConfig
from egoego_lib.slam.command import run_slam
from egoego_lib.slam.inputs import SlamInput, check_frames, load_input
from egoego_lib.slam.intrinsics import IntrinsicsError
from egoego_lib.slam.trajectory import Trajectory
from egoego_lib.train.checkpoint import CheckpointError, LoadedRun, load_run

Array = np.ndarray
Protocol = Literal["official", "gt_free"]
ROWS: tuple[str, ...] = ("slam", "slam+S", "slam+S+G", "full")
"""Table 4's rows, in order."""
ROW_NAMES: dict[str, str] = {
    "slam": "SLAM",
    "slam+S": "SLAM+S",
    "slam+S+G": "SLAM+S+G",
    "full": "Full model",
    "fused": "Fused rotation (SLAM where consistent, else HeadNet; not in the paper)",
}
FUSED_ROW = "fused"
"""The row beyond the paper (module docstring); :func:`hybrid_tracks` returns it beside :data:`ROWS`."""
FUSION_TOLERANCE_DEG = 5.0
"""Largest angle (degrees per frame pair) between SLAM's and HeadNet's rotation steps for which the fused
rotation takes SLAM's: 150 deg/s, five times HeadNet's mean angular-velocity error on ARES-tiny (about
30 deg/s), well below a relocalization jump. Chosen on validation sequences, not on the test split: the 8
ARES-tiny sequences that show test motions in training rooms, which HeadNet never trains on (official
O_head of the fused row with tolerances 3 / 5 / 8 / 12 degrees: 0.147 / 0.122 / 0.134 / 0.128; SLAM's
0.128). Below 5 degrees single HeadNet errors in fast motion replace SLAM's good steps."""
HEAD_FORWARD = np.array([0.0, 0.0, 1.0])
"""The head's forward axis in its rest frame (SMPL: +z)."""
FACING = np.array([0.0, -1.0, 0.0])
"""GT-free heading convention: the first head pose faces world -y (the canonical rest pose)."""


class Stage1Warning(SlamQualityWarning):
    """The head track is degraded (SLAM failed or lost frames, unreadable frames...); says what."""


# --- evidence ----------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Stage1Evidence:
    """Everything the hybrid needs from one video: SLAM, HeadNet and GravityNet outputs."""

    T_slam_cam: Float[Array, "T 4 4"]
    """Camera poses of the main SLAM segment (NaN elsewhere; all NaN if SLAM failed)."""
    T_head_cam: Float[Array, "4 4"]
    """Camera -> head extrinsic (translation in metres)."""
    omega: Float[Array, "N 3"]
    """HeadNet: local head angular velocity per frame pair, rad/s (N = T - 1)."""
    step: Float[Array, " N"]
    """HeadNet: camera step length per frame pair, metres."""
    up_slam: Float[Array, "3"] | None
    """GravityNet: the world up in the SLAM frame (None without SLAM)."""
    height_prior: float
    """GT-free initial head height, metres."""
    fps: float = FPS
    warnings: tuple[str, ...] = ()

    @property
    def num_frames(self) -> int:
        return len(self.T_slam_cam)

    @property
    def valid(self) -> Array:
        """(T,) frames with a SLAM pose."""
        return np.isfinite(self.T_slam_cam).all(axis=(1, 2))

    @property
    def R_slam_head(self) -> Float[Array, "T 3 3"]:
        return self.T_slam_cam[:, :3, :3] @ self.T_head_cam[:3, :3].T

    @property
    def scale(self) -> float:
        """HeadNet scale: metres per SLAM unit, ``mean(step) / mean(|SLAM camera increment|)`` over the
        frame pairs inside the SLAM segment (NaN without SLAM)."""
        ok = self.valid
        pairs = ok[:-1] & ok[1:]
        if not pairs.any():
            return float("nan")
        inc = np.linalg.norm(np.diff(self.T_slam_cam[:, :3, 3], axis=0), axis=1)[pairs]
        return float(np.mean(self.step[pairs]) / max(float(np.mean(inc)), 1e-12))

    def head_slam(self, metres_per_unit: float) -> Float[Array, "T 4 4"]:
        """``T_slam_head`` with positions multiplied by ``metres_per_unit`` (1: SLAM units as metres)."""
        T = self.T_slam_cam.copy()
        T[:, :3, 3] *= float(metres_per_unit)
        return T @ invert_transform(self.T_head_cam)


@dataclass(frozen=True, eq=False)
class HeadTrack:
    """A head trajectory in the z-up world (metres, 30 fps): positions and rotations per frame."""

    p: Float[Array, "T 3"]
    R: Float[Array, "T 3 3"]
    """``R_world_head``."""
    frames: Array
    """(T,) indices (into the video) of these poses."""

    def trajectory(self, fps: float = FPS) -> Trajectory:
        """DESIGN.md's trajectory (frame ``world``, scale known), readable by ``load_head_track``."""
        return Trajectory.from_matrices(
            make_transform(orthonormalize(self.R), self.p),
            frame="world",
            scale_known=True,
            t=self.frames / fps,
        )


def level_prior_up(T_slam_cam: Float[Array, "T 4 4"]) -> Float[Array, "3"]:
    """The GT-free "first frame level" gravity prior: the first camera's up (-y, OpenCV) is the world up."""
    ok = np.isfinite(T_slam_cam).all(axis=(1, 2))
    if not ok.any():
        raise ValueError("no camera pose to take the level prior from")
    return -T_slam_cam[np.flatnonzero(ok)[0], :3, 1]


def facing_yaw(R_world_head: Float[Array, "3 3"], facing: Array = FACING) -> Float[Array, "3 3"]:
    """The rotation about z that turns the head's horizontal forward direction onto ``facing``
    (the head's up axis is used when it looks straight up or down)."""
    fwd = R_world_head @ HEAD_FORWARD
    if np.hypot(fwd[0], fwd[1]) < 1e-3:
        fwd = R_world_head @ np.array([0.0, 1.0, 0.0])
    yaw = np.arctan2(facing[1], facing[0]) - np.arctan2(fwd[1], fwd[0])
    return yaw_rotation(yaw)


def oracle_yaw(R_pred: Float[Array, "T 3 3"], R_gt: Float[Array, "T 3 3"]) -> float:
    """The constant heading offset psi minimising ``sum |Rz(psi) R_pred - R_gt|_F^2`` (uses ground truth)."""
    M = np.einsum("tij,tkj->ik", R_gt, R_pred)
    return float(np.arctan2(M[1, 0] - M[0, 1], M[0, 0] + M[1, 1]))


def xy_yaw(p_pred: Float[Array, "T 3"], p_gt: Float[Array, "T 3"]) -> float | None:
    """Official ``align_xy_plane_traj``: the rotation about z of the Umeyama fit of the x-y tracks (evo,
    z set to 1, scale on, rotation kept); None when the ground-truth path is too short to fix it."""
    a = p_pred[:, :2] - p_pred[:, :2].mean(0)
    b = p_gt[:, :2] - p_gt[:, :2].mean(0)
    if np.sqrt((b**2).sum(1).mean()) < 0.05 or np.sqrt((a**2).sum(1).mean()) < 1e-9:
        return None
    cross = float((a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]).sum())
    dot = float((a * b).sum())
    return float(np.arctan2(cross, dot))


def yaw_aligned(track: HeadTrack, R_gt: Float[Array, "T 3 3"]) -> HeadTrack:
    """``track`` turned about the vertical through its first position by :func:`oracle_yaw` (GT used)."""
    Rz = yaw_rotation(oracle_yaw(track.R, R_gt))
    p0 = track.p[0]
    return replace(track, p=(track.p - p0) @ Rz.T + p0, R=np.einsum("ij,tjk->tik", Rz, track.R))


def _integrate_from(R_start: Array, frame: int, omega: Array, fps: float) -> Array:
    """(T, 3, 3) rotations with ``R[frame] = R_start``: HeadNet's angular velocity integrated forwards
    after ``frame`` and backwards (inverse steps) before it."""
    T = len(omega) + 1
    out = np.empty((T, 3, 3))
    out[frame:] = integrate_numpy(R_start, omega[frame:], fps)
    if frame > 0:
        back = integrate_numpy(R_start, -omega[:frame][::-1], fps)  # R_{t} = R_{t+1} exp(-w_t dt)
        out[:frame] = back[1:][::-1]
    return out


def _gt_free_world(up: Array, R_slam_head0: Array) -> Array:
    """SLAM -> world rotation: the up estimate onto +z, then the first head pose facing :data:`FACING`."""
    R_g = gravity_alignment(up)
    return facing_yaw(R_g @ R_slam_head0) @ R_g


def fused_angular_velocity(
    ev: Stage1Evidence, tolerance_deg: float = FUSION_TOLERANCE_DEG
) -> tuple[Float[Array, "N 3"], Array]:
    """(local head angular velocity per frame pair, rad/s; (N,) bool: the pair's rotation is SLAM's).

    A pair is *consistent* when both frames have a SLAM pose and SLAM's relative head rotation
    ``R_t^T R_{t+1}`` is within ``tolerance_deg`` of HeadNet's step ``exp(omega_t dt)``; a frame is *good*
    when it has a SLAM pose and a consistent pair on either side. Consistent pairs take SLAM's step. A run
    of other pairs between two good frames ``a < b`` is a gap. If SLAM's rotation across it, ``R_a^T R_b``,
    agrees (within ``tolerance_deg``) with HeadNet's steps integrated over the gap, or with SLAM's
    consistent steps next to the gap continued at constant angular velocity across it (in fast turns
    HeadNet may be the one that is off), the gap is SLAM jitter: SLAM's poses at ``a`` and ``b`` stand and
    the pairs between take one constant angular velocity from one to the other, so SLAM's rotations stay
    drift-free. Otherwise (SLAM's map jumped, or it lost frames) the gap takes HeadNet's steps and the next
    stretch continues from where they end. Gaps before the first and after the last good frame take
    HeadNet's steps."""
    if not tolerance_deg > 0:
        raise ValueError(f"the fusion tolerance must be > 0 degrees, got {tolerance_deg}")
    N = ev.num_frames - 1
    pairs = ev.valid[:-1] & ev.valid[1:]
    omega = np.array(ev.omega, dtype=np.float64)
    use = np.zeros(N, dtype=bool)
    if not pairs.any():
        return omega, use
    R = orthonormalize(np.where(ev.valid[:, None, None], ev.R_slam_head, np.eye(3)))
    step_slam = np.einsum("tji,tjk->tik", R[:-1], R[1:])  # R_t^T R_{t+1}: the head-local step
    step_net = axis_angle_to_matrix(omega / ev.fps)
    ok = pairs & (np.degrees(relative_angle(step_slam, step_net)) <= tolerance_deg)
    omega[ok] = matrix_to_axis_angle(step_slam[ok]) * ev.fps
    use[ok] = True
    good = np.zeros(N + 1, dtype=bool)
    good[:-1] |= ok
    good[1:] |= ok
    good &= ev.valid
    frames = np.flatnonzero(good)
    for a, b in itertools.pairwise(frames):
        if b - a < 2 and ok[a]:
            continue  # a consistent pair
        across = R[a].T @ R[b]
        net = np.eye(3)
        for t in range(a, b):
            net = net @ step_net[t]
        # SLAM's own neighbouring steps, at constant angular velocity over the gap (head motion is smooth)
        side = [matrix_to_axis_angle(step_slam[t]) for t in (a - 1, b) if 0 <= t < N and ok[t]]
        smooth = axis_angle_to_matrix(np.mean(side, axis=0) * (b - a)) if side else None
        agrees = np.degrees(relative_angle(across, net)) <= tolerance_deg or (
            smooth is not None and np.degrees(relative_angle(across, smooth)) <= tolerance_deg
        )
        if agrees:
            omega[a:b] = matrix_to_axis_angle(across) * ev.fps / (b - a)
            use[a:b] = True
    assert omega.shape == (N, 3) and use.shape == (N,)
    return omega, use


def hybrid_tracks(
    ev: Stage1Evidence,
    protocol: Protocol,
    gt_T_world_head: Float[Array, "T 4 4"] | None = None,
    fusion_tolerance_deg: float = FUSION_TOLERANCE_DEG,
) -> dict[str, HeadTrack]:
    """Table 4's rows (:data:`ROWS`) and the :data:`FUSED_ROW` as head tracks on the SLAM-covered frames
    (module docstring).

    ``official`` needs ``gt_T_world_head`` (the ground-truth head poses, T x 4 x 4); ``gt_free`` ignores it.
    """
    omega_fused = fused_angular_velocity(ev, fusion_tolerance_deg)[0]
    frames = np.flatnonzero(ev.valid)
    if len(frames) < 2:
        raise SlamError("SLAM gave fewer than 2 poses: no hybrid track (see estimate_head's fallback)")
    f0 = int(frames[0])
    s = ev.scale
    R_head = ev.R_slam_head[frames]
    head1 = ev.head_slam(1.0)[frames]
    heads = ev.head_slam(s)[frames]
    up = ev.up_slam if ev.up_slam is not None else level_prior_up(ev.T_slam_cam)
    out: dict[str, HeadTrack] = {}
    if protocol == "official":
        if gt_T_world_head is None:
            raise ValueError("the official protocol needs the ground-truth head poses (a sequence folder)")
        gt = np.asarray(gt_T_world_head, dtype=np.float64)[frames]
        for row, T in (("slam", head1), ("slam+S", heads)):
            A = gt[0] @ invert_transform(T[0])  # official load_slam_res_and_align_first
            Tw = A @ T
            out[row] = HeadTrack(Tw[:, :3, 3], Tw[:, :3, :3], frames)
        R_slam_rows = out["slam"].R
        R_g = gravity_alignment(up)
        P = (heads[:, :3, 3] - heads[0, :3, 3]) @ R_g.T
        yaw = xy_yaw(P, gt[:, :3, 3])
        if yaw is None:  # no horizontal path to fit: heading of the first head pose instead
            Rz = facing_yaw(R_g @ R_head[0], gt[0, :3, :3] @ HEAD_FORWARD)
        else:
            Rz = yaw_rotation(yaw)
        P = P @ Rz.T + gt[0, :3, 3]
        out["slam+S+G"] = HeadTrack(P, R_slam_rows, frames)
        R0 = np.asarray(gt_T_world_head)[0, :3, :3]  # GT frame 0
        out["full"] = HeadTrack(P, _integrate_from(R0, 0, ev.omega, ev.fps)[frames], frames)
        # fused: anchored where SLAM's rows are, at SLAM's first frame (equal to SLAM's rotation there)
        out[FUSED_ROW] = HeadTrack(P, _integrate_from(gt[0, :3, :3], f0, omega_fused, ev.fps)[frames], frames)
        return out
    if protocol != "gt_free":
        raise ValueError(f"protocol must be 'official' or 'gt_free', got {protocol!r}")
    start = np.array([0.0, 0.0, ev.height_prior])
    for row, T, u in (
        ("slam", head1, level_prior_up(ev.T_slam_cam)),
        ("slam+S", heads, level_prior_up(ev.T_slam_cam)),
        ("slam+S+G", heads, up),
    ):
        W = _gt_free_world(u, R_head[0])
        P = (T[:, :3, 3] - T[0, :3, 3]) @ W.T + start
        out[row] = HeadTrack(P, np.einsum("ij,tjk->tik", W, R_head), frames)
    W = _gt_free_world(up, R_head[0])
    P = out["slam+S+G"].p
    out["full"] = HeadTrack(P, _integrate_from(W @ R_head[0], f0, ev.omega, ev.fps)[frames], frames)
    out[FUSED_ROW] = HeadTrack(P, _integrate_from(W @ R_head[0], f0, omega_fused, ev.fps)[frames], frames)
    return out


# --- models and evidence -----------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Stage1Models:
    """The two learned parts (EMA weights, eval mode)."""

    gravitynet: LoadedRun
    headnet: LoadedRun

    @classmethod
    def load(cls, gravitynet: str | Path | LoadedRun, headnet: str | Path | LoadedRun) -> Stage1Models:
        g = gravitynet if isinstance(gravitynet, LoadedRun) else load_run(gravitynet)
        h = headnet if isinstance(headnet, LoadedRun) else load_run(headnet)
        for run, kind in ((g, "gravitynet"), (h, "headnet")):
            if run.config.kind != kind:
                raise CheckpointError(f"{run.path}: a {run.config.kind} run, not a {kind} run")
        return cls(g, h)

    @property
    def gravity(self) -> GravityNet:
        return self.gravitynet.model  # type: ignore[return-value]

    @property
    def head(self) -> HeadNet:
        return self.headnet.model  # type: ignore[return-value]


@dataclass(frozen=True)
class Stage1Options:
    """How the evidence is gathered."""

    gravity_mode: GravityMode = "first"
    """GravityNet on the first 121 SLAM poses (official), averaged over windows, or over windows read forwards
    and backwards (``ensemble``; see :meth:`GravityNet.predict_up`)."""
    height_prior: float | None = None
    """GT-free initial head height, metres (None: the HeadNet run's median training first-frame height)."""


def gather_evidence(
    slam: SlamResult | None,
    features: Float[Array, "N D"],
    models: Stage1Models,
    T_head_cam: Float[Array, "4 4"] = T_HEAD_CAM,
    options: Stage1Options | None = None,
    notes: tuple[str, ...] = (),
) -> Stage1Evidence:
    """Run HeadNet on the flow features and GravityNet on the main SLAM segment (``slam`` None = SLAM
    failed: no SLAM pose, no gravity)."""
    o = options or Stage1Options()
    T = len(features) + 1
    omega, step = models.head.predict(features)
    msgs = list(notes)
    T_slam = np.full((T, 4, 4), np.nan)
    up = None
    if slam is not None:
        if slam.num_frames != T:
            raise ValueError(f"SLAM has {slam.num_frames} frames, the flow features {T}")
        main = slam.segment == slam.main_segment.index
        T_slam[main] = slam.T_slam_cam[main]
        if (~main).any():
            msgs.append(
                f"SLAM covers frames {int(np.flatnonzero(main)[0])}-{int(np.flatnonzero(main)[-1])} of {T} "
                f"in its main segment ({len(slam.segments)} segments): other frames are dead-reckoned"
            )
        Rh = T_slam[main, :3, :3] @ np.asarray(T_head_cam)[:3, :3].T
        up = models.gravity.predict_up(Rh, T_slam[main, :3, 3], mode=o.gravity_mode)
    height = o.height_prior if o.height_prior is not None else float(models.head.height_prior)
    return Stage1Evidence(
        T_slam, np.asarray(T_head_cam, np.float64), omega, step, up, height, FPS, tuple(msgs)
    )


def _dead_reckoned(ev: Stage1Evidence, track: HeadTrack | None) -> HeadTrack:
    """A full-length track: SLAM-covered frames from ``track``; the rest integrated from HeadNet (rotation)
    and its step lengths along the head's horizontal heading (translation)."""
    T = ev.num_frames
    if track is None:  # no SLAM at all: level start facing -y (the rest pose) at the height prior
        R = integrate_numpy(np.asarray(R_WORLD_REST), ev.omega, ev.fps)
        p = np.zeros((T, 3))
        p[0] = [0.0, 0.0, ev.height_prior]
        for t in range(T - 1):
            p[t + 1] = p[t] + ev.step[t] * _heading(R[t])
        return HeadTrack(p, R, np.arange(T))
    f = track.frames
    R = _integrate_from(track.R[0], int(f[0]), ev.omega, ev.fps)
    R[f] = track.R
    p = np.zeros((T, 3))
    p[f] = track.p
    for t in range(int(f[-1]), T - 1):  # forwards after the segment
        p[t + 1] = p[t] + ev.step[t] * _heading(R[t])
    for t in range(int(f[0]) - 1, -1, -1):  # backwards before it
        p[t] = p[t + 1] - ev.step[t] * _heading(R[t])
    return HeadTrack(p, R, np.arange(T))


def _heading(R: Array) -> Array:
    fwd = R @ HEAD_FORWARD
    fwd[2] = 0.0
    n = np.linalg.norm(fwd)
    return fwd / n if n > 1e-6 else np.zeros(3)


# --- from a video or a sequence folder -----------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class HeadEstimate:
    """What :func:`estimate_head` returns: the track, the evidence, the rows and what was degraded."""

    track: HeadTrack
    """Every frame of the video, protocol's full model (dead-reckoned where SLAM has no pose)."""
    evidence: Stage1Evidence
    rows: dict[str, HeadTrack]
    """Table 4's rows on the SLAM-covered frames (empty if SLAM failed)."""
    protocol: Protocol
    input: SlamInput
    warnings: tuple[str, ...] = ()
    gt_T_world_head: Array | None = None
    """Ground-truth head poses (sequence folders), else None."""
    slam: SlamResult | None = None
    """The SLAM result the track was built from (camera poses, sparse points), None if SLAM failed."""
    unreliable: str | None = None
    """Why the track is not to be trusted (SLAM failed and the video shows no motion: HeadNet alone then
    invents a walk); None for a usable track. Only set when ``estimate_head(strict=False)``."""
    slam_cached: bool = False
    """The SLAM result came from ``slam_cache_dir`` (a previous run), not from running SLAM."""

    @property
    def reliable(self) -> bool:
        return self.unreliable is None

    def summary(self) -> dict[str, Any]:
        ev = self.evidence
        up = ev.up_slam
        return {
            "reliable": self.reliable,
            "unreliable_because": self.unreliable,
            "source": str(self.input.source),
            "kind": self.input.kind,
            "frames": ev.num_frames,
            "protocol": self.protocol,
            "slam_frames": int(ev.valid.sum()),
            "scale_m_per_unit": ev.scale,
            "up_slam": None if up is None else [float(v) for v in up],
            "gravity_vs_level_prior_deg": None
            if up is None
            else float(np.degrees(np.arccos(np.clip(up @ level_prior_up(ev.T_slam_cam), -1, 1)))),
            "height_prior_m": ev.height_prior,
            "mean_step_m": float(np.mean(ev.step)),
            "warnings": list(self.warnings),
        }


def resample_to_fps(inp: SlamInput, fps: float = FPS) -> tuple[SlamInput, str | None]:
    """The input at ``fps`` by nearest frames (HeadNet and stage 2 work at 30 fps); a note if resampled."""
    if abs(inp.fps - fps) <= 0.01 * fps:
        return inp, None
    n = max(2, int(np.floor((inp.num_frames - 1) * fps / inp.fps)) + 1)
    idx = np.minimum(np.round(np.arange(n) * inp.fps / fps).astype(int), inp.num_frames - 1)
    gt = None if inp.T_world_cam is None else inp.T_world_cam[idx]
    note = f"video is {inp.fps:.2f} fps: resampled to {fps:g} fps by nearest frames ({inp.num_frames} -> {n})"
    return replace(inp, frames=inp.frames[idx], fps=float(fps), T_world_cam=gt), note


MIN_MOTION_FRAMES = 8
"""Fewer frames than this (0.27 s at 30 fps) show HeadNet no motion to speak of."""
MIN_MOTION_SIDE = 32
"""Images smaller than this (pixels, the shorter side) carry no usable optical flow."""
MIN_FRAME_CHANGE = 0.5
"""Median mean absolute change between consecutive frames (grey levels of 255, on frames averaged down to
at most 64 px, which averages sensor and compression noise away) below which the camera did not move."""


class NoMotionError(SlamInputError):
    """SLAM failed and the video shows no camera motion: a head track would be HeadNet's invention."""


def no_motion_reason(frames: Array) -> str | None:
    """Why the video shows HeadNet no motion (too few frames, too small, or no frame-to-frame change);
    None when it does show some. Judged on the frames themselves, not on HeadNet's output (which always
    predicts some walking)."""
    T, H, W = frames.shape[:3]
    if T < MIN_MOTION_FRAMES:
        return f"it has only {T} frames (at least {MIN_MOTION_FRAMES} are needed to see motion)"
    if min(H, W) < MIN_MOTION_SIDE:
        return f"its {W}x{H} frames are too small for optical flow (at least {MIN_MOTION_SIDE} px a side)"
    import cv2

    s = min(1.0, 64 / max(H, W))
    size = (max(2, round(W * s)), max(2, round(H * s)))
    grey = np.stack(
        [cv2.resize(f.mean(-1).astype(np.float32), size, interpolation=cv2.INTER_AREA) for f in frames]
    )
    change = float(np.median(np.abs(np.diff(grey, axis=0)).mean(axis=(1, 2))))
    if change < MIN_FRAME_CHANGE:
        return f"consecutive frames barely change (median {change:.2f} grey levels of 255): the camera did not move"
    return None


def estimate_head(
    source: str | Path | SlamInput,
    models: Stage1Models,
    protocol: Protocol = "gt_free",
    intrinsics: str | None = None,
    fov: float | None = None,
    slam_config: ColmapConfig | None = None,
    slam_cache_dir: str | Path | None = None,
    features: Float[Array, "N D"] | None = None,
    options: Stage1Options | None = None,
    strict: bool = False,
    progress: bool = False,
) -> HeadEstimate:
    """The head track of a video or sequence folder (or a loaded :class:`SlamInput`).

    Bad input: unreadable video, fewer than 2 frames, missing intrinsics and an all-black / textureless
    video raise (:class:`SlamInputError`, :class:`IntrinsicsError`); black frames, SLAM failure or a
    partial SLAM track give a degraded track and a :class:`Stage1Warning` saying what was degraded.
    ``features``: precomputed flow features (else computed here); ``slam_cache_dir``: reuse SLAM results;
    ``progress``: a bar over a long video's SLAM chunks.

    When SLAM fails and the video shows no motion (:func:`no_motion_reason`: a static camera, a tiny or a
    two-frame video), HeadNet alone would invent a walk: ``strict`` raises :class:`NoMotionError`; otherwise
    the estimate is marked (``unreliable``, ``summary()["reliable"] = False``) and a warning says so.
    """
    notes: list[str] = []
    inp = source if isinstance(source, SlamInput) else load_input(source, intrinsics, fov)
    inp, note = resample_to_fps(inp)
    if note:
        notes.append(note)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check = check_frames(inp.frames, str(inp.source))  # raises if every frame is unusable
    if check.unusable.any():
        notes.append(
            f"{int(check.unusable.sum())} of {inp.num_frames} frames are black or textureless: SLAM cannot "
            "register them and HeadNet's flow there is uninformative (rotation and steps degraded)"
        )
    gt = None
    T_head_cam = inp.T_head_cam if inp.T_head_cam is not None else T_HEAD_CAM
    if inp.T_head_cam is None:
        notes.append("no camera.json: the camera is assumed at the eyes as in ARES (T_HEAD_CAM)")
    if inp.T_world_cam is not None:
        gt = inp.T_world_cam @ invert_transform(np.asarray(T_head_cam, np.float64))
    if protocol == "official" and gt is None:
        raise SlamInputError(
            f"{inp.source}: the official protocol needs the ground-truth head (a sequence folder made by "
            "`egoego synth`); use --protocol gt_free for your own video"
        )
    feats = (
        features
        if features is not None
        else flow_features(inp.frames, inp.intrinsics.K, models.head.config.features)
    )
    slam: SlamResult | None
    unreliable: str | None = None
    slam_cached = False
    try:
        with warnings.catch_warnings(record=True) as slam_caught:
            warnings.simplefilter("always")
            slam_run = run_slam(
                inp, ColmapBackend(slam_config or ColmapConfig(), progress=progress), cache_dir=slam_cache_dir
            )
            slam, slam_cached = slam_run.result, slam_run.cached
        caught += slam_caught
        if int(slam.valid.sum()) < 2:
            raise SlamError("fewer than 2 frames registered")
    except SlamError as e:
        unreliable = no_motion_reason(inp.frames)
        if unreliable is not None:
            unreliable = f"SLAM failed ({e}) and the video shows no motion: {unreliable}"
            if strict:
                raise NoMotionError(
                    f"{inp.source}: no head track: {unreliable}; HeadNet alone would invent one. Use a video in "
                    f"which the camera moves (at least {MIN_MOTION_FRAMES} frames, {MIN_MOTION_SIDE}+ px), or "
                    "pass --no-strict to get HeadNet's guess marked unreliable"
                ) from None
            notes.append(f"UNRELIABLE head track: {unreliable}; the motion below is HeadNet's invention")
        notes.append(
            f"SLAM failed ({e}): the head track is HeadNet alone (rotation integrated from a level start "
            "facing -y, translation = step lengths along the heading); gravity and path shape are guesses"
        )
        slam = None
    for w in caught:
        if issubclass(w.category, UserWarning) and str(w.message) not in notes:
            notes.append(str(w.message))
    ev = gather_evidence(slam, feats, models, T_head_cam, options, tuple(notes))
    rows = hybrid_tracks(ev, protocol, gt) if slam is not None else {}
    track = _dead_reckoned(ev, rows.get("full"))
    for msg in ev.warnings:
        warnings.warn(msg, Stage1Warning, stacklevel=2)
    return HeadEstimate(track, ev, rows, protocol, inp, ev.warnings, gt, slam, unreliable, slam_cached)


# --- the command ------------------------------------------------------------------------------------------
def head_command(
    source: Annotated[Path, tyro.conf.Positional, tyro.conf.arg(metavar="VIDEO_OR_SEQUENCE_DIR")],
    out: Path,
    protocol: Protocol = "gt_free",
    intrinsics: str | None = None,
    fov: float | None = None,
    lens: str | None = None,
    gravitynet: Path | None = None,
    headnet: Path | None = None,
    gravity_mode: GravityMode = "first",
    height_prior: float | None = None,
    mapper: Literal["global", "incremental"] = "global",
    threads: int = 2,
    slam_cache: Path | None = None,
    strict: bool = True,
) -> int:
    """Head pose from an egocentric video (EgoEgo stage 1): SLAM + GravityNet + HeadNet, the hybrid.

    Writes OUT (.npz trajectory of the head: t, p, q_wxyz, frame="world", scale_known=True, 30 fps; what
    `egoego_lib.pipeline.stage2.load_head_track` reads) and OUT with .json (HeadNet scale, GravityNet's up
    vector, height prior, and every warning about what was degraded). Tables 2 and 4 on a dataset:
    `egoego evaluate stage1`.

    Args:
        source: A video file (.mp4...), a sequence folder (video.mp4 + camera.json), or a folder of frames.
        out: Output head trajectory (.npz).
        protocol: gt_free (no ground truth: level-first-frame / GravityNet world, height prior; for your own
            video) or official (the release's test-time use of the ground-truth first head pose and yaw;
            sequence folders only).
        intrinsics: Camera intrinsics "fx,fy,cx,cy" in pixels (overrides camera.json).
        fov: Vertical field of view in degrees, principal point at the centre (instead of --intrinsics).
            Without either (and no camera.json), the focal length is estimated by SLAM self-calibration on
            the first seconds (a warning; the estimate is in the summary).
        lens: Lens distortion, "opencv:k1,k2,p1,p2[,k3]" or "fisheye:k1,k2,k3,k4" (OpenCV's models, with
            --intrinsics of the distorted video): frames are undistorted to a pinhole camera on input.
        gravitynet: GravityNet run folder (default: the tiny-profile run, trained on first use, ~1 min).
        headnet: HeadNet run folder (default: the tiny-profile run, trained on first use, a few minutes).
        gravity_mode: GravityNet on the first 121 SLAM poses (official), averaged over windows, or over
            windows read forwards and backwards (ensemble).
        height_prior: GT-free initial head height in metres (default: HeadNet's training median).
        mapper: SLAM (pycolmap) mapper: global (GLOMAP) or incremental.
        threads: CPU threads for SLAM.
        slam_cache: Keep / reuse the SLAM result in this folder.
        strict: Refuse (exit 2) when SLAM fails and the video shows no motion (a static camera, a tiny or a
            2-frame video): HeadNet alone would invent a walk. --no-strict writes it, marked
            "reliable": false in OUT.json.
    """
    out = Path(out)
    if out.suffix != ".npz":
        print(
            f"error: --out {out}: must end in .npz: give a trajectory file name like head.npz",
            file=sys.stderr,
        )
        return 2
    check_writable_file(out)  # before the (minutes of) SLAM, not after
    try:
        inp = load_input(
            source, intrinsics, fov, lens=lens
        )  # input errors before (first-use training of) models
        models = default_models(gravitynet, headnet)
        est = estimate_head(
            inp,
            models,
            protocol,
            None,
            None,
            ColmapConfig(mapper=mapper, num_threads=threads),
            slam_cache,
            options=Stage1Options(gravity_mode=gravity_mode, height_prior=height_prior),
            strict=strict,
        )
    except (SlamInputError, IntrinsicsError, CheckpointError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    est.track.trajectory().save(out)
    summary = est.summary() | {"trajectory": str(out)}
    write_json_atomic(out.with_suffix(".json"), summary)
    print(dumps_strict(summary, indent=1, fallback=str))
    return 0


def default_models(gravitynet: str | Path | None = None, headnet: str | Path | None = None) -> Stage1Models:
    """The given runs, or the tiny-profile runs from the run cache (trained on first use)."""
    from egoego_lib.train.command import cached_run
    from egoego_lib.train.config import default_config

    g = gravitynet if gravitynet is not None else cached_run(default_config("gravitynet", "tiny"))
    h = headnet if headnet is not None else cached_run(default_config("headnet", "tiny"))
    return Stage1Models.load(g, h)


def angle_deg(a: Array, b: Array) -> float:
    """Angle between two vectors, degrees."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.degrees(np.arccos(np.clip(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)), -1.0, 1.0))))


__all__ = [
    "FACING",
    "FUSED_ROW",
    "FUSION_TOLERANCE_DEG",
    "ROWS",
    "ROW_NAMES",
    "HeadEstimate",
    "HeadTrack",
    "NoMotionError",
    "Stage1Evidence",
    "Stage1Models",
    "Stage1Options",
    "Stage1Warning",
    "angle_deg",
    "default_models",
    "estimate_head",
    "facing_yaw",
    "fused_angular_velocity",
    "gather_evidence",
    "head_command",
    "hybrid_tracks",
    "level_prior_up",
    "no_motion_reason",
    "oracle_yaw",
    "resample_to_fps",
    "xy_yaw",
    "yaw_aligned",
]
