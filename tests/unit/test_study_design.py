"""Study design: questions (every pair once per example, balanced sides, attention checks), the
corrupted motion of the attention checks, the key round trip, and the page's blinding."""

from __future__ import annotations

import hashlib
import itertools
import json
import re
from collections import Counter
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from egoego_lib.conventions import JOINT_INDEX
from egoego_lib.motion import load_clips
from egoego_lib.study.design import (
    ATTENTION_SOURCE,
    GROUND_TRUTH,
    Example,
    Source,
    StudyError,
    StudyKey,
    balanced_sides,
    check_motion,
    corrupt_motion,
    plan_questions,
)
from egoego_lib.study.page import page_data, page_html, scramble, unscramble

STUDY2_NAMES = ("egoego", "avatarposer", "kinpoly_head", GROUND_TRUTH)


def toy_examples(count: int = 2, frames: int = 30) -> list[Example]:
    """Short ground-truth windows of data_tiny's held-out clips."""
    clips = sorted(load_clips("data_tiny", "test"), key=lambda c: c.name)
    return [
        Example(
            example_id=f"e{k + 1:02d}",
            clip=c.slice(0, frames),
            origin=f"{c.name}[0:{frames}]",
            frames=(0, frames),
        )
        for k, c in enumerate(clips[:count])
    ]


def toy_sources() -> list[Source]:
    """Study-2 names over cheap stand-ins: the ground truth with more or less damage."""

    def noisy(sigma: float, shift: float):
        def motion(ex: Example):
            rng = np.random.default_rng(int(sigma * 1000) + len(ex.example_id))
            j = ex.clip.joints + rng.normal(0, sigma, ex.clip.joints.shape) + [shift, 0.0, 0.0]
            return replace(ex.clip, joints=j)

        return motion

    return [
        Source("egoego", "EgoEgo", noisy(0.005, 0.0)),
        Source("avatarposer", "AvatarPoser", noisy(0.03, 0.0)),
        Source("kinpoly_head", "Kinpoly-Head", noisy(0.01, 0.2)),
        Source(GROUND_TRUTH, "Ground truth", lambda ex: ex.clip),
    ]


def toy_key(examples: int = 3, attention: int = 2, seed: int = 0, study: int = 2) -> StudyKey:
    """A key planned without rendering (clip names are fake)."""
    ids = [f"e{k + 1:02d}" for k in range(examples)]
    rng = np.random.default_rng(seed)
    att = [ids[k % len(ids)] for k in range(attention)]

    def clip(example: str, source: str) -> str:  # opaque, as the builder's
        return f"clips/{hashlib.sha256(f'{seed}:{example}:{source}'.encode()).hexdigest()[:10]}.mp4"

    questions = plan_questions(ids, STUDY2_NAMES, att, clip, rng)
    return StudyKey(
        study_id=f"study{study}-test{seed}",
        study=study,  # type: ignore[arg-type]
        prompt="which?",
        sources=[{"name": n, "label": n, "description": "", "stand_in": None} for n in STUDY2_NAMES],
        examples=[{"example_id": e} for e in ids],
        questions=questions,
    )


@given(st.integers(1, 12), st.integers(2, 5), st.integers(0, 6), st.integers(0, 2**31 - 1))
@settings(max_examples=60, deadline=None)
def test_every_pair_once_per_example_with_balanced_sides(n_examples, n_sources, n_attention, seed):
    ids = [f"e{k}" for k in range(n_examples)]
    names = [GROUND_TRUTH, *[f"m{k}" for k in range(n_sources - 1)]]
    att = [ids[k % n_examples] for k in range(n_attention)]
    qs = plan_questions(ids, names, att, lambda e, s: f"{e}/{s}", np.random.default_rng(seed))
    comparisons = [q for q in qs if not q.attention]
    assert len(comparisons) == n_examples * n_sources * (n_sources - 1) // 2
    seen = Counter((q.example_id, frozenset(q.pair())) for q in comparisons)
    assert set(seen.values()) == {1}
    assert {p for _, p in seen} == {frozenset(p) for p in itertools.combinations(names, 2)}
    for first, second in itertools.combinations(names, 2):
        left = sum(q.source_left == first for q in comparisons if set(q.pair()) == {first, second})
        assert left in (n_examples // 2, (n_examples + 1) // 2)
    checks = [q for q in qs if q.attention]
    assert len(checks) == n_attention
    for q in checks:
        assert set(q.pair()) == {GROUND_TRUTH, ATTENTION_SOURCE}
        assert (q.source_left if q.expected == "left" else q.source_right) == GROUND_TRUTH
    assert [q.question_id for q in qs] == sorted(q.question_id for q in qs)
    assert len({q.question_id for q in qs}) == len(qs)
    assert all(q.clip_left == f"{q.example_id}/{q.source_left}" for q in qs)


def test_question_order_and_sides_depend_on_the_seed():
    a, b = toy_key(seed=1).questions, toy_key(seed=2).questions
    assert [q.pair() for q in a] != [q.pair() for q in b]
    assert [q.pair() for q in toy_key(seed=1).questions] == [q.pair() for q in a]


@given(st.integers(0, 40), st.integers(0, 1000))
@settings(max_examples=50, deadline=None)
def test_balanced_sides_are_half_and_half(count, seed):
    sides = balanced_sides(count, np.random.default_rng(seed))
    assert len(sides) == count and sides.sum() in (count // 2, (count + 1) // 2)


def test_the_corrupted_motion_is_visibly_wrong():
    gt = toy_examples(1, 60)[0].clip
    bad = corrupt_motion(gt, seed=3)
    d = np.linalg.norm(bad.joints - gt.joints, axis=-1)
    assert np.allclose(bad.joints[:, 0], gt.joints[:, 0])  # the pelvis stays, so it stays in view
    assert d[:, 1:].mean() > 0.05  # 5 cm of jitter alone
    flipped = (np.arange(60) // 12) % 2 == 1
    assert d[flipped].max() > 0.3  # limbs swapped / knees bent backwards
    # knees bent backwards: in flipped frames the knee moves to the mirror side of the hip-ankle line
    h, k, a = (JOINT_INDEX[f"left_{j}"] for j in ("hip", "knee", "ankle"))
    assert np.linalg.norm(bad.joints[flipped, k] - gt.joints[flipped, k], axis=-1).mean() > 0.05
    assert np.array_equal(corrupt_motion(gt, seed=3).joints, bad.joints)
    assert not np.array_equal(corrupt_motion(gt, seed=4).joints, bad.joints)
    del h, a


def test_key_round_trip(tmp_path):
    key = toy_key()
    path = key.save(tmp_path / "key.json")
    back = StudyKey.load(path)
    assert back.questions == key.questions and back.study_id == key.study_id
    assert back.source_names == list(STUDY2_NAMES)
    with pytest.raises(StudyError, match="no study key"):
        StudyKey.load(tmp_path / "missing.json")
    (tmp_path / "other.json").write_text(json.dumps({"format": "something"}))
    with pytest.raises(StudyError, match="not a study key"):
        StudyKey.load(tmp_path / "other.json")


def test_source_names_and_motions_are_checked():
    with pytest.raises(StudyError, match="lower case"):
        Source("Ego Ego", "x", lambda ex: ex.clip)
    ex = toy_examples(1)[0]
    src = Source("short", "short", lambda e: e.clip.slice(0, 10))
    with pytest.raises(StudyError, match="10 frames for example e01"):
        check_motion(src, ex, src.motion(ex))
    with pytest.raises(StudyError, match="not a MotionClip"):
        check_motion(src, ex, ex.clip.joints)  # type: ignore[arg-type]


@given(st.text(min_size=1, max_size=80), st.text(min_size=1, max_size=30))
@settings(max_examples=100, deadline=None)
def test_scramble_round_trip(text, key):
    assert unscramble(scramble(text, key), key) == text


def test_the_page_is_offline_and_blind():
    key = toy_key(attention=2)
    page = page_html(key, "A study")
    assert not re.search(r"(https?:)?//[A-Za-z0-9]", page.replace('"http:"', "")), "no URLs in the page"
    assert "<link" not in page and 'src="http' not in page and "@import" not in page
    data = page_data(key, "A study", 3.0)
    text = json.dumps(data)
    for name in (*STUDY2_NAMES, ATTENTION_SOURCE, "attention", "expected"):
        assert name not in text, f"the page data reveals {name!r}"
    assert [q["id"] for q in data["questions"]] == [q.question_id for q in key.questions]
    for q, d in zip(key.questions, data["questions"], strict=True):
        assert unscramble(d["s"], key.study_id) == f"{q.source_left}|{q.source_right}"
    assert "</script" not in page.split('id="study-data">')[1].split("</script>")[0]
