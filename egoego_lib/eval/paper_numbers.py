"""The paper's reported numbers, as data for result tables: ``PAPER[table][method][metric]``.

Units as the paper: O_head unitless, T_head / MPJPE / FS in mm, Accel in mm/frame² (see
``reference/EGOEGO_OFFICIAL.md`` sections 7, 13, 14). Other tables are added by the issues that
reproduce them.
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

PAPER_NOTES: Final[dict[str, str]] = {
    "table3": "AMASS HuMoR test, GT head -> body, first 120 frames; EgoEgo = best of 200 samples (oracle by MPJPE).",
}
