"""pycolmap SLAM end to end on a small rendered walk (48 frames, 128 x 128): accuracy, the command
line, the incremental fallback, and the failure modes (no intrinsics, black video, nothing registered)."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest
import tyro

from egoego_lib.render import HeadCamera, Renderer, camera_poses, write_video
from egoego_lib.render.camera import T_HEAD_CAM
from egoego_lib.scene.placement import PlacementConfig, Placer
from egoego_lib.scene.procedural import ProceduralSceneConfig, make_procedural_scene
from egoego_lib.slam import (
    ColmapBackend,
    ColmapConfig,
    Intrinsics,
    SlamError,
    SlamQualityWarning,
    Trajectory,
    evaluate_trajectory,
    load_input,
    slam_command,
)
from egoego_lib.synth import procedural_walk

N, SIZE = 48, 128


TEXTURED = ProceduralSceneConfig(plain_walls=0.0)
"""Every surface textured: these tests check SLAM's plumbing, not where plain walls make it fail."""


def render_walk(clip_frames: int, keep: int, cam: HeadCamera) -> tuple[np.ndarray, np.ndarray]:
    """The first ``keep`` frames of a placed procedural walk in room 5 through ``cam``: (rgb, T_world_cam)."""
    scene = make_procedural_scene(5, TEXTURED)
    clip = procedural_walk(clip_frames, speed=0.9, turn_rate_deg=20.0, seed=3)
    placement = Placer(scene, PlacementConfig(window=clip_frames, min_frames=keep, drop_frames=0)).place(
        clip, np.random.default_rng(1)
    )
    assert placement.accepted
    placed = placement.apply(clip)
    T = camera_poses(placed.joints, placed.rotations)[:keep]
    with Renderer(cam) as r:
        r.set_scene(scene.mesh)
        rgb, _ = r.render_many(T)
    return rgb, T


@pytest.fixture(scope="module")
def sequence(tmp_path_factory) -> Path:
    """A sequence folder as `egoego synth` writes it (video.mp4, camera.json, camera_trajectory.npz)."""
    folder = tmp_path_factory.mktemp("seq")
    cam = HeadCamera(SIZE, SIZE, 90.0)
    rgb, T = render_walk(90, N, cam)
    write_video(folder / "video.mp4", rgb)
    np.savez(folder / "camera_trajectory.npz", T_world_cam=T)
    (folder / "camera.json").write_text(
        json.dumps(cam.to_json(T_HEAD_CAM) | {"trajectory": "camera_trajectory.npz"})
    )
    return folder


def test_the_command_tracks_a_rendered_walk_and_writes_the_trajectory(sequence, tmp_path, capsys):
    out = tmp_path / "traj.npz"
    with warnings.catch_warnings():
        warnings.simplefilter("error", SlamQualityWarning)  # a clean clip: no quality warning
        rc = tyro.cli(
            slam_command, args=[str(sequence), "--out", str(out), "--plot", str(tmp_path / "plot.png")]
        )
        assert rc == 0  # parsed as `egoego slam SEQUENCE --out ... --plot ...` will be
    printed = capsys.readouterr().out
    assert "ATE (Sim(3)) rmse" in printed
    traj = Trajectory.load(out)
    assert traj.frame == "slam" and not traj.scale_known and len(traj) == N
    summary = json.loads(out.with_suffix(".json").read_text())
    assert summary["registered"] >= 0.9 * N and summary["warnings"] == [] and summary["mapper"] == "global"
    m = summary["metrics"]
    assert m["ate_percent"] < 3.0 and m["rot_aligned_rmse_deg"] < 2.0 and m["rpe_rot_deg"]["1"] < 1.0
    assert (tmp_path / "plot.png").stat().st_size > 10_000
    ev = evaluate_trajectory(traj, load_input(sequence).T_world_cam)  # the file gives the printed numbers
    np.testing.assert_allclose(ev.metrics.ate_rmse, m["ate_rmse"], rtol=1e-9)


def test_the_incremental_fallback_runs_when_global_registers_too_few(sequence):
    inp = load_input(sequence, max_frames=30)
    cfg = ColmapConfig(fallback_below=1.01, num_threads=1)  # always "too few": force the fallback
    result = ColmapBackend(cfg).run(inp.frames, inp.intrinsics)
    fb = result.diagnostics["fallback"]
    assert fb is not None and {"global_registered", "incremental_registered", "kept"} <= set(fb)
    assert "map_incremental" in result.timings and result.registered.mean() > 0.8
    for params in result.diagnostics["camera_params_after"]:  # known intrinsics stayed frozen
        np.testing.assert_allclose(
            params, [inp.intrinsics.fx, inp.intrinsics.fy, inp.intrinsics.cx, inp.intrinsics.cy]
        )
    assert len(result.points) > 50 and result.points.shape[1] == 3


def test_failures_exit_non_zero_with_a_message(tmp_path, capsys):
    rng = np.random.default_rng(0)
    noise = write_video(tmp_path / "noise.mp4", rng.integers(0, 255, (8, 64, 64, 3), dtype=np.uint8))
    assert slam_command(noise, tmp_path / "a.npz") == 2
    assert "pass --intrinsics" in capsys.readouterr().err
    assert slam_command(noise, tmp_path / "a.npz", fov=60.0) == 3  # independent noise frames: nothing matches
    assert "SLAM failed" in capsys.readouterr().err
    black = write_video(tmp_path / "black.mp4", np.zeros((8, 64, 64, 3), np.uint8))
    assert slam_command(black, tmp_path / "b.npz", fov=60.0) == 2
    assert "nothing to track" in capsys.readouterr().err
    assert not (tmp_path / "a.npz").exists() and not (tmp_path / "b.npz").exists()
    with pytest.raises(SlamError):
        frames = rng.integers(0, 255, (6, 64, 64, 3), dtype=np.uint8)
        ColmapBackend().run(frames, Intrinsics.from_fov(60.0, 64, 64))


def test_a_long_video_is_mapped_in_chunks_joined_into_one_track(tmp_path):
    """96 frames mapped at stride 2 in two chunks of 30 mapped frames (the long-video path that
    `egoego infer` takes beyond 20 s): one gauge, nearly every frame posed, a single piece's accuracy."""
    rgb, T = render_walk(120, 96, HeadCamera(SIZE, SIZE, 90.0))
    K = Intrinsics.from_fov(90.0, SIZE, SIZE)
    cfg = ColmapConfig(stride=2, chunk_frames=30, chunk_overlap=12, overlap=5, num_threads=1)
    work = tmp_path / "work"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SlamQualityWarning)
        result = ColmapBackend(cfg, work_dir=work).run(rgb, K)
    chunks = result.diagnostics["chunks"]
    assert [c["frames"] for c in chunks] == [
        [0, 30],
        [18, 49],
    ]  # mapped frames: 0, 2, ..., 94 and the last, 95
    assert all(c["joined"] for c in chunks) and chunks[1]["shared_frames"] >= 10
    assert (work / "chunk_000").is_dir() and (work / "chunk_001").is_dir()  # a given work_dir is kept
    assert len(result.segments) == 1 and result.registered.mean() > 0.9
    assert result.diagnostics["stride"] == 2 and result.diagnostics["mapped_frames"] == 49
    ev = evaluate_trajectory(result.trajectory(), T)
    assert ev.metrics.ate_percent < 3.0 and ev.metrics.rot_aligned_rmse_deg < 3.0
    assert len(result.points) > 100 and set(np.unique(result.points_gauge)) == {0}


def test_a_distorted_video_is_undistorted_on_input_with_its_lens(tmp_path):
    """A barrel-distorted video (OpenCV radial-tangential lens, known coefficients) of the rendered walk:
    `egoego slam` with the lens from camera.json undistorts it on input and tracks it, far better than the
    same video taken as pinhole (`--lens pinhole`)."""
    from egoego_lib.slam.lens import Lens, distort_frames

    rgb, T = render_walk(90, N, HeadCamera(2 * SIZE, 2 * SIZE, 130.0))
    lens = Lens("opencv", (-0.3, 0.08, 0.0, 0.0))
    K = Intrinsics.from_fov(90.0, SIZE, SIZE)
    video = distort_frames(rgb, Intrinsics.from_fov(130.0, 2 * SIZE, 2 * SIZE), K, lens)
    folder = tmp_path / "seq"
    folder.mkdir()
    write_video(folder / "video.mp4", video)
    np.savez(folder / "camera_trajectory.npz", T_world_cam=T)
    cam = HeadCamera(SIZE, SIZE, 90.0).to_json(T_HEAD_CAM)
    (folder / "camera.json").write_text(
        json.dumps(cam | {"trajectory": "camera_trajectory.npz", "lens": lens.spec()})
    )
    inp = load_input(folder)
    assert inp.lens == lens.spec() and inp.recorded_intrinsics == K and inp.intrinsics.fx < K.fx
    summaries = {}
    for name, extra in (("lens", []), ("pinhole", ["--lens", "pinhole"])):
        out = tmp_path / f"{name}.npz"
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SlamQualityWarning)
            assert tyro.cli(slam_command, args=[str(folder), "--out", str(out), *extra]) == 0
        summaries[name] = json.loads(out.with_suffix(".json").read_text())
    good, naive = summaries["lens"], summaries["pinhole"]
    assert good["lens"] == lens.spec() and naive["lens"] is None
    assert good["metrics"]["ate_percent"] < 3.0
    g, bad = good["metrics"], naive["metrics"]  # measured: ATE 1.1 % vs 3.7 %, rotation 0.4 vs 10 degrees
    assert (
        bad["ate_percent"] > 2 * g["ate_percent"]
        and bad["rot_aligned_rmse_deg"] > 3 * g["rot_aligned_rmse_deg"]
    )
