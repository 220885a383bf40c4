"""Stage-1 hybrid geometry: with perfect evidence (exact SLAM up to a similarity, true angular velocity,
true steps, true up vector) every protocol gives back the ground-truth head track; each row degrades in the
way its definition says; the bad-input paths say what was degraded."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from egoego_lib.conventions import HEAD
from egoego_lib.eval.metrics import evaluate_head_track
from egoego_lib.geometry import orthonormalize, random_rotations, relative_angle
from egoego_lib.geometry.gravity import yaw_rotation
from egoego_lib.pipeline.stage1 import (
    FACING,
    HEAD_FORWARD,
    HeadTrack,
    Stage1Evidence,
    _dead_reckoned,
    _integrate_from,
    facing_yaw,
    hybrid_tracks,
    level_prior_up,
    oracle_yaw,
    xy_yaw,
    yaw_aligned,
)
from egoego_lib.render.camera import T_HEAD_CAM, head_poses
from egoego_lib.slam import SimulatedSlam, SimulatedSlamConfig, up_in_slam
from egoego_lib.synth import procedural_walk
from egoego_lib.train.head_data import head_targets

CLIP = procedural_walk(100, speed=1.1, turn_rate_deg=25.0, seed=3)
GT_HEAD = head_poses(CLIP.joints, CLIP.rotations).astype(np.float64)
GT_HEAD[:, :3, :3] = orthonormalize(GT_HEAD[:, :3, :3])
GT_CAM = GT_HEAD @ T_HEAD_CAM


def perfect_evidence(seed: int = 0, **changes) -> tuple[Stage1Evidence, float]:
    """Evidence as a perfect HeadNet / GravityNet would give it, with an exact SLAM in a random gauge."""
    res = SimulatedSlam(SimulatedSlamConfig.exact()).run_from_poses(GT_CAM, seed=seed)
    omega, step, _ = head_targets(GT_HEAD[:, :3, :3], GT_CAM[:, :3, 3], 30.0)
    kw = dict(
        T_slam_cam=res.T_slam_cam,
        T_head_cam=np.asarray(T_HEAD_CAM),
        omega=omega,
        step=step,
        up_slam=up_in_slam(res.true_gauge),
        height_prior=float(CLIP.joints[0, HEAD, 2]),
    )
    kw.update(changes)
    return Stage1Evidence(**kw), res.true_gauge.scale


def metrics(track: HeadTrack) -> dict[str, float]:
    f = track.frames
    return evaluate_head_track(track.p, track.R, GT_HEAD[f, :3, 3], GT_HEAD[f, :3, :3])


@settings(max_examples=8, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_perfect_evidence_gives_the_ground_truth_in_the_official_protocol(seed):
    ev, units_per_metre = perfect_evidence(seed)
    assert ev.scale == pytest.approx(1.0 / units_per_metre, rel=1e-9)
    rows = hybrid_tracks(ev, "official", GT_HEAD)
    for name in ("slam+S", "slam+S+G", "full"):
        m = metrics(rows[name])
        assert m["T_head"] < 1.0 and m["O_head"] < 1e-4, (name, m)
    # SLAM units taken as metres: the track is off by the gauge scale, the rotations are still exact
    slam = metrics(rows["slam"])
    assert slam["O_head"] < 1e-4
    # every position is off by the gauge scale about the first one: T_head = |s - 1| x mean distance
    # from the first head position (up to the eye offset, which stays in metres)
    mean_dist_mm = 1000 * np.linalg.norm(GT_HEAD[:, :3, 3] - GT_HEAD[0, :3, 3], axis=1).mean()
    assert slam["T_head"] == pytest.approx(abs(units_per_metre - 1.0) * mean_dist_mm, rel=0.02, abs=2.0)


@settings(max_examples=8, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_perfect_evidence_gives_the_ground_truth_in_the_gt_free_protocol_up_to_yaw(seed):
    ev, _ = perfect_evidence(seed)
    rows = hybrid_tracks(ev, "gt_free")
    for name in ("slam+S+G", "full"):
        tr = rows[name]
        # the GT-free convention: level on gravity, first head facing -y, frame 0 at the height prior
        fwd = tr.R[0] @ HEAD_FORWARD
        assert np.degrees(np.arctan2(fwd[0], -fwd[1])) == pytest.approx(0.0, abs=1e-6)
        assert tr.p[0] == pytest.approx([0.0, 0.0, ev.height_prior], abs=1e-9)
        m = metrics(yaw_aligned(tr, GT_HEAD[:, :3, :3]))
        assert m["T_head"] < 1.0 and m["O_head"] < 1e-4, (name, m)
    # the level-first-frame prior misses the head's initial pitch and roll, gravity fixes it
    up_err = np.degrees(np.arccos(np.clip(level_prior_up(ev.T_slam_cam) @ ev.up_slam, -1, 1)))
    s = metrics(yaw_aligned(rows["slam+S"], GT_HEAD[:, :3, :3]))
    sg = metrics(yaw_aligned(rows["slam+S+G"], GT_HEAD[:, :3, :3]))
    assert up_err > 1.0 and s["O_head"] > sg["O_head"] and s["T_head"] > sg["T_head"]


def test_each_row_degrades_as_defined():
    ev, _ = perfect_evidence(1)
    # HeadNet's steps 20 % long: the scale is 20 % off, in every scaled row
    ev_long = perfect_evidence(1, step=ev.step * 1.2)[0]
    assert ev_long.scale == pytest.approx(1.2 * ev.scale)
    rows = hybrid_tracks(ev_long, "official", GT_HEAD)
    assert metrics(rows["slam+S"])["T_head"] > 20.0 and metrics(rows["full"])["O_head"] < 1e-4
    # GravityNet 10 degrees off: only the gravity-aligned translation suffers
    tilt = random_rotations(1, np.random.default_rng(0))[0]
    axis = np.cross(ev.up_slam, tilt[:, 0])
    from egoego_lib.geometry import axis_angle_to_matrix

    up_off = axis_angle_to_matrix(np.radians(10.0) * axis / np.linalg.norm(axis)) @ ev.up_slam
    rows = hybrid_tracks(perfect_evidence(1, up_slam=up_off)[0], "official", GT_HEAD)
    assert metrics(rows["slam+S+G"])["T_head"] > 10.0 and metrics(rows["slam+S"])["T_head"] < 1.0
    assert metrics(rows["full"])["O_head"] < 1e-4  # HeadNet's rotation does not use gravity (official)
    # a biased angular velocity: only the full model's rotation drifts
    rows = hybrid_tracks(
        perfect_evidence(1, omega=ev.omega + np.array([0.0, 0.2, 0.0]))[0], "official", GT_HEAD
    )
    assert metrics(rows["full"])["O_head"] > 0.1 and metrics(rows["slam+S+G"])["O_head"] < 1e-4


def test_official_needs_ground_truth_and_protocols_are_checked():
    ev, _ = perfect_evidence(2)
    with pytest.raises(ValueError, match="ground-truth"):
        hybrid_tracks(ev, "official")
    with pytest.raises(ValueError, match="protocol"):
        hybrid_tracks(ev, "oracle")  # type: ignore[arg-type]


@settings(max_examples=20, deadline=None)
@given(st.floats(-3.0, 3.0), st.integers(0, 1000))
def test_yaw_fits_recover_a_known_heading_offset(yaw, seed):
    Rz = yaw_rotation(yaw)
    R_pred = np.einsum("ij,tjk->tik", Rz.T, GT_HEAD[:, :3, :3])
    assert np.angle(np.exp(1j * (oracle_yaw(R_pred, GT_HEAD[:, :3, :3]) - yaw))) == pytest.approx(0, abs=1e-9)
    p_pred = (GT_HEAD[:, :3, 3] - 5.0) @ Rz  # rotated by -yaw, shifted
    assert np.angle(np.exp(1j * (xy_yaw(p_pred, GT_HEAD[:, :3, 3]) - yaw))) == pytest.approx(0, abs=1e-9)
    R = random_rotations(1, np.random.default_rng(seed))[0]
    fwd = facing_yaw(R) @ R @ HEAD_FORWARD
    if np.hypot(fwd[0], fwd[1]) > 1e-3:
        assert fwd[:2] / np.linalg.norm(fwd[:2]) == pytest.approx(FACING[:2], abs=1e-9)


def test_xy_yaw_is_undefined_without_a_path():
    still = np.tile([1.0, 2.0, 1.6], (50, 1)) + np.random.default_rng(0).normal(scale=1e-3, size=(50, 3))
    assert xy_yaw(still, still) is None


def test_integration_runs_both_ways_from_the_start_frame():
    omega, _, _ = head_targets(GT_HEAD[:, :3, :3], GT_CAM[:, :3, 3], 30.0)
    for start in (0, 40, 99):
        R = _integrate_from(GT_HEAD[start, :3, :3], start, omega, 30.0)
        assert np.degrees(relative_angle(R, GT_HEAD[:, :3, :3])).max() < 1e-4  # arccos resolution


def test_dead_reckoning_fills_frames_outside_the_slam_segment():
    ev, _ = perfect_evidence(4)
    T = ev.T_slam_cam.copy()
    T[:20] = np.nan
    T[80:] = np.nan
    part = perfect_evidence(4, T_slam_cam=T)[0]
    rows = hybrid_tracks(part, "official", GT_HEAD)
    full = _dead_reckoned(part, rows["full"])
    assert len(full.p) == 100 and np.isfinite(full.p).all()
    np.testing.assert_allclose(full.p[20:80], rows["full"].p, atol=1e-12)
    # outside the segment: the steps are right, the heading is the head's, so the error grows slowly
    err = np.linalg.norm(full.p - GT_HEAD[:, :3, 3], axis=1)
    assert err[20:80].max() < 1e-6 and err.max() < 0.5
    # no SLAM at all: a HeadNet-only track of the right length and speed
    alone = _dead_reckoned(perfect_evidence(4, T_slam_cam=np.full_like(T, np.nan), up_slam=None)[0], None)
    assert len(alone.p) == 100 and alone.p[0, 2] == pytest.approx(part.height_prior)
    assert np.linalg.norm(np.diff(alone.p, axis=0), axis=1) == pytest.approx(part.step, abs=1e-9)
    assert np.degrees(relative_angle(alone.R[1:], alone.R[:-1])).max() < 10.0


def test_fused_rotation_takes_slam_where_it_agrees_and_headnet_where_it_jumps():
    ev, _ = perfect_evidence(5)
    from egoego_lib.geometry import axis_angle_to_matrix
    from egoego_lib.pipeline.stage1 import FUSED_ROW, fused_angular_velocity

    # HeadNet biased by 0.5 deg per frame about its local y axis; SLAM exact but for a 20-degree jump of
    # its map at frame 50 (a relocalization glitch that persists: every later pose is in a turned gauge)
    bias = np.array([0.0, np.radians(0.5) * 30.0, 0.0])
    T = ev.T_slam_cam.copy()
    jump = np.eye(4)
    jump[:3, :3] = axis_angle_to_matrix(np.radians([0.0, 20.0, 10.0]))
    T[50:] = jump @ T[50:]
    bad = perfect_evidence(5, T_slam_cam=T, omega=ev.omega + bias)[0]
    omega, use = fused_angular_velocity(bad)
    assert use.sum() == 98 and not use[49]  # only the jump's pair is HeadNet's
    np.testing.assert_allclose(omega[49], bad.omega[49])
    rows = hybrid_tracks(bad, "official", GT_HEAD)
    err = {r: np.degrees(relative_angle(rows[r].R, GT_HEAD[:, :3, :3])) for r in ("slam", "full", FUSED_ROW)}
    assert err["slam"][60:].min() > 15.0  # SLAM keeps the jump
    assert err["full"][-1] > 30.0  # HeadNet drifts by its bias (0.5 deg x 99 pairs)
    assert err[FUSED_ROW].max() < 1.0  # the fusion keeps SLAM's good steps and bridges the jump
    # a tolerance below HeadNet's error: SLAM never agrees, the fusion is HeadNet
    assert not fused_angular_velocity(bad, tolerance_deg=0.1)[1].any()
    for t in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="tolerance"):
            fused_angular_velocity(bad, tolerance_deg=t)
    # one SLAM outlier frame (jitter: 8 degrees off at frame 30 only): SLAM's poses either side stand and the
    # frame between them is interpolated, even with a HeadNet too far off to vouch for them
    T3 = ev.T_slam_cam.copy()
    T3[30, :3, :3] = T3[30, :3, :3] @ axis_angle_to_matrix(np.radians([8.0, 0.0, 0.0]))
    jitter = perfect_evidence(5, T_slam_cam=T3, omega=ev.omega + 4 * bias)[0]
    use3 = fused_angular_velocity(jitter)[1]
    assert use3.all()
    tr = hybrid_tracks(jitter, "official", GT_HEAD)
    err3 = np.degrees(relative_angle(tr[FUSED_ROW].R, GT_HEAD[:, :3, :3]))
    assert err3[30] < 1.0 and err3[31:].max() < 1e-3  # interpolated, then SLAM's own again
    assert np.degrees(relative_angle(tr["slam"].R, GT_HEAD[:, :3, :3]))[30] > 7.0
    # frames outside the SLAM segment: those pairs cannot take SLAM's step
    T2 = ev.T_slam_cam.copy()
    T2[:10] = np.nan
    assert not fused_angular_velocity(perfect_evidence(5, T_slam_cam=T2)[0])[1][:10].any()
    # official: the fused row starts where SLAM's rows start, at SLAM's first frame (not HeadNet's
    # integration from frame 0 through the frames SLAM missed), so with SLAM exact it is exact
    late = perfect_evidence(5, T_slam_cam=T2, omega=ev.omega + 4 * bias)[0]
    rows = hybrid_tracks(late, "official", GT_HEAD)
    f = rows[FUSED_ROW].frames
    assert f[0] == 10
    assert np.degrees(relative_angle(rows[FUSED_ROW].R, GT_HEAD[f, :3, :3])).max() < 1e-3
    assert np.degrees(relative_angle(rows["full"].R, GT_HEAD[f, :3, :3]))[0] > 15.0  # 2 deg x 10 pairs
    # with perfect evidence every row agrees with the ground truth, the fused one included
    for protocol in ("official", "gt_free"):
        tr = hybrid_tracks(ev, protocol, GT_HEAD)[FUSED_ROW]
        if protocol == "gt_free":
            tr = yaw_aligned(tr, GT_HEAD[:, :3, :3])
        assert metrics(tr)["O_head"] < 1e-4


def test_gravity_targets_are_read_from_the_sequences_medians():
    from egoego_lib.eval.stage1 import gravity_relations

    # medians by hand: GravityNet sorted (5, 9, 12, 100) -> (9 + 12) / 2 = 10.5; prior (6, 8, 18, 90) -> 13
    per_seq = [
        {"gravity_err_deg": 12.0, "level_prior_err_deg": 6.0},
        {"gravity_err_deg": 9.0, "level_prior_err_deg": 18.0},
        {"gravity_err_deg": 100.0, "level_prior_err_deg": 90.0},
        {"gravity_err_deg": 5.0, "level_prior_err_deg": 8.0},
        {"frames": 40.0},  # a sequence without a SLAM evaluation is left out
    ]
    (cap, lhs_cap), (prior, lhs_prior) = ((r["holds"], r["lhs"]) for r in gravity_relations(per_seq).values())
    assert lhs_cap == lhs_prior == pytest.approx(10.5)
    assert cap is False and prior is True  # 10.5 > 10 deg, 10.5 < 13
    # one better sequence moves the median under the cap; a mean (31.5) never would
    per_seq[2]["gravity_err_deg"] = 8.0
    r = gravity_relations(per_seq)
    assert [x["holds"] for x in r.values()] == [True, True] and r[next(iter(r))]["lhs"] == pytest.approx(8.5)
    # nothing to measure: nothing claimed
    assert not any(x["holds"] for x in gravity_relations([{"frames": 3.0}]).values())
