"""Video and depth files round-trip; previews draw the body and the camera path."""

from __future__ import annotations

import numpy as np
import pytest

from egoego_lib.render.io import VideoWriter, load_depth, read_video, save_depth, write_video
from egoego_lib.render.preview import render_preview, save_png
from egoego_lib.scene.procedural import ProceduralSceneConfig, make_procedural_scene
from egoego_lib.synth.walks import procedural_walk


def _smooth_frames(n=12, h=48, w=64):
    y, x = np.mgrid[0:h, 0:w]
    frames = [
        np.stack([(x * 3 + 5 * t) % 256, (y * 4 + 3 * t) % 256, np.full_like(x, 40 + 10 * t)], axis=-1)
        for t in range(n)
    ]
    return np.array(frames, dtype=np.uint8)


def test_video_round_trip(tmp_path):
    frames = _smooth_frames()
    write_video(tmp_path / "v.mp4", frames, crf=12)
    back = read_video(tmp_path / "v.mp4")
    assert back.shape == frames.shape
    mse = np.mean((back.astype(float) - frames) ** 2)
    assert 10 * np.log10(255**2 / mse) > 30


def test_video_writer_checks_sizes(tmp_path):
    with pytest.raises(ValueError, match="even"):
        VideoWriter(tmp_path / "odd.mp4", 63, 48)
    with VideoWriter(tmp_path / "v.mp4", 64, 48) as w, pytest.raises(ValueError, match="uint8"):
        w.write(np.zeros((48, 64, 3), np.float32))
    with pytest.raises(FileNotFoundError):
        read_video(tmp_path / "missing.mp4")


def test_depth_round_trip_in_millimetres(tmp_path):
    depth = np.random.default_rng(0).uniform(0.05, 12.0, (5, 20, 30)).astype(np.float32)
    depth[0, 0, 0] = 0.0
    save_depth(tmp_path / "d.npz", depth)
    back = load_depth(tmp_path / "d.npz")
    assert back.dtype == np.float32 and back.shape == depth.shape
    assert np.abs(back - depth).max() <= 0.0005 + 1e-6
    assert back[0, 0, 0] == 0.0


def test_preview_shows_body_and_camera_path(tmp_path):
    scene = make_procedural_scene(4, ProceduralSceneConfig(atlas_size=512, texels_per_metre=30.0))
    clip = procedural_walk(60, speed=1.0, seed=0)
    start = scene.floor.cell_centers()[len(scene.floor.cell_centers()) // 2]
    clip = clip.with_rigid(np.eye(3), np.array([*(start - clip.joints[0, 0, :2]), 0.0]))
    alone = render_preview(scene, None, width=320, height=240)
    with_body = render_preview(scene, clip, width=320, height=240)
    assert alone.shape == with_body.shape == (240, 320, 3)
    assert alone.std() > 10
    changed = np.any(alone != with_body, axis=-1)
    assert 0.002 < changed.mean() < 0.3  # the body, the frustums and the path, not the whole image
    path = save_png(tmp_path / "p.png", with_body)
    assert path.stat().st_size > 1000
