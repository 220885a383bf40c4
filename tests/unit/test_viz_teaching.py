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


def test_the_denoiser_sketch_carries_the_run_config_sizes():
    from egoego_lib.train import resolve_config
    from egoego_lib.viz.diagrams import denoiser_figure

    for representation, must in (
        ("head_relative", ("120 x 15", "condition MLP", "v, then x0")),
        ("official", ("120 x 198", "x0 directly")),
    ):
        cfg = resolve_config("diffusion", "tiny", representation=representation).model
        texts = " | ".join(t.get_text() for t in denoiser_figure(cfg).axes[0].texts)
        assert (
            f"d_model {cfg.denoiser.d_model}" in texts and f"{cfg.denoiser.n_layers} self-attention" in texts
        )
        assert all(m in texts for m in must), (representation, texts)


def test_a_diagram_refuses_arrows_to_missing_boxes():
    from matplotlib.figure import Figure

    from egoego_lib.viz.diagrams import Arrow, Box, draw_diagram

    ax = Figure().add_subplot()
    with pytest.raises(ValueError, match="nowhere"):
        draw_diagram(ax, [Box("a", "A", None, 0, 0)], [Arrow("a", "nowhere")])


def test_the_representation_figure_puts_the_first_head_at_the_origin_in_both_representations():
    from egoego_lib.viz.representation import representation_figure

    clip = load_clips(DATA_TINY)[0].slice(0, 60)
    moved = clip.joints + np.array([100.0, -40.0, 0.0])
    fig = representation_figure(moved, clip.rotations)
    world, official, relative = fig.axes[1:4]
    first_head = [ax.lines[-1].get_xydata()[0] for ax in (world, official, relative)]
    assert np.linalg.norm(first_head[0] - [100.0, -40.0]) < 2.0  # the world view keeps where it happened
    assert np.allclose(first_head[1], 0.0, atol=1e-9) and np.allclose(first_head[2], 0.0, atol=1e-9)
