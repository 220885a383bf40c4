"""Merging reconstructions into one track: ownership, gap filling, segments, and the sanity checks."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from egoego_lib.geometry import axis_angle_to_matrix, make_transform
from egoego_lib.slam import QualityConfig, SlamError, SlamQualityWarning, SlamResult
from egoego_lib.slam.postprocess import assemble, build_result, find_jumps


def walk(n: int, step: float = 0.02) -> np.ndarray:
    """A smooth forward walk with a slow turn (camera poses)."""
    i = np.arange(n)
    R = axis_angle_to_matrix(np.stack([np.zeros(n), 0.01 * i, np.zeros(n)], axis=1))
    return make_transform(R, np.stack([step * i, 0.1 * np.sin(0.1 * i), np.zeros(n)], axis=1))


def only(T: np.ndarray, frames) -> np.ndarray:
    out = np.full_like(T, np.nan)
    out[frames] = T[frames]
    return out


def test_frames_come_from_the_largest_model_and_short_gaps_are_filled():
    n = 60
    big = only(walk(n), [*range(0, 20), *range(23, 40)])  # 3-frame gap: filled
    small = only(walk(n) * 1.0, range(30, 60))  # overlaps 30-39, owns 40-59
    small[:, :3, 3] *= 5.0  # another gauge
    T, registered, interpolated, segment, segments, order = assemble([small, big], QualityConfig(max_gap=5))
    assert order == [1, 0]  # big (37 frames) first
    assert registered.sum() == 57 and np.flatnonzero(interpolated).tolist() == [20, 21, 22]
    np.testing.assert_allclose(T[registered][:37], walk(n)[registered][:37], atol=1e-9)  # overlap from big
    np.testing.assert_allclose(T[20:23], walk(n)[20:23], atol=3e-3)  # interpolated: close to the smooth walk
    np.testing.assert_allclose(T[40:, :3, 3], 5.0 * walk(n)[40:, :3, 3])
    assert [(s.start, s.stop, s.gauge, s.registered) for s in segments] == [(0, 40, 0, 37), (40, 60, 1, 20)]
    assert (segment[:40] == 0).all() and (segment[40:] == 1).all()


def test_long_gaps_split_segments_and_tiny_models_are_dropped():
    n = 50
    a = only(walk(n), [*range(0, 15), *range(25, 50)])  # 10-frame gap: not filled
    tiny = only(walk(n), range(16, 19))
    _, registered, interpolated, segment, segments, order = assemble([a, tiny], QualityConfig(max_gap=5))
    assert order == [0] and not interpolated.any() and registered.sum() == 40
    assert [(s.start, s.stop) for s in segments] == [(25, 50), (0, 15)]
    assert (segment[15:25] == -1).all()


def test_a_gap_containing_another_gauge_is_not_bridged():
    n = 30
    a = only(walk(n), [*range(0, 10), *range(14, 30)])
    b = only(walk(n), range(5, 12))  # registers 10-11 inside a's gap (and 5-9, owned by a)
    _, _, interpolated, segment, segments, _ = assemble([a, b], QualityConfig(max_gap=5, min_model_frames=2))
    assert not interpolated.any()
    assert segment[10] != segment[9] and len(segments) == 3


def _result(T: np.ndarray, quality: QualityConfig, reproj: float | None = None) -> SlamResult:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SlamQualityWarning)
        result, _ = build_result([T], "test", 30.0, quality, reproj)
    return result


def test_a_clean_track_passes_without_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error", SlamQualityWarning)
        result, _ = build_result([walk(80)], "test", 30.0, QualityConfig(), 0.4)
    assert result.warnings == () and result.registered.all() and len(result.segments) == 1
    traj = result.trajectory()
    assert traj.frame == "slam" and not traj.scale_known


def test_nothing_registered_raises():
    with pytest.raises(SlamError, match="no frame could be registered"):
        build_result([np.full((10, 4, 4), np.nan)], "test", 30.0, QualityConfig())
    with pytest.raises(SlamError, match="no frame could be registered"):
        build_result([], "test", 30.0, QualityConfig())


def test_degraded_results_warn_with_what_is_wrong_and_strict_raises():
    T = only(walk(100), [*range(0, 40), *range(60, 100)])
    with pytest.warns(SlamQualityWarning) as rec:
        result, _ = build_result(
            [T], "test", 30.0, QualityConfig(min_registered_fraction=0.9), reprojection_px=3.0
        )
    text = " | ".join(str(w.message) for w in rec)
    assert "only 80 of 100 frames" in text and "2 segments" in text and "reprojection error 3.00 px" in text
    assert len(result.warnings) == 3
    with pytest.raises(SlamError, match="strict"):
        build_result([T], "test", 30.0, QualityConfig(min_registered_fraction=0.9, strict=True))


def test_position_and_rotation_jumps_are_found():
    T = walk(60)
    T[30:, :3, 3] += np.array([1.0, 0.0, 0.0])  # a 1 m jump after frame 29 on a 1.2 m walk
    T[45:, :3, :3] = T[45:, :3, :3] @ axis_angle_to_matrix(np.array([0.0, 0.0, np.radians(40.0)]))
    found = find_jumps(T, np.zeros(60, int), QualityConfig())
    assert any("position jumps after frames [29]" in f for f in found)
    assert any("rotation jumps after frames [44]" in f for f in found)
    assert find_jumps(walk(60), np.zeros(60, int), QualityConfig()) == []
    result = _result(T, QualityConfig())
    assert any("jumps" in w for w in result.warnings)


def test_result_files_round_trip(tmp_path):
    result = _result(only(walk(30), [*range(0, 12), *range(14, 30)]), QualityConfig())
    back = SlamResult.load(result.save(tmp_path / "r.npz"))
    np.testing.assert_array_equal(back.interpolated, result.interpolated)
    np.testing.assert_allclose(back.T_slam_cam, result.T_slam_cam)
    assert back.segments == result.segments and back.backend == "test"


def test_frames_that_see_few_points_are_dropped_or_reported():
    counts = np.full(40, 80)
    counts[[5, 6]] = 3
    with pytest.warns(
        SlamQualityWarning, match=r"2 frames saw fewer than 10 3D points and were dropped .*\[5, 6\]"
    ):
        result, _ = build_result([walk(40)], "test", 30.0, QualityConfig(), None, [counts])
    assert not result.registered[5:7].any() and result.interpolated[5:7].all() and len(result.segments) == 1
    keep = QualityConfig(drop_weak_frames=False)
    with pytest.warns(
        SlamQualityWarning, match=r"2 registered frames see fewer than 10 3D points \(frames \[5, 6\]\)"
    ):
        result, _ = build_result([walk(40)], "test", 30.0, keep, None, [counts])
    assert result.registered.all() and result.diagnostics["points_per_frame"][5] == 3
    with pytest.raises(SlamError, match="every registered frame"):
        build_result([walk(40)], "test", 30.0, QualityConfig(), None, [np.zeros(40)])
