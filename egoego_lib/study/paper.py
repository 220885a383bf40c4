"""The paper's human perceptual studies (Sec. 4.6, Fig. "Results of human perceptual studies"), as data.

Each study: 10 examples x 4 sources (EgoEgo, two baselines, ground truth) -> 60 two-alternative
questions, each answered by 20 Amazon Mechanical Turk workers (``reference/EGOEGO_OFFICIAL.md``
section 14). Reported: share of answers preferring EgoEgo in a pair.
"""

from __future__ import annotations

from typing import Final

PAPER_HUMAN_STUDY: Final[dict[int, dict]] = {
    1: {
        "title": "(a) full body from egocentric video",
        "rows": [
            ("egoego", "posereg", 0.98),
            ("egoego", "kinpoly_of", 0.69),
            ("egoego", "ground_truth", 0.34),
        ],
    },
    2: {
        "title": "(b) full body from head pose",
        "rows": [("egoego", "avatarposer", 0.88), ("egoego", "kinpoly_head", 0.79)],
    },
}
"""Study -> title and (first, second, share of answers preferring the first)."""
PAPER_DESIGN: Final[dict[str, int]] = {
    "examples": 10,
    "sources": 4,
    "questions": 60,
    "raters_per_question": 20,
}
PAPER_NOTE: Final[str] = (
    "Paper Sec. 4.6 (the figure itself is not in the source, only these percentages). The text says EgoEgo "
    "'is preferred by 98% and 69% ... when compared to the baselines' (88% and 79% from head pose) without "
    "naming which is which; they are assigned here in the order the paper lists the baselines (Table 1: "
    "PoseReg, Kinpoly-OF; Table 3: AvatarPoser, Kinpoly-Head), which also matches their metrics (PoseReg's "
    "and AvatarPoser's motions are the less smooth). EgoEgo vs ground truth is reported for study 1 only (34%)."
)
