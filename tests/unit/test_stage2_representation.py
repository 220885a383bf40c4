"""The head-relative stage-2 representation: invariances (translation, yaw), exact round trip with the
head reproduced, windows that do not depend on where a long walk is; the release's FS floor; bad head tracks."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from egoego_lib.body.head_relative import COND_DIMS, HeadWindowFrame, decode_body, encode_body, head_condition
from egoego_lib.conventions import HEAD
from egoego_lib.eval.metrics import dbscan_1d, foot_skating, release_floor_height
from egoego_lib.geometry.rotations import axis_angle_to_matrix
from egoego_lib.motion import load_clips
from egoego_lib.motion.windows import WindowConfig, make_windows, yawed
from egoego_lib.pipeline.stage2 import validate_head_track, validate_rotations


@pytest.fixture(scope="module")
def walk():
    return next(c for c in load_clips("data_tiny") if c.name == "humanoid3d_walk")


def _moved(clip, offset, yaw):
    c = yawed(clip, yaw)
    from dataclasses import replace

    return replace(c, joints=c.joints.astype(np.float64) + np.asarray(offset))


@settings(max_examples=12, deadline=None)
@given(
    dx=st.floats(-100.0, 100.0),
    dy=st.floats(-100.0, 100.0),
    yaw=st.floats(-np.pi, np.pi),
)
def test_windows_do_not_depend_on_where_or_which_way(walk, dx, dy, yaw):
    """The same clip translated by up to 100 m or turned by any yaw gives the same windows (body relative
    to the head and condition), so the same body relative to the head."""
    cfg = WindowConfig(stride=60)
    a = make_windows([walk], cfg, "head_relative")
    b = make_windows([_moved(walk, [dx, dy, 0.0], yaw)], cfg, "head_relative")
    np.testing.assert_allclose(b.x, a.x, atol=2e-4)
    np.testing.assert_allclose(b.cond, a.cond, atol=2e-4)


def test_round_trip_reproduces_the_head_exactly(walk):
    j, R = walk.joints[:120].astype(np.float64), walk.rotations[:120].astype(np.float64)
    frame = HeadWindowFrame.of(j[0, HEAD], R[0, HEAD])
    x = encode_body(j, R, j[:, HEAD], frame)
    assert np.abs(x[:, 45:48]).max() < 1e-9  # the head joint sits at the head
    jj, RR = decode_body(x[None], j[:, HEAD], R[:, HEAD], frame)
    np.testing.assert_allclose(jj[0], j, atol=1e-9)
    np.testing.assert_allclose(RR[0], R, atol=1e-6)
    # whatever the model says about the head, the decoded head is the given one
    noisy = x + np.random.default_rng(0).normal(size=x.shape)
    jn, Rn = decode_body(noisy[None], j[:, HEAD], R[:, HEAD], frame)
    np.testing.assert_allclose(jn[0, :, HEAD], j[:, HEAD], atol=1e-12)
    np.testing.assert_allclose(Rn[0, :, HEAD], R[:, HEAD], atol=1e-12)


def test_condition_is_bounded_on_a_long_walk(walk):
    """A 10 s walk's windows: body offsets stay within ~2 m of the head in every window, late or early."""
    ws = make_windows([walk], WindowConfig(stride=30), "head_relative")
    pos = ws.x[..., :66][ws.valid].reshape(-1, 22, 3)
    assert np.abs(pos).max() < 2.0
    assert ws.cond.shape[-1] == COND_DIMS
    first, last = ws.x[0][ws.valid[0]], ws.x[-1][ws.valid[-1]]
    assert abs(np.abs(first[:, :66]).mean() - np.abs(last[:, :66]).mean()) < 0.05


def test_condition_velocity_and_height(walk):
    j = walk.joints[:60].astype(np.float64)
    R = walk.rotations[:60].astype(np.float64)
    frame = HeadWindowFrame.of(j[0, HEAD], R[0, HEAD])
    c = head_condition(j[:, HEAD], R[:, HEAD], frame)
    np.testing.assert_allclose(c[:, 2], j[:, HEAD, 2])  # height above the floor
    np.testing.assert_allclose(c[0, :2], 0.0, atol=1e-12)  # displacement starts at 0
    speed = np.linalg.norm(np.gradient(j[:, HEAD], axis=0) * 30.0, axis=-1)
    np.testing.assert_allclose(np.linalg.norm(c[:, 3:6], axis=-1), speed, rtol=1e-9)


# --- the release's foot-skating floor ---------------------------------------------------------------
def test_dbscan_1d_matches_hand_worked_labels():
    v = np.array([0.0, 0.004, 0.008, 0.1, 0.5, 0.503, 0.506, 0.509, 0.9])
    # cores: 0.004 (0, 0.004, 0.008), 0.503, 0.506 (and ends with 2 neighbours are borders)
    np.testing.assert_array_equal(dbscan_1d(v, 0.005, 3), [0, 0, 0, -1, 1, 1, 1, 1, -1])
    assert (dbscan_1d(np.array([0.0, 0.1, 0.2]), 0.005, 3) == -1).all()


def test_release_floor_is_the_lowest_static_toe_cluster_median():
    T = 40
    j = np.zeros((T, 22, 3))
    j[:, :, 2] = 1.0
    # the left toe rests at 3.0, 3.2, 3.4 cm for 20 frames, then moves high; the right toe rests at 8 cm
    j[:20, 10, 2] = np.resize([0.030, 0.032, 0.034], 20)
    j[:20, 10, 0] = 0.0
    j[20:, 10, 2] = 0.5
    j[20:, 10, 0] = np.arange(20) * 0.1  # moving: not static
    j[:, 11, 2] = 0.08
    # static heights: left 3.0-3.4 cm (20 values; the 20th is static too: its speed to frame 20 is large,
    # so frame 19 is not), right 8 cm (40 values). Cluster medians: 0.032 and 0.08 -> floor 0.032.
    assert release_floor_height(j) == pytest.approx(0.032)
    none_static = j.copy()
    none_static[:, 10:12, 0] = np.arange(T)[:, None] * 0.1
    assert release_floor_height(none_static) == 0.0


def test_foot_skating_with_the_predictions_floor():
    """A foot sliding 1 cm per frame at 2 cm above a floor that sits 0.3 m up: FS counts it only once the
    prediction's own floor (0.3 m) is subtracted, as the release does."""
    T = 30
    j = np.zeros((T, 22, 3))
    j[:, :, 2] = 1.0
    for k in (7, 8, 10, 11):
        j[:, k, 2] = 0.32 if k in (10, 11) else 0.36
    j[:, [10, 11], 0] = np.arange(T)[:, None] * 0.0  # toes static: they define the floor
    j[:, [7, 8], 0] = np.arange(T)[:, None] * 0.01  # ankles slide 1 cm/frame at 6 cm
    floor = release_floor_height(j)
    assert floor == pytest.approx(0.32)
    fs = foot_skating(j, floor)
    # ankles: h = 0.04 < 0.08, weight 2 - 2^(0.04/0.08) = 0.5858; 29 steps of 10 mm over T = 30 frames
    want = 2 * (29 * 10.0 * (2 - 2**0.5)) / 30 / 4
    assert fs == pytest.approx(want, rel=1e-9)
    assert foot_skating(j, 0.0) == 0.0


# --- bad head tracks ----------------------------------------------------------------------------------
def _track(T=10):
    p = np.stack([np.linspace(0, 1, T), np.zeros(T), np.full(T, 1.5)], -1)
    R = np.broadcast_to(np.eye(3), (T, 3, 3)).copy()
    return p, R


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda p, R: (p[:1], R[:1]), "has 1 frame"),
        (lambda p, R: (np.where(np.arange(10)[:, None] == 4, np.nan, p), R), "NaN or Inf at frame 4"),
        (
            lambda p, R: (p + (np.arange(10)[:, None] >= 6) * [3.0, 0, 0], R),
            "jumps 3.11 m between frames 5 and 6",
        ),
    ],
)
def test_bad_head_tracks_name_the_frame(mutate, message):
    p, R = mutate(*_track())
    with pytest.raises(ValueError, match=message):
        validate_head_track(p, R)


def test_non_rotation_names_the_frame():
    _, R = _track()
    R[7] = R[7] * 2.0
    with pytest.raises(ValueError, match="frame 7 is not a rotation matrix"):
        validate_rotations(R)
    R[7] = axis_angle_to_matrix(np.array([0.1, 0.2, 0.3])) @ np.diag([1.0, 1.0, -1.0])
    with pytest.raises(ValueError, match="frame 7 is not a rotation matrix"):
        validate_rotations(R)
