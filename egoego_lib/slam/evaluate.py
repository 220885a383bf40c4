"""Trajectory accuracy against ground truth with evo (reference/TOOLCHAIN.md section 6).

* **ATE**: absolute position error after a Sim(3) Umeyama alignment of the estimate onto the ground
  truth (``align(correct_scale=True)``), rmse / mean / median / max in metres and rmse as a
  percentage of the ground-truth path length;
* **rotation error**: absolute rotation angle (degrees) after the same alignment (evo's APE
  rotation; on a nearly planar or straight path the position alignment leaves the rotation about the
  path poorly fixed, so this can show a constant offset of a few degrees), and after the best
  constant rotation alone (``rot_aligned_rmse_deg``: the orientation track's own quality);
* **RPE**: relative pose error over ``delta`` frames (translation in metres after the alignment's
  scale, rotation in degrees), rmse over every pair (i, i + delta) (evo ``all_pairs=True``; evo's
  default would use only every delta-th pair, 14 pairs for delta 10 on 150 frames).

A SLAM trajectory may be in several segments with separate gauges; one alignment only makes sense
within one gauge, so :func:`evaluate_trajectory` evaluates one segment (the largest by default) and
reports which share of the frames that is (``coverage``). The paper's Table 2 ``T_head`` is a
different, metric error (after GravityNet and HeadNet); this is the SLAM front end's own quality.
"""

from __future__ import annotations

import copy
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from jaxtyping import Float

from egoego_lib.conventions import UP, assert_shape
from egoego_lib.geometry.rotations import orthonormalize, relative_angle
from egoego_lib.geometry.transforms import Sim3, invert_transform
from egoego_lib.slam.trajectory import Trajectory

if TYPE_CHECKING:
    from matplotlib.figure import Figure

Array = np.ndarray


@dataclass(frozen=True)
class SlamMetrics:
    """Numbers of one evaluation (metres, degrees)."""

    ate_rmse: float
    """Absolute trajectory error after Sim(3) alignment, rmse, metres."""
    ate_mean: float
    ate_median: float
    ate_max: float
    ate_percent: float
    """``ate_rmse`` / ground-truth path length of the evaluated frames x 100."""
    path_length: float
    """Ground-truth path length of the evaluated frames, metres."""
    rot_rmse_deg: float
    """Absolute rotation error after the Sim(3) (position) alignment, rmse, degrees."""
    rot_aligned_rmse_deg: float
    """Absolute rotation error after the best constant rotation offset, rmse, degrees."""
    rpe_trans: dict[int, float]
    """delta (frames) -> relative translation error rmse, metres."""
    rpe_rot_deg: dict[int, float]
    """delta (frames) -> relative rotation error rmse, degrees."""
    scale: float
    """Alignment scale: metres per SLAM unit."""
    frames_evaluated: int
    frames_total: int

    @property
    def coverage(self) -> float:
        return self.frames_evaluated / max(self.frames_total, 1)

    def to_json(self) -> dict:
        d = asdict(self)
        d["coverage"] = self.coverage
        d["rpe_trans"] = {str(k): v for k, v in self.rpe_trans.items()}
        d["rpe_rot_deg"] = {str(k): v for k, v in self.rpe_rot_deg.items()}
        return d

    def row(self) -> dict[str, float]:
        """The headline numbers, in cm / % / degrees, for tables."""
        out = {
            "ATE rmse (cm)": 100 * self.ate_rmse,
            "ATE (% path)": self.ate_percent,
            "rot (deg)": self.rot_rmse_deg,
            "rot, rot-aligned (deg)": self.rot_aligned_rmse_deg,
        }
        for d in sorted(self.rpe_trans):
            out[f"RPE{d} (cm)"] = 100 * self.rpe_trans[d]
            out[f"RPE{d} (deg)"] = self.rpe_rot_deg[d]
        out["coverage"] = self.coverage
        return out


@dataclass(frozen=True, eq=False)
class SlamEvaluation:
    """Metrics plus the aligned tracks (for plots)."""

    metrics: SlamMetrics
    frames: Array
    """(N,) indices of the evaluated frames."""
    p_gt: Float[Array, "N 3"]
    p_est: Float[Array, "N 3"]
    """Estimated positions after alignment, metres in the ground-truth frame."""
    ate: Float[Array, " N"]
    """Per-frame position error, metres."""
    rot_err_deg: Float[Array, " N"]
    """Per-frame rotation error after the Sim(3) alignment, degrees."""
    rot_err_aligned_deg: Float[Array, " N"]
    """Per-frame rotation error after the best constant rotation, degrees."""
    alignment: Sim3
    """SLAM -> ground truth: ``p_gt ≈ s R p_slam + t`` (fitted on positions)."""
    rotation_offset: Array = field(default_factory=lambda: np.eye(3))
    """(3, 3) the best constant rotation SLAM -> ground truth on orientations, ``R_gt ≈ R_off R_slam``. The
    world's up in the SLAM frame is ``R_off^T [0, 0, 1]``: well determined wherever SLAM's rotations are,
    unlike the Sim(3)'s ``R``, which a nearly straight path leaves loose about its direction."""
    fps: float = 30.0
    notes: list[str] = field(default_factory=list)

    @property
    def orientation_alignment(self) -> Sim3:
        """SLAM -> ground truth up to translation, rotated by :attr:`rotation_offset` (fitted on
        orientations) and scaled by the Sim(3)'s scale."""
        return Sim3(self.alignment.scale, self.rotation_offset, np.zeros(3))

    @property
    def true_up(self) -> Float[Array, "3"]:
        """The world's up in the SLAM frame, from :attr:`rotation_offset` (GravityNet's target)."""
        return self.rotation_offset.T @ UP


def _path(T: Array):
    from evo.core.trajectory import PosePath3D

    return PosePath3D(poses_se3=list(T))


def evaluate_trajectory(
    est: Trajectory,
    gt: Trajectory | Float[Array, "T 4 4"],
    segment: int | None = None,
    rpe_deltas: tuple[int, ...] = (1, 10),
) -> SlamEvaluation:
    """Compare an estimated trajectory with ground truth frame by frame (same length, same bodies).

    ``gt``: a metric trajectory or (T, 4, 4) ``T_world_cam``. ``segment``: which segment of ``est``
    to evaluate (default: the one with most frames).
    """
    from evo.core import metrics

    gt_T = gt.matrices() if isinstance(gt, Trajectory) else np.asarray(gt, dtype=np.float64)
    assert_shape("ground truth poses", gt_T, (len(est), 4, 4))
    seg = est.segments
    ids, counts = np.unique(seg[seg >= 0], return_counts=True)
    if not len(ids):
        raise ValueError("the estimated trajectory has no pose to evaluate")
    k = int(ids[np.argmax(counts)]) if segment is None else int(segment)
    frames = np.flatnonzero((seg == k) & np.isfinite(gt_T).all(axis=(1, 2)))
    if len(frames) < 3:
        raise ValueError(f"segment {k} has {len(frames)} frames with ground truth; need at least 3 to align")
    ref = _path(gt_T[frames])
    traj = _path(est.matrices()[frames])
    aligned = copy.deepcopy(traj)
    R, t, s = aligned.align(ref, correct_scale=True)

    def stats(relation, delta: int | None = None) -> tuple[dict[str, float], Array]:
        m = metrics.APE(relation) if delta is None else metrics.RPE(relation, delta=delta, all_pairs=True)
        m.process_data((ref, aligned))
        return {k: float(v) for k, v in m.get_all_statistics().items()}, np.asarray(m.error)

    ate_stats, ate = stats(metrics.PoseRelation.translation_part)
    rot_stats, rot = stats(metrics.PoseRelation.rotation_angle_deg)
    rpe_t, rpe_r = {}, {}
    notes = []
    for d in rpe_deltas:
        if len(frames) <= d:
            notes.append(f"RPE delta {d}: only {len(frames)} frames")
            rpe_t[d] = rpe_r[d] = float("nan")
            continue
        rpe_t[d] = stats(metrics.PoseRelation.translation_part, d)[0]["rmse"]
        rpe_r[d] = stats(metrics.PoseRelation.rotation_angle_deg, d)[0]["rmse"]
    R_gt, R_est = gt_T[frames, :3, :3], est.matrices()[frames, :3, :3]
    R_off = orthonormalize(np.einsum("nij,nkj->ik", R_gt, R_est))  # argmin sum |R_gt - R R_est|^2
    rot_aligned = np.degrees(relative_angle(R_gt, np.einsum("ij,njk->nik", R_off, R_est)))
    p_gt = gt_T[frames, :3, 3]
    path = float(np.linalg.norm(np.diff(p_gt, axis=0), axis=1).sum())
    m = SlamMetrics(
        ate_rmse=ate_stats["rmse"],
        ate_mean=ate_stats["mean"],
        ate_median=ate_stats["median"],
        ate_max=ate_stats["max"],
        ate_percent=100.0 * ate_stats["rmse"] / path if path > 0 else float("nan"),
        path_length=path,
        rot_rmse_deg=rot_stats["rmse"],
        rot_aligned_rmse_deg=float(np.sqrt(np.mean(rot_aligned**2))),
        rpe_trans=rpe_t,
        rpe_rot_deg=rpe_r,
        scale=float(s),
        frames_evaluated=len(frames),
        frames_total=len(est),
    )
    fps = 1.0 / float(np.median(np.diff(est.t))) if len(est) > 1 else 30.0
    return SlamEvaluation(
        metrics=m,
        frames=frames,
        p_gt=p_gt,
        p_est=np.asarray(aligned.positions_xyz),
        ate=ate,
        rot_err_deg=rot,
        rot_err_aligned_deg=rot_aligned,
        alignment=Sim3(float(s), np.asarray(R), np.asarray(t)),
        rotation_offset=R_off,
        fps=fps,
        notes=notes,
    )


def plot_evaluation(
    ev: SlamEvaluation, title: str = "", fig: Figure | None = None, all_frames: int | None = None
):
    """Top-down (world x-y) ground truth vs aligned estimate, and the errors over time.

    Draws into ``fig`` (e.g. ``plt.figure(figsize=(11, 4.2), layout="constrained")`` in a notebook)
    or, without one, into a new Agg figure (no pyplot, no display); returns the figure.
    """
    if fig is None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure as _Figure

        fig = _Figure(figsize=(11, 4.2), layout="constrained")
        FigureCanvasAgg(fig)
    ax0, ax1 = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1, 1.4]})
    ax0.plot(ev.p_gt[:, 0], ev.p_gt[:, 1], "k-", lw=2, label="ground truth")
    ax0.plot(ev.p_est[:, 0], ev.p_est[:, 1], "C1-", lw=1.3, label="SLAM (Sim(3)-aligned)")
    ax0.plot(*ev.p_gt[0, :2], "go", label="start")
    ax0.set_aspect("equal", adjustable="datalim")
    ax0.set_xlabel("x (m)")
    ax0.set_ylabel("y (m)")
    ax0.legend(fontsize=8)
    m = ev.metrics
    ax0.set_title(title or f"ATE {100 * m.ate_rmse:.1f} cm ({m.ate_percent:.2f} % of {m.path_length:.2f} m)")
    t = ev.frames / ev.fps
    ax1.plot(t, 100 * ev.ate, "C0-", label="position error (cm)")
    ax1.set_xlabel("time (s)")
    ax1.set_ylabel("position error (cm)", color="C0")
    ax2 = ax1.twinx()
    ax2.plot(t, ev.rot_err_deg, "C3-", lw=1, label="rotation, Sim(3)-aligned")
    ax2.plot(t, ev.rot_err_aligned_deg, "C3--", lw=1, label="rotation, rotation-aligned")
    ax2.set_ylabel("rotation error (deg)", color="C3")
    ax2.set_ylim(0, None)
    ax2.legend(fontsize=7, loc="upper right")
    n = all_frames or m.frames_total
    missing = np.setdiff1d(np.arange(n), ev.frames)
    for i in missing:
        ax1.axvspan(i / ev.fps, (i + 1) / ev.fps, color="0.85", lw=0)
    ax1.set_xlim(0, n / ev.fps)
    ax1.set_ylim(0, None)
    ax1.set_title(
        f"errors over time (grey: not evaluated); rot {m.rot_rmse_deg:.2f} / {m.rot_aligned_rmse_deg:.2f} deg, "
        f"coverage {100 * m.coverage:.0f} %",
        fontsize=10,
    )
    return fig


def first_frame_aligned_head(
    est: Trajectory,
    T_world_cam_gt: Float[Array, "T 4 4"],
    T_head_cam: Float[Array, "4 4"],
    metres_per_unit: float = 1.0,
    segment: int | None = None,
) -> tuple[Array, Float[Array, "N 4 4"]]:
    """The paper's "SLAM" head baseline (Table 2's DROID-SLAM row, Table 4's first row): the SLAM
    camera track scaled by ``metres_per_unit`` (1 = SLAM units taken as metres, the paper's row;
    an oracle ``SlamMetrics.scale`` for "+ scale"), moved to the head with ``T_head_cam``, then
    rotated and translated so its first frame sits on the ground-truth first head pose (as the
    official ``load_slam_res_and_align_first``). Returns the evaluated frames and ``T_world_head``.
    """
    seg = est.segments
    ids, counts = np.unique(seg[seg >= 0], return_counts=True)
    if not len(ids):
        raise ValueError("the estimated trajectory has no pose")
    k = int(ids[np.argmax(counts)]) if segment is None else int(segment)
    frames = np.flatnonzero(seg == k)
    T = est.matrices()[frames]
    T[:, :3, 3] *= float(metres_per_unit)
    T_head = T @ invert_transform(np.asarray(T_head_cam, dtype=np.float64))
    T_world_head_gt = np.asarray(T_world_cam_gt, dtype=np.float64)[frames] @ invert_transform(
        np.asarray(T_head_cam, dtype=np.float64)
    )
    A = T_world_head_gt[0] @ invert_transform(T_head[0])
    return frames, A @ T_head
