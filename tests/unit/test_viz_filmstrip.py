"""Filmstrips of side-view skeletons (egoego_lib.viz.filmstrip)."""

from __future__ import annotations

import numpy as np
import pytest

from egoego_lib.motion import load_clips
from egoego_lib.paths import DATA_TINY
from egoego_lib.viz.filmstrip import plot_filmstrip, side_axes


def test_a_filmstrip_has_a_cell_per_row_and_moment_and_refuses_ragged_rows():
    clip = load_clips(DATA_TINY)[0]
    poses = clip.joints[[0, 10, 20]]
    fig = plot_filmstrip([("truth", poses), ("copy", poses + 0.01)], ["a", "b", "c"], title="t")
    axes = fig.axes
    assert len(axes) == 6
    assert [a.get_title() for a in axes[:3]] == ["a", "b", "c"] and axes[3].get_ylabel() == "copy"
    assert len(axes[0].lines) == 1 + 21  # the floor and every bone
    with pytest.raises(ValueError, match="row 'short'"):
        plot_filmstrip([("truth", poses), ("short", poses[:2])], ["a", "b", "c"])


def test_the_side_view_looks_along_the_hips():
    pose = np.zeros((22, 3))
    pose[1], pose[2] = [0.1, 0.0, 0.9], [-0.1, 0.0, 0.9]  # left hip at +x: the body faces -y or +y
    forward, up = side_axes(pose)
    assert np.allclose(up, [0, 0, 1]) and abs(forward @ [1, 0, 0]) < 1e-9 and abs(abs(forward[1]) - 1) < 1e-9
