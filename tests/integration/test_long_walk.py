"""Long egocentric test videos: the figure-eight walk, its room and placement, the sequence folder it
writes (ground truth included, nothing half-written), and `egoego long-walk`'s errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from egoego_lib.cli import main
from egoego_lib.conventions import FPS, PELVIS
from egoego_lib.render.camera import camera_poses
from egoego_lib.synth import figure_eight_heading, load_sequence
from egoego_lib.synth.long_walk import LongWalkConfig, LongWalkError, long_walk_clip, make_long_walk


def test_the_figure_eight_turns_both_ways_and_stays_in_its_box():
    r, v = 2.0, 1.1
    lap = 2 * np.pi * r / v * FPS  # frames per lap
    n = int(4 * lap)  # two figure eights
    clip = long_walk_clip(LongWalkConfig(seconds=n / FPS, radius=r, speed=v))
    xy = clip.joints[:, PELVIS, :2] - clip.joints[0, PELVIS, :2]
    extent = xy.max(0) - xy.min(0)
    assert extent[0] == pytest.approx(2 * r, abs=0.15) and extent[1] == pytest.approx(4 * r, abs=0.15)
    turn = np.diff(np.unwrap(figure_eight_heading(n, v, r)))
    assert (turn[: int(lap) - 1] > 0).all() and (turn[int(lap) + 1 : int(2 * lap) - 1] < 0).all()
    assert np.abs(turn).max() == pytest.approx(v / r / FPS, rel=1e-9)  # a steady turn, never a jump
    step = np.linalg.norm(np.diff(xy, axis=0), axis=1) * FPS
    assert np.median(step) == pytest.approx(v, rel=0.05)
    back = np.linalg.norm(xy[round(2 * lap)])  # one full eight returns to the start
    assert back < 0.1


def test_a_long_walk_folder_is_a_sequence_with_its_ground_truth(tmp_path):
    cfg = LongWalkConfig(seconds=2.0, size=64)
    out = make_long_walk(tmp_path / "walk", cfg, progress=False)
    assert not (tmp_path / "walk.partial").exists()
    seq = load_sequence(out)
    frames = seq.frames()
    assert frames.shape == (60, 64, 64, 3) and frames.std() > 10  # a textured room, not a blank wall
    np.testing.assert_allclose(
        seq.T_world_cam, camera_poses(seq.motion.joints, seq.motion.rotations), atol=1e-5
    )
    meta = json.loads((out / "meta.json").read_text())
    assert meta["long_walk"]["seconds"] == 2.0 and meta["manifest"]["frames"] == 60
    scene = json.loads((out / "scene.json").read_text())
    lo, hi = np.array(scene["scene"]["bounds"])[:, :2]
    p = seq.motion.joints[:, PELVIS, :2]
    assert (p > lo + 0.3).all() and (p < hi - 0.3).all()  # inside the room, clear of the walls
    assert "not mocap" in seq.motion.source
    stamp = (out / "video.mp4").stat().st_mtime_ns
    assert make_long_walk(out, cfg, progress=False) == out  # a finished folder is kept as it is
    assert (out / "video.mp4").stat().st_mtime_ns == stamp
    with pytest.raises(LongWalkError, match="different long walk"):
        make_long_walk(out, LongWalkConfig(seconds=3.0, size=64), progress=False)


def test_a_failed_render_leaves_nothing_behind(tmp_path, monkeypatch):
    from egoego_lib.render import io as io_mod

    def boom(self, frames):
        raise RuntimeError("disk full (simulated)")

    monkeypatch.setattr(io_mod.VideoWriter, "write", boom)
    with pytest.raises(RuntimeError, match="disk full"):
        make_long_walk(tmp_path / "walk", LongWalkConfig(seconds=1.0, size=32), progress=False)
    assert list(tmp_path.iterdir()) == []


def test_bad_options_and_folders_are_refused_with_a_fix(tmp_path, capsys):
    with pytest.raises(LongWalkError, match="does not fit"):
        LongWalkConfig(radius=5.0)
    with pytest.raises(LongWalkError, match="even"):
        LongWalkConfig(size=63)
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "notes.txt").write_text("mine")
    with pytest.raises(SystemExit) as e:
        main(
            ["long-walk", "--out", str(tmp_path / "busy"), "--seconds", "1", "--size", "32", "--no-progress"]
        )
    assert e.value.code == 2
    assert "not a long-walk folder" in capsys.readouterr().err
    assert (tmp_path / "busy" / "notes.txt").read_text() == "mine"
