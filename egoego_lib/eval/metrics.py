"""Evaluation metrics of EgoEgo (exactly as the official code computes them) and of its peers.

Inputs are numpy arrays (anything ``np.asarray`` accepts) in the units of
:mod:`egoego_lib.conventions`: joint positions ``(T, 22, 3)`` in metres in the z-up world, global
rotations ``R_world_joint`` as ``(..., 3, 3)`` matrices. Every metric returns a Python ``float`` in
the unit the paper reports, stated in its docstring:

============  ==================================================  ===================
metric        what                                                unit
============  ==================================================  ===================
O_head/root   mean ‖I − R_pred R_gtᵀ‖_F                            unitless (0 … 2√2)
T_head/root   mean L2 of the joint position                        mm
MPJPE         root-relative mean per-joint L2                      mm
PA-MPJPE      per-frame Umeyama Sim(3) aligned mean per-joint L2   mm
Accel         mean ‖x_{t−1} − 2x_t + x_{t+1}‖ (not / dt²)           mm/frame²
Accel_err     the same on the difference of second differences     mm/frame²
FS            height-weighted foot xy sliding, Σ / T               mm
MPJVE         mean L2 of the velocity difference                   **mm/s** (peers: cm/s)
Jitter        mean ‖third difference‖ · fps³                       m/s³ (as AGRoL codes it)
MPJRE         mean |Δ| of local axis-angle components              degrees (not geodesic)
APD           mean pairwise per-joint L2 between samples           mm
============  ==================================================  ===================

The EgoEgo definitions follow ``reference/EGOEGO_OFFICIAL.md`` section 7 (official files:
kinpoly/scripts/eval_metrics_imu_rec.py ``compute_metrics_for_smpl``, kinpoly/relive/utils/metrics.py);
the peers' follow ``reference/PEERS.md`` section 2 (AGRoL ``utils/metrics.py``).

Every function validates its inputs: a wrong shape, NaN/Inf, or a sequence too short for the metric
raises ``ValueError`` with a message that names the argument.
"""

from __future__ import annotations

import numpy as np
from jaxtyping import Float

from egoego_lib.body.kinematics import global_to_local
from egoego_lib.conventions import (
    ANKLE_HEIGHT_THRESHOLD,
    FOOT_JOINTS,
    FPS,
    HEAD,
    LEFT_ANKLE,
    LEFT_TOE,
    NUM_JOINTS,
    PELVIS,
    RIGHT_ANKLE,
    RIGHT_TOE,
    TOE_HEIGHT_THRESHOLD,
    assert_shape,
)
from egoego_lib.geometry.rotations import matrix_to_axis_angle, relative_angle
from egoego_lib.geometry.transforms import umeyama

Array = np.ndarray

M_TO_MM = 1000.0
ROTATION_TOLERANCE = 1e-3
"""Largest ``|R Rᵀ − I|`` entry accepted as a rotation (float32 round trips stay far below)."""


# --- input validation --------------------------------------------------------------------------
def _checked(name: str, x, shape: tuple[int | None, ...]) -> Array:
    """``x`` as float64, with its shape and finiteness checked."""
    a = np.asarray(x, dtype=np.float64)
    assert_shape(name, a, shape)
    if not np.isfinite(a).all():
        bad = int(np.size(a) - np.isfinite(a).sum())
        raise ValueError(f"{name}: contains {bad} NaN/Inf value(s); metrics need finite inputs")
    return a


def _pair(names: tuple[str, str], pred, gt, shape: tuple[int | None, ...]) -> tuple[Array, Array]:
    """Check a prediction against ``shape`` and the ground truth against the prediction's shape."""
    p = _checked(names[0], pred, shape)
    g = _checked(names[1], gt, p.shape)
    return p, g


def _need_frames(metric: str, num_frames: int, minimum: int) -> None:
    if num_frames < minimum:
        raise ValueError(f"{metric} needs at least {minimum} frame(s), got T = {num_frames}")


def _check_rotations(name: str, R: Array) -> None:
    err = np.abs(R @ np.swapaxes(R, -1, -2) - np.eye(3)).max(initial=0.0)
    if err > ROTATION_TOLERANCE:
        raise ValueError(f"{name}: not rotation matrices (max |R Rᵀ − I| = {err:.2e}); orthonormalize first")
    if R.size and np.linalg.det(R).min() < 0:
        raise ValueError(f"{name}: contains reflections (det = −1), not rotations")


def _check_fps(fps: float) -> float:
    fps = float(fps)
    if not np.isfinite(fps) or fps <= 0:
        raise ValueError(f"fps must be a positive number, got {fps}")
    return fps


# --- preprocessing -----------------------------------------------------------------------------
def zero_initial_head_xy(joints: Float[Array, "T 22 3"]) -> Float[Array, "T 22 3"]:
    """Translate a motion so its own frame-0 head x, y is (0, 0); z is untouched (official preprocessing,
    applied to the prediction and the ground truth separately)."""
    j = _checked("joints", joints, (None, NUM_JOINTS, 3))
    _need_frames("zero_initial_head_xy", len(j), 1)
    shift = np.array([j[0, HEAD, 0], j[0, HEAD, 1], 0.0])
    return j - shift


# --- orientation and translation ---------------------------------------------------------------
def orientation_error(R_pred: Float[Array, "T 3 3"], R_gt: Float[Array, "T 3 3"]) -> float:
    """Mean over frames of ``‖I₃ − R_pred R_gtᵀ‖_F`` (official ``get_frobenious_norm_rot_only``). Unitless.

    For a relative rotation by angle θ one frame contributes ``2√2 |sin(θ/2)|``: 2 at 90°, 2√2 at 180°.
    """
    Rp, Rg = _pair(("R_pred", "R_gt"), R_pred, R_gt, (None, 3, 3))
    _need_frames("orientation_error", len(Rp), 1)
    _check_rotations("R_pred", Rp)
    _check_rotations("R_gt", Rg)
    diff = np.eye(3) - Rp @ np.swapaxes(Rg, -1, -2)
    return float(np.linalg.norm(diff, ord="fro", axis=(-2, -1)).mean())


def o_head(R_pred: Float[Array, "T 3 3"], R_gt: Float[Array, "T 3 3"]) -> float:
    """O_head: :func:`orientation_error` of the global head (joint 15) rotations. Unitless."""
    return orientation_error(R_pred, R_gt)


def orientation_error_angle_deg(o: float) -> float:
    """The constant rotation error θ (degrees) whose :func:`orientation_error` is ``o``:
    ``‖I − R‖_F = 2√2·sin(θ/2)``, so ``θ = 2·asin(o / 2√2)`` (``o`` above 2√2, a half turn, reads 180°)."""
    return float(np.degrees(2 * np.arcsin(min(max(o, 0.0) / (2 * np.sqrt(2)), 1.0))))


def o_root(R_pred: Float[Array, "T 3 3"], R_gt: Float[Array, "T 3 3"]) -> float:
    """O_root: :func:`orientation_error` of the global root (joint 0) rotations. Unitless."""
    return orientation_error(R_pred, R_gt)


def translation_error(p_pred: Float[Array, "T 3"], p_gt: Float[Array, "T 3"]) -> float:
    """Mean over frames of ``‖p_pred − p_gt‖₂``; inputs in metres, result in **mm**."""
    pp, pg = _pair(("p_pred", "p_gt"), p_pred, p_gt, (None, 3))
    _need_frames("translation_error", len(pp), 1)
    return float(np.linalg.norm(pp - pg, axis=-1).mean() * M_TO_MM)


def t_head(p_pred: Float[Array, "T 3"], p_gt: Float[Array, "T 3"]) -> float:
    """T_head: :func:`translation_error` of the head joint (15) positions, mm."""
    return translation_error(p_pred, p_gt)


def t_root(p_pred: Float[Array, "T 3"], p_gt: Float[Array, "T 3"]) -> float:
    """T_root: :func:`translation_error` of the root joint (0) positions, mm."""
    return translation_error(p_pred, p_gt)


# --- joint positions ---------------------------------------------------------------------------
def mpjpe(j_pred: Float[Array, "T 22 3"], j_gt: Float[Array, "T 22 3"]) -> float:
    """EgoEgo MPJPE: joint 0 subtracted from every joint of each set (root-relative; no rotation or
    Procrustes alignment), mean L2 over the 22 joints and all frames. Metres in, **mm** out."""
    jp, jg = _pair(("j_pred", "j_gt"), j_pred, j_gt, (None, NUM_JOINTS, 3))
    _need_frames("MPJPE", len(jp), 1)
    rel_p = jp - jp[:, PELVIS : PELVIS + 1]
    rel_g = jg - jg[:, PELVIS : PELVIS + 1]
    return float(np.linalg.norm(rel_p - rel_g, axis=-1).mean() * M_TO_MM)


def pa_mpjpe(j_pred: Float[Array, "T 22 3"], j_gt: Float[Array, "T 22 3"]) -> float:
    """PA-MPJPE (EgoAllo / HMR convention): each predicted frame is first moved onto the ground truth
    by its own least-squares similarity transform (Umeyama: rotation, translation and scale), then the
    mean L2 over the 22 joints and all frames. Metres in, **mm** out. Not computed by the official code."""
    jp, jg = _pair(("j_pred", "j_gt"), j_pred, j_gt, (None, NUM_JOINTS, 3))
    _need_frames("PA-MPJPE", len(jp), 1)
    total = 0.0
    for src, dst in zip(jp, jg, strict=True):
        aligned = umeyama(src, dst, with_scale=True).apply(src)
        total += float(np.linalg.norm(aligned - dst, axis=-1).mean())
    return total / len(jp) * M_TO_MM


def _second_difference(j: Array) -> Array:
    return j[:-2] - 2.0 * j[1:-1] + j[2:]


def accel(j: Float[Array, "T 22 3"]) -> float:
    """Accel (official ``compute_accel``): mean over frames t = 1 … T−2 of the 22-joint mean of
    ``‖x_{t−1} − 2x_t + x_{t+1}‖`` on **global** positions, × 1000. Not divided by dt², so the unit is
    **mm/frame²** (multiply by fps² = 900 for mm/s² at 30 fps). Needs T ≥ 3."""
    jj = _checked("j", j, (None, NUM_JOINTS, 3))
    _need_frames("Accel", len(jj), 3)
    return float(np.linalg.norm(_second_difference(jj), axis=-1).mean() * M_TO_MM)


def accel_error(j_pred: Float[Array, "T 22 3"], j_gt: Float[Array, "T 22 3"]) -> float:
    """Accel error (official ``compute_error_accel``): like :func:`accel` on the difference of the two
    second differences, ``‖a_pred − a_gt‖``. **mm/frame²**. Needs T ≥ 3."""
    jp, jg = _pair(("j_pred", "j_gt"), j_pred, j_gt, (None, NUM_JOINTS, 3))
    _need_frames("Accel_err", len(jp), 3)
    diff = _second_difference(jp) - _second_difference(jg)
    return float(np.linalg.norm(diff, axis=-1).mean() * M_TO_MM)


def foot_skating(j: Float[Array, "T 22 3"], floor_height: float = 0.0) -> float:
    """Foot skating FS (official ``compute_foot_sliding_for_smpl``, NeMF style). **mm**.

    For each of the joints 7, 10, 8, 11 (ankles and toes, :data:`~egoego_lib.conventions.FOOT_JOINTS`)
    with height ``h_t = z_t − floor_height`` and threshold H (0.08 m ankles, 0.04 m toes): for the frames
    t = 0 … T−2 with ``h_t < H``, ``slide_t = ‖xy_{t+1} − xy_t‖₂ · (2 − 2^{h_t/H})`` (weight 1 on the
    floor, 0 at H, up to 2 below the floor); per joint ``Σ slide / T × 1000`` with T = **all** frames;
    FS = mean over the four joints. Needs T ≥ 2.
    """
    jj = _checked("j", j, (None, NUM_JOINTS, 3))
    _need_frames("FS", len(jj), 2)
    floor_height = float(floor_height)
    if not np.isfinite(floor_height):
        raise ValueError(f"floor_height must be finite, got {floor_height}")
    per_joint = []
    for joint in FOOT_JOINTS:
        H = ANKLE_HEIGHT_THRESHOLD if joint in (LEFT_ANKLE, RIGHT_ANKLE) else TOE_HEIGHT_THRESHOLD
        p = jj[:, joint]
        h = p[:-1, 2] - floor_height
        disp = np.linalg.norm(p[1:, :2] - p[:-1, :2], axis=-1)
        slide = np.abs(disp * (2.0 - 2.0 ** (h / H)))[h < H]
        per_joint.append(slide.sum() / len(jj) * M_TO_MM)
    return float(np.mean(per_joint))


def mpjve(j_pred: Float[Array, "T 22 3"], j_gt: Float[Array, "T 22 3"], fps: float = FPS) -> float:
    """MPJVE: velocities are frame differences × fps; mean over joints and the T−1 velocity frames of
    ``‖v_pred − v_gt‖₂``. Metres in, **mm/s** out, for consistency with the other EgoEgo metrics
    (AGRoL-style tables report cm/s: divide by 10). Positions are taken as given (global). Needs T ≥ 2."""
    jp, jg = _pair(("j_pred", "j_gt"), j_pred, j_gt, (None, NUM_JOINTS, 3))
    fps = _check_fps(fps)
    _need_frames("MPJVE", len(jp), 2)
    dv = (np.diff(jp, axis=0) - np.diff(jg, axis=0)) * fps
    return float(np.linalg.norm(dv, axis=-1).mean() * M_TO_MM)


def jitter(j: Float[Array, "T 22 3"], fps: float = FPS) -> float:
    """Jitter (AGRoL ``pred_jitter``): mean over joints and frames of
    ``‖x_{t+3} − 3x_{t+2} + 3x_{t+1} − x_t‖ · fps³``. Metres in, **m/s³** out, as coded (AGRoL tables
    print it in units of 10² m/s³: divide by 100). Needs T ≥ 4."""
    jj = _checked("j", j, (None, NUM_JOINTS, 3))
    fps = _check_fps(fps)
    _need_frames("Jitter", len(jj), 4)
    third = jj[3:] - 3.0 * jj[2:-1] + 3.0 * jj[1:-2] - jj[:-3]
    return float(np.linalg.norm(third, axis=-1).mean() * fps**3)


def apd(samples: Float[Array, "S T 22 3"]) -> float:
    """Average Pairwise Distance (sample diversity): mean over the pairs i < j of the mean per-joint L2
    between samples i and j (over frames and joints). Positions are taken as given. Metres in, **mm** out.
    Needs S ≥ 2 samples."""
    s = _checked("samples", samples, (None, None, NUM_JOINTS, 3))
    if len(s) < 2:
        raise ValueError(f"APD needs at least 2 samples, got S = {len(s)}")
    _need_frames("APD", s.shape[1], 1)
    total, pairs = 0.0, 0
    for i in range(len(s) - 1):
        d = np.linalg.norm(s[i + 1 :] - s[i], axis=-1).mean(axis=(1, 2))  # (S - i - 1,)
        total += float(d.sum())
        pairs += len(d)
    return total / pairs * M_TO_MM


# --- joint rotations ---------------------------------------------------------------------------
def mpjre(
    local_rot_pred: Float[Array, "T 22 3 3"],
    local_rot_gt: Float[Array, "T 22 3 3"],
    include_root: bool = False,
) -> float:
    """MPJRE (AGRoL ``mpjre``): local rotations (each joint relative to its parent, e.g. from
    :func:`egoego_lib.body.global_to_local`) are turned into axis-angle vectors (angle in [0, π]); the
    component-wise difference is wrapped to [−π, π]; the mean of its absolute value over components,
    joints and frames, in **degrees**.

    This is **not** a geodesic angle (see :func:`mean_joint_angle_error` for that): it depends on the
    axes and is not invariant to a change of frame. As AGRoL, the root (joint 0) is excluded unless
    ``include_root``, so the mean is over joints 1 … 21.
    """
    Rp, Rg = _pair(("local_rot_pred", "local_rot_gt"), local_rot_pred, local_rot_gt, (None, NUM_JOINTS, 3, 3))
    _need_frames("MPJRE", len(Rp), 1)
    _check_rotations("local_rot_pred", Rp)
    _check_rotations("local_rot_gt", Rg)
    first = 0 if include_root else 1
    diff = matrix_to_axis_angle(Rg[:, first:]) - matrix_to_axis_angle(Rp[:, first:])
    diff = np.where(diff > np.pi, diff - 2 * np.pi, diff)
    diff = np.where(diff < -np.pi, diff + 2 * np.pi, diff)
    return float(np.degrees(np.abs(diff).mean()))


def mean_joint_angle_error(R_pred: Float[Array, "T J 3 3"], R_gt: Float[Array, "T J 3 3"]) -> float:
    """Mean geodesic angle of ``R_pred R_gtᵀ`` over joints and frames, in **degrees** (the frame-invariant
    alternative to :func:`mpjre`). Works on local or global rotations alike."""
    Rp, Rg = _pair(("R_pred", "R_gt"), R_pred, R_gt, (None, None, 3, 3))
    _need_frames("mean_joint_angle_error", len(Rp), 1)
    _check_rotations("R_pred", Rp)
    _check_rotations("R_gt", Rg)
    return float(np.degrees(relative_angle(Rp, Rg).mean()))


# --- everything at once ------------------------------------------------------------------------
PAPER_METRICS: tuple[str, ...] = ("O_head", "T_head", "MPJPE", "Accel", "FS")
"""The five columns of the paper's tables, in their order (key names of the metrics JSON)."""


def evaluate_head_track(
    p_pred: Float[Array, "T 3"],
    R_pred: Float[Array, "T 3 3"],
    p_gt: Float[Array, "T 3"],
    R_gt: Float[Array, "T 3 3"],
) -> dict[str, float]:
    """Stage-1 head metrics (official ``compute_head_pose_metrics``, after the official preprocessing:
    each track translated so its own frame-0 x, y is 0). Returns ``{"O_head": unitless, "T_head": mm}``."""
    pp, pg = _pair(("p_pred", "p_gt"), p_pred, p_gt, (None, 3))
    _need_frames("evaluate_head_track", len(pp), 1)
    pp = pp - np.array([pp[0, 0], pp[0, 1], 0.0])
    pg = pg - np.array([pg[0, 0], pg[0, 1], 0.0])
    return {"O_head": o_head(R_pred, R_gt), "T_head": t_head(pp, pg)}


RELEASE_FLOOR_VEL = 0.005
"""m/frame: a toe slower than this is static (the release's ``FLOOR_VEL_THRESH``)."""
RELEASE_DBSCAN_EPS = 0.005
RELEASE_DBSCAN_MIN_SAMPLES = 3


def dbscan_1d(values: Float[Array, " N"], eps: float, min_samples: int) -> np.ndarray:
    """Labels of sklearn's ``DBSCAN(eps, min_samples)`` on 1-D data (-1 = noise): core points have at least
    ``min_samples`` values (themselves included) within ``eps``; clusters are chains of cores closer than
    ``eps``; a border point joins the cluster of its nearest core."""
    v = np.asarray(values, dtype=np.float64)
    n = len(v)
    labels = np.full(n, -1)
    if n == 0:
        return labels
    order = np.argsort(v, kind="stable")
    s = v[order]
    count = np.searchsorted(s, s + eps, side="right") - np.searchsorted(s, s - eps, side="left")
    core = count >= min_samples
    lab_sorted = np.full(n, -1)
    cid = -1
    last_core = None
    for i in range(n):
        if not core[i]:
            continue
        if last_core is None or s[i] - s[last_core] > eps:
            cid += 1
        lab_sorted[i] = cid
        last_core = i
    core_idx = np.flatnonzero(core)
    for i in np.flatnonzero(~core):
        if len(core_idx) == 0:
            break
        k = core_idx[np.argmin(np.abs(s[core_idx] - s[i]))]
        if abs(s[k] - s[i]) <= eps:
            lab_sorted[i] = lab_sorted[k]
    labels[order] = lab_sorted
    return labels


def release_floor_height(joints: Float[Array, "T 22 3"]) -> float:
    """The release's ``determine_floor_height_and_contacts`` on a (predicted) motion: the heights of both
    toes (joints 10, 11) in frames where they move less than 5 mm to the next frame (the last frame repeats
    its speed), 1-D DBSCAN (eps 5 mm, 3 samples), and the smallest median over the labels, noise (-1)
    included as the release loops over ``np.unique(labels)``; 0 when no toe is ever static."""
    j = np.asarray(joints, dtype=np.float64)
    heights = []
    for toe in (LEFT_TOE, RIGHT_TOE):
        seq = j[:, toe]
        vel = np.linalg.norm(seq[1:] - seq[:-1], axis=1) if len(seq) > 1 else np.zeros(0)
        vel = np.append(vel, vel[-1] if len(vel) else 0.0)
        heights.append(seq[vel < RELEASE_FLOOR_VEL, 2])
    h = np.concatenate(heights)
    if len(h) == 0:
        return 0.0
    labels = dbscan_1d(h, RELEASE_DBSCAN_EPS, RELEASE_DBSCAN_MIN_SAMPLES)
    return float(min(np.median(h[labels == lab]) for lab in np.unique(labels)))


def evaluate_motion(
    pred_joints: Float[Array, "T 22 3"],
    pred_rot: Float[Array, "T 22 3 3"],
    gt_joints: Float[Array, "T 22 3"],
    gt_rot: Float[Array, "T 22 3 3"],
    floor_height_pred: float | None = None,
    floor_height_gt: float = 0.0,
    fps: float = FPS,
) -> dict[str, float]:
    """All metrics of one sequence, with the official preprocessing (``compute_metrics_for_smpl`` as
    called by eval_stage2.py / eval_egoego.py).

    Preprocessing: the prediction and the ground truth are **each** translated so that their own frame-0
    head x, y is (0, 0) (z untouched, rotations unchanged). The ground truth is expected floor-shifted
    (floor at z = 0); the prediction's floor height enters only FS through ``floor_height_pred``, which by
    default is estimated from the prediction as the release does (:func:`release_floor_height`).

    Args:
        pred_joints, gt_joints: (T, 22, 3) global joint positions, metres.
        pred_rot, gt_rot: (T, 22, 3, 3) global joint rotations ``R_world_joint``.
        floor_height_pred, floor_height_gt: metres, used only by FS / FS_gt.
        fps: frame rate, used only by MPJVE and Jitter.

    Needs T ≥ 4 frames (Jitter's third difference).

    Returns:
        ``"O_head"``, ``"O_root"`` (unitless); ``"T_head"``, ``"T_root"``, ``"MPJPE"``, ``"PA-MPJPE"``,
        ``"FS"``, ``"FS_gt"`` (mm); ``"Accel"``, ``"Accel_gt"``, ``"Accel_err"`` (mm/frame²); ``"MPJVE"``
        (mm/s); ``"Jitter"`` (m/s³); ``"MPJRE"`` (degrees, joints 1 … 21).

        ``"Accel"`` is the **prediction's own** acceleration: the official code returns ``accel_pred``,
        ``accel_gt`` and ``accel_err`` and does not say which fills the tables (the paper's text says
        "difference of acceleration"); this workbook reads the tables' values as ``accel_pred`` and keeps
        the error as ``"Accel_err"``. Likewise ``"FS"`` is the prediction's foot skating.
    """
    jp, jg = _pair(("pred_joints", "gt_joints"), pred_joints, gt_joints, (None, NUM_JOINTS, 3))
    Rp, Rg = _pair(("pred_rot", "gt_rot"), pred_rot, gt_rot, (len(jp), NUM_JOINTS, 3, 3))
    _need_frames("evaluate_motion (Jitter)", len(jp), 4)
    jp = zero_initial_head_xy(jp)
    jg = zero_initial_head_xy(jg)
    if floor_height_pred is None:
        floor_height_pred = release_floor_height(jp)
    return {
        "O_head": o_head(Rp[:, HEAD], Rg[:, HEAD]),
        "T_head": t_head(jp[:, HEAD], jg[:, HEAD]),
        "MPJPE": mpjpe(jp, jg),
        "Accel": accel(jp),
        "FS": foot_skating(jp, floor_height_pred),
        "Accel_gt": accel(jg),
        "Accel_err": accel_error(jp, jg),
        "FS_gt": foot_skating(jg, floor_height_gt),
        "PA-MPJPE": pa_mpjpe(jp, jg),
        "MPJVE": mpjve(jp, jg, fps),
        "Jitter": jitter(jp, fps),
        "T_root": t_root(jp[:, PELVIS], jg[:, PELVIS]),
        "O_root": o_root(Rp[:, PELVIS], Rg[:, PELVIS]),
        "MPJRE": mpjre(global_to_local(Rp), global_to_local(Rg)),
    }


METRIC_INFO: dict[str, tuple[str, str]] = {
    "O_head": (
        "unitless",
        "Head orientation error: mean Frobenius norm of I - R_pred R_gtᵀ (2√2·sin(θ/2) for a rotation by θ).",
    ),
    "T_head": ("mm", "Head translation error: mean distance between predicted and true head positions."),
    "MPJPE": ("mm", "Mean per-joint position error after putting each skeleton's pelvis at the origin."),
    "Accel": (
        "mm/frame²",
        "Mean joint acceleration of the prediction (second difference per frame; low = smooth).",
    ),
    "FS": (
        "mm",
        "Foot skating: horizontal foot travel while a foot is near the floor, weighted by nearness.",
    ),
    "Accel_gt": ("mm/frame²", "The same acceleration measured on the ground truth, for reference."),
    "Accel_err": ("mm/frame²", "Mean norm of the difference between predicted and true accelerations."),
    "FS_gt": ("mm", "Foot skating of the ground truth itself (mocap is not perfectly planted either)."),
    "PA-MPJPE": (
        "mm",
        "MPJPE after a per-frame similarity (Procrustes) alignment: pose error without placement.",
    ),
    "MPJVE": ("mm/s", "Mean per-joint velocity error."),
    "Jitter": ("m/s³", "Mean joint jerk (third derivative) of the prediction."),
    "T_root": ("mm", "Pelvis translation error."),
    "O_root": ("unitless", "Pelvis orientation error (same formula as O_head)."),
    "MPJRE": ("degrees", "Mean absolute difference of local axis-angle components (AGRoL's rotation error)."),
}
"""Unit and one-sentence meaning of every key :func:`evaluate_motion` returns."""
