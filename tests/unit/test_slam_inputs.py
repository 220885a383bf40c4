"""SLAM inputs: intrinsics from flags / camera.json, videos, sequence and frames folders, clear errors,
black / textureless frame detection, and the optional DROID-SLAM guard."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import cv2
import numpy as np
import pytest

from egoego_lib.render.camera import HeadCamera
from egoego_lib.render.io import write_video
from egoego_lib.slam import (
    BackendUnavailable,
    DroidSlamBackend,
    Intrinsics,
    IntrinsicsError,
    SlamInputError,
    SlamQualityWarning,
    check_frames,
    droid_array_to_poses,
    droid_available,
    load_input,
    resolve_intrinsics,
)

RNG = np.random.default_rng(0)


def textured(n: int = 6, h: int = 48, w: int = 64) -> np.ndarray:
    base = cv2.resize(RNG.integers(0, 255, (h // 4, w // 4, 3), dtype=np.uint8), (w, h))
    return np.stack([np.roll(base, 2 * i, axis=1) for i in range(n)])


def test_intrinsics_from_flags_match_the_head_camera():
    cam = HeadCamera(224, 224, 90.0)
    K = Intrinsics.from_fov(90.0, 224, 224)
    np.testing.assert_allclose(K.K, cam.K)
    assert abs(K.fov_y_deg - 90.0) < 1e-9
    K2 = Intrinsics.parse(" 100, 101,50.5,40 ", 100, 80)
    assert (K2.fx, K2.fy, K2.cx, K2.cy) == (100.0, 101.0, 50.5, 40.0)
    assert Intrinsics.parse(K2.params(), 100, 80) == K2
    half = K.resized(112, 112)  # pixel centres at integers: cx = (cx + 0.5) / 2 - 0.5
    np.testing.assert_allclose([half.fx, half.cx], [cam.fx / 2, (111.5 + 0.5) / 2 - 0.5])
    np.testing.assert_allclose(half.K, HeadCamera(112, 112, 90.0).K)


def test_intrinsics_errors_say_which_flag_to_pass():
    with pytest.raises(IntrinsicsError, match=r"pass --intrinsics fx,fy,cx,cy .* or --fov"):
        resolve_intrinsics(64, 48, source="clip.mp4")
    with pytest.raises(IntrinsicsError, match="not both"):
        resolve_intrinsics(64, 48, "1,1,1,1", 60.0)
    with pytest.raises(IntrinsicsError, match="four numbers"):
        Intrinsics.parse("1,2,3", 64, 48)
    with pytest.raises(IntrinsicsError, match="--fov"):
        Intrinsics.from_fov(200.0, 64, 48)
    with pytest.raises(IntrinsicsError, match=r"camera\.json"):
        Intrinsics.from_camera_json({"width": 64})


def test_a_video_needs_intrinsics_and_reads_with_them(tmp_path):
    video = write_video(tmp_path / "clip.mp4", textured(5), fps=25)
    with pytest.raises(IntrinsicsError, match="--intrinsics"):
        load_input(video)
    inp = load_input(video, fov=70.0)
    assert inp.kind == "video" and inp.frames.shape == (5, 48, 64, 3) and inp.T_world_cam is None
    assert abs(inp.fps - 25.0) < 1e-6 and abs(inp.intrinsics.fov_y_deg - 70.0) < 1e-9
    assert load_input(video, intrinsics="50,50,31.5,23.5", stride=2).frames.shape[0] == 3


def test_unreadable_short_and_missing_inputs_raise_clear_errors(tmp_path):
    bad = tmp_path / "bad.mp4"
    bad.write_bytes(b"not a video at all")
    with pytest.raises(SlamInputError, match="not a readable video"):
        load_input(bad, fov=60.0)
    one = write_video(tmp_path / "one.mp4", textured(1))
    with pytest.raises(SlamInputError, match="at least 2 frames"):
        load_input(one, fov=60.0)
    with pytest.raises(SlamInputError, match="no such file"):
        load_input(tmp_path / "nothing.mp4", fov=60.0)
    (tmp_path / "notes.txt").write_text("x")
    with pytest.raises(SlamInputError, match="not a video"):
        load_input(tmp_path / "notes.txt", fov=60.0)
    (tmp_path / "empty").mkdir()
    with pytest.raises(SlamInputError, match=r"no video\.mp4"):
        load_input(tmp_path / "empty")


def test_a_sequence_folder_brings_intrinsics_and_ground_truth(tmp_path):
    cam = HeadCamera(64, 48, 80.0)
    n = 6
    write_video(tmp_path / "video.mp4", textured(n))
    T = np.broadcast_to(np.eye(4), (n, 4, 4)).copy()
    T[:, 0, 3] = np.arange(n) * 0.1
    np.savez(tmp_path / "camera_trajectory.npz", T_world_cam=T)
    (tmp_path / "camera.json").write_text(json.dumps(cam.to_json() | {"trajectory": "camera_trajectory.npz"}))
    inp = load_input(tmp_path)
    assert inp.kind == "sequence" and inp.T_head_cam is not None
    np.testing.assert_allclose(inp.intrinsics.K, cam.K)
    np.testing.assert_allclose(inp.T_world_cam, T)
    assert load_input(tmp_path, fov=60.0).intrinsics.fov_y_deg == pytest.approx(60.0)  # flags override
    assert load_input(tmp_path, max_frames=3).T_world_cam.shape == (3, 4, 4)


def test_a_frames_folder_is_read_in_name_order(tmp_path):
    frames = textured(4)
    for i, f in enumerate(frames):
        cv2.imwrite(str(tmp_path / f"img_{i:03d}.png"), cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
    inp = load_input(tmp_path, intrinsics="50,50,31.5,23.5")
    assert inp.kind == "frames"
    np.testing.assert_array_equal(inp.frames, frames)


def test_black_and_textureless_frames_are_detected():
    frames = textured(6)
    frames[2] = 0  # black
    frames[4] = 128  # flat grey
    with pytest.warns(SlamQualityWarning, match=r"2 of 6 frames .*\(frames 2, 4\)"):
        check = check_frames(frames)
    assert check.black.tolist() == [False, False, True, False, False, False]
    assert check.unusable.tolist() == [False, False, True, False, True, False]
    with pytest.raises(SlamInputError, match="nothing to track"):
        check_frames(np.zeros((5, 32, 32, 3), np.uint8))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_frames(textured(3))  # a clean video: silent
    with pytest.raises(SlamInputError, match="at least 2 frames"):
        check_frames(textured(1))


@pytest.mark.skipif(droid_available(), reason="DROID-SLAM is installed here")
def test_droid_backend_says_how_to_install_it():
    with pytest.raises(BackendUnavailable, match=r"DROID-SLAM is not installed.*--backend colmap"):
        DroidSlamBackend().run(textured(3), Intrinsics(50, 50, 31.5, 23.5, 64, 48))


def test_droid_arrays_are_read_scalar_last_or_as_the_release_does():
    q_xyzw = np.array([0.0, 0.0, np.sin(0.25), np.cos(0.25)])  # 0.5 rad about z
    row = np.concatenate([[1.0, 2.0, 3.0], q_xyzw])[None]
    T = droid_array_to_poses(row)
    np.testing.assert_allclose(T[0, :3, 3], [1, 2, 3])
    np.testing.assert_allclose(
        T[0, :2, :2], [[np.cos(0.5), -np.sin(0.5)], [np.sin(0.5), np.cos(0.5)]], atol=1e-12
    )
    misread = droid_array_to_poses(row, quat_order="wxyz")
    assert not np.allclose(misread, T)
    with pytest.raises(ValueError, match=r"\(T, 7\)"):
        droid_array_to_poses(np.zeros((3, 6)))


def test_video_streams_with_one_size_and_steady_timing_pass_and_others_are_named():
    from egoego_lib.slam.inputs import VideoStream, check_video_stream

    rng = np.random.default_rng(0)
    steady = np.cumsum(np.full(90, 1 / 30) + rng.uniform(-0.004, 0.004, 90))  # a camera's jitter
    check_video_stream(VideoStream([(64, 48)] * 90, steady), Path("v.mp4"))
    dropped = steady.copy()
    dropped[40:] += 1 / 30  # one frame missing: a 67 ms interval
    with pytest.raises(
        SlamInputError, match=r"frame 40 comes \d+ ms after frame 39 \(the median interval is 33\.\d ms"
    ):
        check_video_stream(VideoStream([(64, 48)] * 90, dropped), Path("v.mp4"))
    sizes = [(64, 48)] * 50 + [(32, 24)] * 40
    with pytest.raises(SlamInputError, match=r"resolution changes at frame 50 \(64x48 -> 32x24\)"):
        check_video_stream(VideoStream(sizes, steady), Path("v.mp4"))


def test_the_probe_reads_every_frame_of_a_video_this_package_wrote(tmp_path):
    from egoego_lib.render.io import write_video
    from egoego_lib.slam.inputs import probe_video

    path = write_video(tmp_path / "v.mp4", textured(12), fps=30)
    stream = probe_video(path)
    assert stream is not None and stream.num_frames == 12 and set(stream.sizes) == {(64, 48)}
    np.testing.assert_allclose(np.diff(stream.pts), 1 / 30, atol=1e-3)
    (tmp_path / "junk.mp4").write_text("not a video")
    assert probe_video(tmp_path / "junk.mp4") is None


@pytest.mark.parametrize("duration", [0.1, 1e6, None])
def test_decoding_fills_one_array_whatever_the_container_says_the_duration_is(
    tmp_path, monkeypatch, duration
):
    """The decoder reserves frames from the container's duration: too short grows the array, absurdly long
    is capped (and the slack given back), missing starts small; the frames come out the same."""
    import imageio_ffmpeg

    from egoego_lib.slam.inputs import read_video_file

    frames = np.random.default_rng(0).integers(0, 255, (100, 6, 8, 3), dtype=np.uint8)

    def fake_read_frames(path):
        yield {"size": (8, 6), "fps": 30.0, "duration": duration}
        for f in frames:
            yield f.tobytes()

    monkeypatch.setattr(imageio_ffmpeg, "read_frames", fake_read_frames)
    (tmp_path / "v.mp4").write_bytes(b"x")
    out, fps = read_video_file(tmp_path / "v.mp4")
    assert fps == 30.0 and out.shape == frames.shape and out.dtype == np.uint8
    np.testing.assert_array_equal(out, frames)
    assert out.base is None or out.base.nbytes <= 2 * frames.nbytes  # no large slack kept alive
