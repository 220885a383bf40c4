"""The design of a human perceptual study (paper Sec. 4.6): examples, sources, questions and the key.

Each *example* is one ground-truth motion (study 2: a held-out mocap window; study 1: an ARES test
sequence with its ego video). Each *source* turns an example into a motion (EgoEgo, a baseline, or
the ground truth itself). Every unordered pair of sources is asked about once per example, as a
two-alternative forced choice: 10 examples x C(4, 2) = 60 questions in the paper's design. Added
*attention checks* pit the ground truth against a visibly corrupted copy of it
(:func:`corrupt_motion`); their expected answer is in the key.

Left/right is balanced and randomized: over the examples, each pair's first source is on the left
exactly half of the time (one more when the count is odd), in a seeded random order. The *key*
(``key.json``, :class:`StudyKey`) records every question's example, sources, sides and clip files;
it is for the researcher and is never shown to a rater.
"""

from __future__ import annotations

import itertools
import json
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np

from egoego_lib.atomic import write_json_atomic
from egoego_lib.conventions import JOINT_INDEX
from egoego_lib.motion.clip import MotionClip

StudyNumber = Literal[1, 2]
CSV_COLUMNS: tuple[str, ...] = (
    "rater_id",
    "study",
    "question_id",
    "example_id",
    "source_left",
    "source_right",
    "choice",
)
"""The columns of a response CSV, in order (``choice`` is ``left`` or ``right``)."""
CHOICES: tuple[str, ...] = ("left", "right")
GROUND_TRUTH = "ground_truth"
EGOEGO = "egoego"
ATTENTION_SOURCE = "corrupted_ground_truth"
"""The source name of the corrupted motion in attention checks (it is not a compared source)."""
SOURCE_LABELS: Mapping[str, str] = {
    EGOEGO: "EgoEgo",
    GROUND_TRUTH: "Ground truth",
    "avatarposer": "AvatarPoser",
    "kinpoly_head": "Kinpoly-Head",
    "posereg": "PoseReg",
    "kinpoly_of": "Kinpoly-OF",
    ATTENTION_SOURCE: "Corrupted ground truth",
}
"""What tables and charts call the sources of the two studies."""
PROMPTS: Mapping[int, str] = {
    1: "Watch the first-person video and the two motions. Which motion is more plausible for the person "
    "wearing the camera?",
    2: "Which of the two motions looks more natural and realistic?",
}
"""The paper's questions (Sec. 4.6): study 1 from ego video, study 2 from head pose."""
_NAME = re.compile(r"^[a-z][a-z0-9_]{0,39}$")


class StudyError(ValueError):
    """A study cannot be built or read as asked; the message says what is missing and what to do."""


@dataclass(frozen=True, eq=False)
class Example:
    """One ground-truth motion the sources are asked to reproduce."""

    example_id: str
    """``e01``, ``e02``, ... (what the key and the CSV call it)."""
    clip: MotionClip
    """The ground truth, the frames shown."""
    origin: str
    """Where it came from, e.g. ``humanoid3d_run[0:60]`` or an ARES sequence id."""
    video: Path | None = None
    """Study 1: the ego video of the sequence (the whole file; ``frames`` says which part)."""
    frames: tuple[int, int] = (0, 0)
    """``[start, stop)`` of the source clip / the ego video that this example covers."""
    sequence: Path | None = None
    """Study 1: the ARES sequence folder (camera.json, motion.npz, ...) a video method may read."""

    @property
    def num_frames(self) -> int:
        return self.clip.num_frames


@dataclass(frozen=True, eq=False)
class Source:
    """A name and a function example -> motion. Pluggable: study 1's video methods are sources too."""

    name: str
    """Identifier in the key and the CSV: lower case, digits and ``_`` (e.g. ``egoego``)."""
    label: str
    """What charts and tables call it (e.g. ``EgoEgo``)."""
    motion: Callable[[Example], MotionClip]
    """The motion of an example; must have the example's number of frames."""
    description: str = ""
    """How the motion is made (model, run, sampler, seed)."""
    stand_in: str | None = None
    """If this source stands in for a method that is not available yet: what it stands in for and how."""

    def __post_init__(self) -> None:
        if not _NAME.match(self.name):
            raise StudyError(f"source name {self.name!r}: use lower case letters, digits and '_' (<= 40)")

    def info(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "label": self.label,
            "description": self.description,
            "stand_in": self.stand_in,
        }


@dataclass(frozen=True)
class Question:
    """One two-alternative question of the key."""

    question_id: str
    example_id: str
    source_left: str
    source_right: str
    clip_left: str
    """Path of the left clip relative to the rater folder (opaque name)."""
    clip_right: str
    video: str | None = None
    """Study 1: the ego video, relative to the rater folder."""
    attention: bool = False
    expected: str | None = None
    """Attention checks: the side of the ground truth (``left`` or ``right``)."""

    def pair(self) -> tuple[str, str]:
        return self.source_left, self.source_right


@dataclass(frozen=True)
class StudyKey:
    """Everything needed to score answers: written as ``key.json`` beside the rater folder."""

    study_id: str
    study: StudyNumber
    prompt: str
    sources: list[dict[str, Any]]
    """:meth:`Source.info` of every compared source, in the study's order (EgoEgo first)."""
    examples: list[dict[str, Any]]
    questions: list[Question]
    config: dict[str, Any] = field(default_factory=dict)
    provenance: dict[str, Any] = field(default_factory=dict)

    @property
    def source_names(self) -> list[str]:
        return [s["name"] for s in self.sources]

    @property
    def by_id(self) -> dict[str, Question]:
        return {q.question_id: q for q in self.questions}

    @property
    def stand_ins(self) -> dict[str, str]:
        return {s["name"]: s["stand_in"] for s in self.sources if s.get("stand_in")}

    def to_json(self) -> dict[str, Any]:
        return {
            "format": "egoego-study-key/1",
            **{k: v for k, v in asdict(self).items() if k != "questions"},
            "questions": [asdict(q) for q in self.questions],
        }

    def save(self, path: str | Path) -> Path:
        return write_json_atomic(path, self.to_json())

    @classmethod
    def load(cls, path: str | Path) -> StudyKey:
        path = Path(path)
        if not path.is_file():
            raise StudyError(f"{path}: no study key; build the study first (egoego study build --out DIR)")
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, ValueError) as e:
            raise StudyError(
                f"{path}: unreadable study key ({type(e).__name__}: {e}); pass the key.json that "
                "`egoego study build` wrote"
            ) from None
        if not isinstance(data, dict) or data.get("format") != "egoego-study-key/1":
            data = data if isinstance(data, dict) else {}
            raise StudyError(f"{path}: not a study key (format {data.get('format')!r})")
        try:
            questions = [Question(**q) for q in data["questions"]]
            return cls(
                study_id=data["study_id"],
                study=data["study"],
                prompt=data["prompt"],
                sources=data["sources"],
                examples=data["examples"],
                questions=questions,
                config=data.get("config", {}),
                provenance=data.get("provenance", {}),
            )
        except (KeyError, TypeError) as e:
            raise StudyError(f"{path}: malformed study key ({e})") from e


def source_pairs(names: Sequence[str]) -> list[tuple[str, str]]:
    """Every unordered pair, oriented by the sources' order (so EgoEgo, listed first, is first)."""
    return list(itertools.combinations(names, 2))


def balanced_sides(count: int, rng: np.random.Generator) -> np.ndarray:
    """``count`` booleans, "first source on the left", half True (rounded at random), shuffled."""
    sides = np.arange(count) < count // 2 + (rng.random() < 0.5 if count % 2 else 0)
    return rng.permutation(sides)


def plan_questions(
    example_ids: Sequence[str],
    source_names: Sequence[str],
    attention_examples: Sequence[str],
    clip_name: Callable[[str, str], str],
    rng: np.random.Generator,
    videos: Mapping[str, str] | None = None,
) -> list[Question]:
    """The questions of a study, in a random order, ids ``q01``, ``q02``, ... in that order.

    ``clip_name(example_id, source)`` is the clip file of a source's motion for an example;
    ``attention_examples`` get one attention check each (ground truth against :data:`ATTENTION_SOURCE`).
    """
    if len(set(source_names)) != len(source_names) or len(source_names) < 2:
        raise StudyError(f"need at least two distinct sources, got {list(source_names)}")
    drafts: list[tuple[str, str, str, bool]] = []  # example, left, right, attention
    for first, second in source_pairs(source_names):
        for ex, first_left in zip(example_ids, balanced_sides(len(example_ids), rng), strict=True):
            drafts.append((ex, first, second, False) if first_left else (ex, second, first, False))
    for ex, gt_left in zip(attention_examples, balanced_sides(len(attention_examples), rng), strict=True):
        pair = (GROUND_TRUTH, ATTENTION_SOURCE)
        drafts.append((ex, *(pair if gt_left else pair[::-1]), True))
    order = rng.permutation(len(drafts))
    width = max(2, len(str(len(drafts))))
    questions = []
    for k, i in enumerate(order):
        ex, left, right, attention = drafts[i]
        questions.append(
            Question(
                question_id=f"q{k + 1:0{width}d}",
                example_id=ex,
                source_left=left,
                source_right=right,
                clip_left=clip_name(ex, left),
                clip_right=clip_name(ex, right),
                video=(videos or {}).get(ex),
                attention=attention,
                expected=("left" if left == GROUND_TRUTH else "right") if attention else None,
            )
        )
    return questions


_SWAPPED_LIMBS = {"knee": "hip", "ankle": "hip", "foot": "hip", "elbow": "shoulder", "wrist": "shoulder"}
"""Joints whose left and right sides :func:`corrupt_motion` swaps, and the joint their offset is taken from."""


def corrupt_motion(
    clip: MotionClip, seed: int = 0, jitter: float = 0.05, flip_seconds: float = 0.4
) -> MotionClip:
    """The ground truth made visibly wrong, for attention checks: every joint but the pelvis jitters
    (Gaussian, ``jitter`` metres per frame) and, in every other ``flip_seconds`` block, the left and
    right lower legs and forearms swap sides (each limb's offset from its hip / shoulder is moved to the
    other side) and both knees bend backwards, so the limbs jump and break. Rotations are kept (the
    study renders joints, plus the head's rotation as a gaze tick)."""
    rng = np.random.default_rng(seed)
    joints = clip.joints.astype(np.float64).copy()
    T = len(joints)
    block = max(1, round(flip_seconds * clip.fps))
    flipped = (np.arange(T) // block) % 2 == 1
    original = joints.copy()
    for joint, root in _SWAPPED_LIMBS.items():
        a, b = JOINT_INDEX[f"left_{joint}"], JOINT_INDEX[f"right_{joint}"]
        ra, rb = JOINT_INDEX[f"left_{root}"], JOINT_INDEX[f"right_{root}"]
        joints[flipped, a] = original[flipped, ra] + original[flipped, b] - original[flipped, rb]
        joints[flipped, b] = original[flipped, rb] + original[flipped, a] - original[flipped, ra]
    for side in ("left", "right"):  # and the knees bend backwards: mirrored across the hip-ankle line
        h, k, a = (JOINT_INDEX[f"{side}_{j}"] for j in ("hip", "knee", "ankle"))
        u = joints[flipped, a] - joints[flipped, h]
        u /= np.maximum(np.linalg.norm(u, axis=-1, keepdims=True), 1e-9)
        d = joints[flipped, k] - joints[flipped, h]
        joints[flipped, k] = joints[flipped, h] + 2 * (d * u).sum(-1, keepdims=True) * u - d
    noise = rng.normal(0.0, jitter, size=joints.shape)
    noise[:, 0] = 0.0
    joints += noise
    return replace(clip, joints=joints, name=f"{clip.name} (corrupted for an attention check)")


def check_motion(source: Source, example: Example, clip: MotionClip) -> MotionClip:
    """A source's motion for an example, checked: a :class:`MotionClip` with the example's frame count."""
    if not isinstance(clip, MotionClip):
        raise StudyError(
            f"source {source.name}: returned {type(clip).__name__} for {example.example_id}, not a MotionClip"
        )
    if clip.num_frames != example.num_frames:
        raise StudyError(
            f"source {source.name}: {clip.num_frames} frames for example {example.example_id} "
            f"({example.origin}), expected {example.num_frames}"
        )
    return clip
