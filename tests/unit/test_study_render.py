"""Study clips: one camera per example keeps every source in view, the style does not depend on the
source, and the videos are H.264 / yuv420p with the right size and frame count."""

from __future__ import annotations

from dataclasses import replace

import imageio_ffmpeg
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from egoego_lib.study.render import (
    RenderStyle,
    SkeletonRenderer,
    fit_camera,
    floor_extent,
    render_clip,
    trim_video,
    write_video,
)
from tests.unit.test_study_design import toy_examples

CLIP = toy_examples(1, 60)[0].clip


@given(
    st.sampled_from(["fixed", "follow"]),
    st.lists(st.tuples(st.floats(-3, 3), st.floats(-3, 3)), min_size=1, max_size=3),
    st.floats(-10, 10),
)
@settings(max_examples=30, deadline=None)
def test_every_joint_of_every_source_is_in_view_in_every_frame(mode, shifts, drift):
    style = RenderStyle(width=160, height=120, camera=mode)
    T = CLIP.num_frames
    clips = [CLIP] + [
        replace(
            CLIP, joints=CLIP.joints + [dx, dy, 0.0] + np.linspace(0, drift, T)[:, None, None] * [1, 0, 0]
        )
        for dx, dy in shifts
    ]
    camera = fit_camera(clips, style)
    for clip in clips:
        for t in range(T):
            uv, z = camera.project(clip.joints[t], style.height, t)
            assert (z > 0.3).all()
            assert (uv[:, 0] >= 0).all() and (uv[:, 0] <= style.width).all()
            assert (uv[:, 1] >= 0).all() and (uv[:, 1] <= style.height).all()


def test_one_camera_for_all_sources_and_no_source_specific_drawing():
    style = RenderStyle(width=160, height=120)
    other = replace(CLIP, joints=CLIP.joints + np.array([0.5, 0, 0]), name="another source")
    camera = fit_camera([CLIP, other], style)
    renderer = SkeletonRenderer(camera, style, floor_extent([CLIP, other]))
    a = renderer.frame(CLIP.joints[10], CLIP.rotations[10], 10)
    b = renderer.frame(other.joints[10] - [0.5, 0, 0], other.rotations[10], 10)
    assert np.array_equal(a, b)  # the same pose gives the same pixels, whatever its source is called
    assert a.shape == (120, 160, 3) and a.dtype == np.uint8
    body = (
        np.abs(a.astype(int) - renderer.frame(CLIP.joints[10] + [0, 0, 50], None, 10).astype(int)).sum(-1)
        > 60
    )
    assert (
        0.005 < body.mean() < 0.3
    )  # a body is drawn (moved out of view, the pixels change), not the whole image


def test_clip_video_is_h264_yuv420p_at_the_study_rate(tmp_path):
    style = RenderStyle(width=160, height=120, fps=15)
    renderer = SkeletonRenderer(fit_camera([CLIP], style), style)
    path = render_clip(renderer, CLIP, tmp_path / "c.mp4")
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    frames = sum(1 for _ in reader)
    assert meta["codec"] == "h264" and meta["pix_fmt"].startswith("yuv420p")
    assert tuple(meta["size"]) == (160, 120) and meta["fps"] == pytest.approx(15)
    assert frames == CLIP.num_frames // 2
    assert not list(tmp_path.glob(".*partial*"))


def test_trim_video_cuts_and_subsamples(tmp_path):
    frames = [np.full((64, 96, 3), 4 * i, dtype=np.uint8) for i in range(40)]
    src = write_video(iter(frames), tmp_path / "ego.mp4", fps=30, crf=10)
    out = trim_video(src, tmp_path / "cut.mp4", start=10, stop=30, stride=2, crf=10)
    reader = imageio_ffmpeg.read_frames(str(out))
    meta = next(reader)
    got = [np.frombuffer(f, np.uint8).reshape(64, 96, 3) for f in reader]
    assert len(got) == 10 and meta["fps"] == pytest.approx(15)
    assert [round(float(g.mean()) / 4) for g in got] == list(range(10, 30, 2))
    with pytest.raises(FileNotFoundError, match="ego video"):
        trim_video(tmp_path / "none.mp4", tmp_path / "x.mp4", 0, 5, 1)


def test_style_is_validated():
    with pytest.raises(ValueError, match="even"):
        RenderStyle(width=161)
    with pytest.raises(ValueError, match="fps"):
        RenderStyle(fps=60)
