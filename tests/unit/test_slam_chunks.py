"""Long-video SLAM in chunks: the chunk layout, the similarity that joins two chunks, the merge, strides."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from egoego_lib.geometry import axis_angle_to_matrix, make_transform
from egoego_lib.geometry.rotations import random_rotations, relative_angle
from egoego_lib.geometry.transforms import Sim3
from egoego_lib.slam.chunks import (
    align_to_track,
    apply_sim3,
    chunk_ranges,
    expand_strided,
    merge_chunks,
)


def loop_walk(n: int) -> np.ndarray:
    """Camera poses walking a circle of 2 m radius at about 1 m/s (30 fps), head turning with the path."""
    i = np.arange(n)
    a = i / 30.0 / 2.0
    R = axis_angle_to_matrix(np.stack([np.zeros(n), np.zeros(n), a], axis=1))
    p = np.stack([2 * np.sin(a), 2 - 2 * np.cos(a), 1.6 + 0.02 * np.sin(i / 5.0)], axis=1)
    return make_transform(R, p)


def in_gauge(T: np.ndarray, S: Sim3) -> np.ndarray:
    return apply_sim3(S, T)


def only(T: np.ndarray, a: int, b: int) -> np.ndarray:
    out = np.full_like(T, np.nan)
    out[a:b] = T[a:b]
    return out


@pytest.mark.parametrize(
    ("n", "chunk", "overlap"), [(10, 600, 60), (1000, 300, 40), (1800, 600, 60), (601, 300, 30)]
)
def test_chunks_cover_every_frame_with_the_overlap_asked(n, chunk, overlap):
    ranges = chunk_ranges(n, chunk, overlap)
    assert ranges[0][0] == 0 and ranges[-1][1] == n
    for (a0, b0), (a1, _b1) in itertools.pairwise(ranges):
        assert b0 - a1 == overlap  # consecutive chunks share exactly `overlap` frames
        assert b0 - a0 == chunk
    assert all(b - a >= min(n, chunk // 2) for a, b in ranges)  # no short tail chunk
    assert all(b - a < chunk + chunk // 2 + overlap for a, b in ranges)


def test_chunk_layout_refuses_an_overlap_as_long_as_the_chunk():
    with pytest.raises(ValueError, match="overlap"):
        chunk_ranges(100, 20, 20)


def test_alignment_recovers_the_similarity_between_two_gauges():
    T = loop_walk(120)
    rng = np.random.default_rng(0)
    S = Sim3(0.37, random_rotations(1, rng)[0], np.array([3.0, -1.0, 0.5]))
    al = align_to_track(only(T, 0, 80), in_gauge(only(T, 60, 120), S.inverse()))
    assert al.sim3 is not None and al.common == 20 and al.reason == ""
    assert al.sim3.scale == pytest.approx(S.scale, rel=1e-9)
    np.testing.assert_allclose(al.sim3.R, S.R, atol=1e-9)
    np.testing.assert_allclose(al.sim3.t, S.t, atol=1e-9)


def test_alignment_is_refused_with_too_few_shared_frames_or_disagreeing_cameras():
    T = loop_walk(120)
    al = align_to_track(only(T, 0, 65), only(T, 60, 120))
    assert al.sim3 is None and "5 shared frames" in al.reason
    bad = only(T, 50, 120)
    bad[50:70, :3, 3] += np.random.default_rng(1).normal(0, 0.3, (20, 3))  # a chunk that went wrong
    al = align_to_track(only(T, 0, 70), bad)
    assert al.sim3 is None and ("residual" in al.reason or "do not fit" in al.reason)
    turned = only(T, 50, 120)
    wobble = np.random.default_rng(4).normal(size=(120, 3))
    wobble *= np.radians(10.0) / np.linalg.norm(wobble, axis=1, keepdims=True)
    turned[:, :3, :3] = turned[:, :3, :3] @ axis_angle_to_matrix(
        wobble
    )  # cameras 10 degrees off, centres right
    al = align_to_track(only(T, 0, 70), turned)
    assert al.sim3 is None and "rotation" in al.reason


def test_merged_chunks_give_the_whole_track_in_one_gauge():
    n = 900
    T = loop_walk(n)
    ranges = chunk_ranges(n, 300, 40)
    rng = np.random.default_rng(2)
    gauges = [
        Sim3(float(rng.uniform(0.2, 3)), random_rotations(1, rng)[0], rng.normal(size=3)) for _ in ranges
    ]
    chunks = [in_gauge(only(T, a, b), S) for (a, b), S in zip(ranges, gauges, strict=True)]
    models, into, alignments = merge_chunks(chunks, ranges)
    assert len(models) == 1 and into == [0] * len(ranges)
    assert all(al.sim3 is not None for al in alignments)
    back = in_gauge(models[0], gauges[0].inverse())  # the first chunk's gauge is the merged one
    np.testing.assert_allclose(back, T, atol=1e-8)


def test_the_overlap_switches_chunks_at_its_middle():
    n = 400
    T = loop_walk(n)
    ranges = chunk_ranges(n, 220, 40)
    assert ranges == [(0, 220), (180, 400)]
    second = only(T, 180, 400)
    signs = np.random.default_rng(3).choice([-1.0, 1.0], size=(40, 3))
    second[180:220, :3, 3] += 1e-4 * signs  # a tiny wobble only in the overlap: which chunk won shows
    models, _into, _al = merge_chunks([only(T, 0, 220), second], ranges)
    diff = np.abs(models[0][:, :3, 3] - T[:, :3, 3]).max(axis=1)
    assert (diff[:200] < 1e-6).all() and (diff[200:220] > 5e-5).all() and (diff[220:] < 1e-3).all()


def test_a_chunk_that_does_not_align_starts_a_new_gauge():
    n = 600
    T = loop_walk(n)
    ranges = chunk_ranges(n, 220, 40)
    chunks = [only(T, a, b) for a, b in ranges]
    chunks[1][180:220, :3, 3] += np.random.default_rng(5).normal(0, 1.0, (40, 3))  # lost where it met chunk 0
    models, into, alignments = merge_chunks(chunks, ranges)
    assert into == [0, 1, 1] and len(models) == 2
    assert alignments[1].sim3 is None and alignments[2].sim3 is not None
    finite = np.isfinite(models[1]).all(axis=(1, 2))
    assert finite[ranges[1][0] :].all() and not finite[: ranges[1][0]].any()


def test_strided_poses_are_interpolated_between_mapped_frames_only():
    n = 31
    T = loop_walk(n)
    frames = np.arange(0, n, 3)
    sub = T[frames].copy()
    sub[5] = np.nan  # SLAM lost mapped frame 15: frames 13-17 cannot be bridged from the stride alone
    full, filled = expand_strided(sub, frames, n)
    assert not filled[frames].any()
    assert np.isnan(full[13:18]).all()
    bridged = np.flatnonzero(filled)
    assert set(bridged) == set(range(n)) - set(frames) - set(range(13, 18))
    np.testing.assert_allclose(full[bridged, :3, 3], T[bridged, :3, 3], atol=2e-3)
    assert np.degrees(relative_angle(full[bridged, :3, :3], T[bridged, :3, :3])).max() < 0.1


def test_a_chunk_that_disagrees_a_little_is_joined_loosely_not_split():
    n = 600
    T = loop_walk(n)
    ranges = chunk_ranges(n, 220, 40)
    chunks = [only(T, a, b) for a, b in ranges]
    chunks[1][180:220, :3, 3] += np.random.default_rng(6).normal(0, 0.04, (40, 3))  # ~10 % of the overlap
    models, into, alignments = merge_chunks(chunks, ranges)
    assert into == [0, 0, 0] and len(models) == 1
    assert alignments[1].loose and alignments[1].reason.startswith("loose: residual")
    assert not alignments[2].loose and alignments[2].reason == ""
    strict = align_to_track(chunks[0], chunks[1])
    assert strict.sim3 is None  # the strict limits alone would have split the track here
