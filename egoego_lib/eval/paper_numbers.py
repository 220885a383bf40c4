"""The paper's reported numbers, as data for result tables: ``PAPER[table][method][metric]``.

Units as the paper: O_head unitless, T_head / MPJPE / FS in mm, Accel in mm/frame² (see
``reference/EGOEGO_OFFICIAL.md`` sections 7, 13, 14). Tables 1, 2, 4 and 5 are keyed
``"<dataset>/<metric>"`` (datasets ARES, Kinpoly-MoCap, GIMO); Table 3 (AMASS only) by metric.
"""

from __future__ import annotations

from typing import Final

PAPER: Final[dict[str, dict[str, dict[str, float]]]] = {
    "table3": {
        # AMASS (HuMoR test split), full body from the ground-truth head, first 120 frames per sequence.
        "AvatarPoser": {"O_head": 0.19, "T_head": 28.6, "MPJPE": 124.7, "Accel": 16.1, "FS": 18.8},
        "Kinpoly-Head": {"O_head": 0.19, "T_head": 87.8, "MPJPE": 110.9, "Accel": 11.4, "FS": 11.2},
        "EgoEgo": {"O_head": 0.04, "T_head": 36.7, "MPJPE": 109.0, "Accel": 10.5, "FS": 4.4},
    },
}
"""Table 3's EgoEgo row is the best of 200 samples by MPJPE against the ground truth (an oracle)."""

PAPER["table2"] = {
    # Head pose on the test sets: DROID-SLAM (rotated onto the GT first head pose) vs EgoEgo's hybrid.
    "DROID-SLAM": {
        "ARES/O_head": 0.62,
        "ARES/T_head": 411.3,
        "Kinpoly-MoCap/O_head": 0.55,
        "Kinpoly-MoCap/T_head": 1290.8,
        "GIMO/O_head": 0.67,
        "GIMO/T_head": 865.4,
    },
    "EgoEgo": {
        "ARES/O_head": 0.23,
        "ARES/T_head": 176.5,
        "Kinpoly-MoCap/O_head": 0.58,
        "Kinpoly-MoCap/T_head": 487.8,
        "GIMO/O_head": 0.68,
        "GIMO/T_head": 304.7,
    },
}
PAPER["table4"] = {
    # Head-pose ablation: S = HeadNet's scale, G = GravityNet; the full model adds HeadNet's rotations.
    "SLAM": {
        "ARES/O_head": 0.62,
        "ARES/T_head": 411.33,
        "Kinpoly-MoCap/O_head": 0.55,
        "Kinpoly-MoCap/T_head": 1290.82,
        "GIMO/O_head": 0.67,
        "GIMO/T_head": 865.41,
    },
    "SLAM+S": {
        "ARES/O_head": 0.62,
        "ARES/T_head": 325.95,
        "Kinpoly-MoCap/O_head": 0.55,
        "Kinpoly-MoCap/T_head": 643.45,
        "GIMO/O_head": 0.67,
        "GIMO/T_head": 569.48,
    },
    "SLAM+S+G": {
        "ARES/O_head": 0.62,
        "ARES/T_head": 176.54,
        "Kinpoly-MoCap/O_head": 0.55,
        "Kinpoly-MoCap/T_head": 487.77,
        "GIMO/O_head": 0.67,
        "GIMO/T_head": 304.74,
    },
    "Full model": {
        "ARES/O_head": 0.23,
        "ARES/T_head": 176.54,
        "Kinpoly-MoCap/O_head": 0.58,
        "Kinpoly-MoCap/T_head": 487.77,
        "GIMO/O_head": 0.68,
        "GIMO/T_head": 304.74,
    },
}
"""Tables 2 and 4 are keyed ``"<dataset>/<metric>"`` (O_head unitless, T_head mm)."""


def _per_dataset(**rows: tuple[float, ...]) -> dict[str, float]:
    """``ARES=(O_head, T_head, MPJPE, Accel, FS), ...`` -> ``{"ARES/O_head": .., ...}`` (a dataset name with a
    hyphen is passed with an underscore: ``Kinpoly_MoCap``)."""
    metrics = ("O_head", "T_head", "MPJPE", "Accel", "FS")
    return {
        f"{d.replace('_', '-')}/{m}": v
        for d, vals in rows.items()
        for m, v in zip(metrics, vals, strict=True)
    }


PAPER["table1"] = {
    # Full pipeline from egocentric video (O_head, T_head mm, MPJPE mm, Accel, FS mm).
    "PoseReg": _per_dataset(
        ARES=(0.77, 354.7, 147.7, 127.6, 87.1),
        Kinpoly_MoCap=(1.05, 1943.9, 160.4, 61.8, 10.8),
        GIMO=(1.51, 1528.6, 189.3, 71.5, 14.2),
    ),
    "Kinpoly-OF": _per_dataset(
        ARES=(0.62, 323.4, 141.6, 7.3, 4.2),
        Kinpoly_MoCap=(1.33, 2475.5, 230.5, 16.4, 15.8),
        GIMO=(1.52, 1739.3, 404.2, 21.9, 14.4),
    ),
    "EgoEgo": _per_dataset(
        ARES=(0.20, 148.0, 121.1, 6.2, 2.7),
        Kinpoly_MoCap=(0.58, 505.1, 125.9, 8.0, 1.6),
        GIMO=(0.67, 356.8, 152.1, 10.4, 1.9),
    ),
}
PAPER["table5"] = {
    # EgoEgo from its estimated head (EE) vs from the ground-truth head (EE w/ GT).
    "EgoEgo": dict(PAPER["table1"]["EgoEgo"]),
    "EgoEgo w/ GT head": _per_dataset(
        ARES=(0.04, 29.1, 105.6, 6.3, 3.0),
        Kinpoly_MoCap=(0.03, 60.7, 76.0, 7.2, 2.5),
        GIMO=(0.06, 66.0, 125.7, 10.2, 1.7),
    ),
}

RELEASE_DEMO: Final[dict[str, float]] = {
    # DROID-SLAM on the official release's demo sequence against its ground truth (EGOEGO_OFFICIAL.md, sec. 6).
    "slam_ate_cm": 4.6,
    "slam_scale_m_per_unit": 1.97,
    "quaternion_residual_deg_as_wxyz": 7.0,
}
"""Not the paper's tables: what the release's demo files show (SLAM ATE after Sim(3), SLAM scale, and the
residual rotation when the shipped quaternions are read as wxyz, the likely misreading)."""

PAPER_NOTES: Final[dict[str, str]] = {
    "table1": "Full pipeline from egocentric video on ARES, Kinpoly-MoCap and GIMO.",
    "table5": "EgoEgo (EE) vs EgoEgo from the ground-truth head (EE w/ GT); the test sets of Table 1.",
    "table3": "AMASS HuMoR test, GT head -> body, first 120 frames; EgoEgo = best of 200 samples (oracle by MPJPE).",
    "table2": "Head pose, test sets; DROID-SLAM rotated onto the GT first head pose; EgoEgo = hybrid (release: GT first head pose and GT yaw at test time).",
    "table4": "Head-pose ablation, T_head mm / O_head; S = HeadNet scale, G = GravityNet; full = + HeadNet rotations.",
}
