"""egoego_lib.viz.compare: per-frame errors are what the metrics average; the strip and the filmstrip have a
panel per frame (and per method) and refuse frames that are not there."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from egoego_lib.conventions import HEAD
from egoego_lib.eval.metrics import evaluate_motion
from egoego_lib.geometry.rotations import axis_angle_to_matrix
from egoego_lib.viz.compare import frame_strip, per_frame_errors, skeleton_filmstrip
from tests.unit.test_viz import walking_clip


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 2**16), st.floats(0.0, 3.0))
def test_per_frame_errors_average_to_the_metrics(seed, angle):
    clip = walking_clip(12)
    rng = np.random.default_rng(seed)
    joints = clip.joints + 0.05 * rng.normal(size=clip.joints.shape) + np.array([0.3, -0.2, 0.0])
    turn = axis_angle_to_matrix(np.array([0.0, 0.0, angle]))
    rotations = np.array(clip.rotations, np.float64).copy()
    rotations[:, HEAD] = turn @ rotations[:, HEAD]
    errs = per_frame_errors(joints, clip.joints, rotations[:, HEAD], clip.rotations[:, HEAD])
    m = evaluate_motion(joints, rotations, clip.joints, clip.rotations)
    assert all(v.shape == (12,) for v in errs.values())
    for k in ("T_head", "MPJPE", "O_head"):
        assert errs[k].mean() == pytest.approx(m[k], rel=1e-9, abs=1e-9), k
    # one rotation by theta gives 2*sqrt(2)*sin(theta/2) in every frame
    np.testing.assert_allclose(errs["O_head"], 2 * np.sqrt(2) * np.sin(angle / 2), atol=1e-9)
    # several samples: each frame's error is the mean over them, so the mean is the single-sample mean
    both = per_frame_errors(np.stack([joints, clip.joints]), clip.joints)
    single = evaluate_motion(clip.joints, clip.rotations, clip.joints, clip.rotations)
    for k in ("T_head", "MPJPE"):
        assert both[k].mean() == pytest.approx((m[k] + single[k]) / 2, rel=1e-9, abs=1e-9), k


def test_errors_ignore_where_the_motion_starts_in_xy():
    clip = walking_clip(8)
    moved = clip.joints + np.array([5.0, -3.0, 0.0])
    errs = per_frame_errors(moved, clip.joints)
    assert set(errs) == {"T_head", "MPJPE"}
    np.testing.assert_allclose(errs["T_head"], 0, atol=1e-9)
    with pytest.raises(ValueError, match="gt_joints"):
        per_frame_errors(clip.joints, clip.joints[:5])


def test_strip_and_filmstrip_have_a_panel_per_frame_and_method():
    frames = np.zeros((10, 24, 32, 3), np.uint8)
    fig = frame_strip(frames, [0, 4, 9])
    assert len(fig.axes) == 3 and fig.axes[1].get_title().startswith("frame 4")
    with pytest.raises(ValueError, match="indices"):
        frame_strip(frames, [10])
    clip = walking_clip(20)
    bodies = {"truth": clip.joints, "drifting": clip.joints + np.array([0.0, 3.0, 0.0])}
    fig = skeleton_filmstrip(bodies, [0, 10, 19])
    assert len(fig.axes) == 6
    assert [t.get_text() for t in fig.texts] == ["truth", "drifting"]
    # the first row draws the truth alone; the others the truth in grey behind the method
    assert len(fig.axes[0].collections) == 2 and len(fig.axes[3].collections) == 3
    with pytest.raises(ValueError, match="times"):
        skeleton_filmstrip(bodies, [20])
    with pytest.raises(ValueError, match="reference"):
        skeleton_filmstrip(bodies, [0], reference="nobody")
