"""`egoego infer` end to end on a raw video (an ARES sequence's video.mp4 copied to a plain path, --fov):
every artifact with the right shapes, a self-contained scene page holding the SLAM points and the camera
path, the side-by-side video's size, SLAM points in the head track's world, and the error paths (exit
code 2, `error: <stage>: ...`, earlier files kept). Micro models (a few training steps) keep it fast."""

from __future__ import annotations

import base64
import json
import re
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import umsgpack

from egoego_lib import infer as infer_mod
from egoego_lib.conventions import NUM_JOINTS
from egoego_lib.export import export_name, round_trip
from egoego_lib.infer import STAGES, infer_command
from egoego_lib.motion.clip import MotionClip
from egoego_lib.paths import DATA_TINY
from egoego_lib.pipeline.infer import camera_track, load_body_samples, slam_to_world
from egoego_lib.pipeline.stage2 import Stage2Predictor, load_head_track
from egoego_lib.render.body_video import BodyViewConfig, capsule_template, render_body_frames
from egoego_lib.render.io import read_video, write_video
from egoego_lib.synth import SynthConfig, ensure_dataset, load_manifest
from egoego_lib.synth import cache as cache_mod
from egoego_lib.train import resolve_config, train
from egoego_lib.viz.meshcat_html import frustum_segments, viewer_js
from tests.unit.test_train import micro_train_config, small_data

SAMPLES = 3
EXPORTS = ("bvh", "glb", "amass", "csv")


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A one-clip, one-room ARES dataset (128 px) in a private cache and micro GravityNet, HeadNet and
    diffusion runs (two training steps each: the shapes matter here, not the accuracy)."""
    root = tmp_path_factory.mktemp("infer")
    mp = pytest.MonkeyPatch()
    mp.setattr(cache_mod, "CACHE", root / "cache")
    mp.setattr(cache_mod, "ARES_CACHE", root / "cache" / "ares")
    motions = root / "motions"
    motions.mkdir()
    shutil.copy(DATA_TINY / "clips" / "humanoid3d_walk.npz", motions / "humanoid3d_walk.npz")
    dataset = ensure_dataset(motions, SynthConfig(seed=0, scenes=1, test_fraction=0.0, size=128, depth=False))
    row = load_manifest(dataset)[0]
    out = {}
    for kind in ("gravitynet", "headnet"):
        data = [dataset] if kind == "headnet" else [small_data(root / "clips")]
        cfg = resolve_config(kind, "tiny", data=data, steps=2, batch_size=2)  # pyright: ignore[reportArgumentType]
        if kind == "headnet":
            cfg = replace(cfg, data=replace(cfg.data, split="all", exclude_windows=()))
        cfg = replace(cfg, checkpoint_every=2, log_every=1)
        out[kind] = train(cfg, root / kind, progress=False).run_dir
    out["diffusion"] = train(
        micro_train_config(small_data(root / "clips"), steps=2), root / "diffusion", progress=False
    ).run_dir
    video = root / "my video.mp4"  # a raw video: no camera.json beside it
    shutil.copy(dataset / row["path"] / "video.mp4", video)
    yield {"video": video, "frames": int(row["frames"]), "slam_cache": root / "slam", "root": root, **out}
    mp.undo()


def _runs(runs: dict) -> dict:
    return {k: runs[k] for k in ("gravitynet", "headnet", "diffusion")} | {"slam_cache": runs["slam_cache"]}


@pytest.fixture(scope="module")
def inferred(runs):
    """`egoego infer VIDEO --out DIR --fov 90 --samples 3` (the command), and the report it made."""
    out = runs["root"] / "out"
    seen = {}
    original = infer_mod.infer_video

    def keep(*args, **kwargs):
        seen["report"] = original(*args, **kwargs)
        return seen["report"]

    mp = pytest.MonkeyPatch()
    mp.setattr(infer_mod, "infer_video", keep)
    rc = infer_command(
        runs["video"], out, samples=SAMPLES, fov=90.0, steps=2, export=EXPORTS, progress=False, **_runs(runs)
    )
    mp.undo()
    assert rc == 0
    return out, seen["report"]


def _commands(html: str) -> list[dict]:
    match = re.search(
        r'<script type="application/json" id="egoego-meshcat-commands">(.*?)</script>', html, re.S
    )
    assert match, "the page has no recorded commands"
    return [umsgpack.unpackb(base64.b64decode(b)) for b in json.loads(match.group(1))]


def test_every_artifact_is_written_with_all_samples(inferred, runs):
    out, _ = inferred
    T = runs["frames"]
    saved = load_body_samples(out / "body.npz")
    assert saved.samples.joints.shape == (SAMPLES, T, NUM_JOINTS, 3)
    assert saved.samples.rotations.shape == (SAMPLES, T, NUM_JOINTS, 3, 3)
    assert saved.fps == 30.0 and saved.run == str(runs["diffusion"])
    for i in range(SAMPLES):
        clip = MotionClip.load(out / f"body_sample{i}.npz")
        np.testing.assert_allclose(clip.joints, saved.samples.joints[i], atol=1e-6)
    assert not np.allclose(saved.samples.joints[0], saved.samples.joints[1]), "samples should differ"
    p, R = load_head_track(out / "head.npz")
    assert p.shape == (T, 3) and R.shape == (T, 3, 3) and np.isfinite(p).all()
    head = json.loads((out / "head.json").read_text())
    assert head["protocol"] == "gt_free" and any("T_HEAD_CAM" in w for w in head["warnings"])
    summary = json.loads((out / "summary.json").read_text())
    assert summary["ok"] and list(summary["timings_s"]) == list(STAGES)
    assert summary["frames"] == T and summary["samples"] == SAMPLES
    assert summary["runs"]["diffusion"] == str(runs["diffusion"]) and summary["trained_on_first_use"] == []
    assert "git" in summary["provenance"] and summary["warnings"] == head["warnings"]


def test_export_writes_every_sample_in_every_format(inferred):
    out, report = inferred
    for i in range(SAMPLES):
        clip = MotionClip.load(out / f"body_sample{i}.npz")
        for fmt in EXPORTS:
            path = out / export_name(f"body_sample{i}", fmt)
            assert report.files[f"sample{i}_{fmt}"] == path
            assert round_trip(clip, path, fmt).joint_error_mm < 0.01, (i, fmt)


def test_scene_page_is_self_contained_with_points_and_camera_path(inferred):
    out, report = inferred
    html = (out / "scene.html").read_text(encoding="utf-8")
    loads = (
        r"""(?:src|href|action|poster)\s*=\s*["']?\s*(?:https?:)?//|url\(\s*["']?\s*(?:https?:)?//|@import"""
    )
    assert not re.search(loads, html, re.I), "the page references an external resource"
    assert set(re.findall(r"https?://[^\s\"'<>)]+", html)) <= {"http://www.w3.org/1999/xhtml"}
    assert "http" not in html.replace(viewer_js(), "")
    objects = {c["path"]: c for c in _commands(html) if c["type"] == "set_object"}
    for i in range(SAMPLES):
        assert sum(f"/egoego/sample_{i}/joints/" in p for p in objects) == NUM_JOINTS
    (points,) = [c for p, c in objects.items() if p.endswith("/slam_points")]
    n = report.facts["scene_points"]
    assert n > 50, "SLAM should leave points in the scene"
    position = points["object"]["geometries"][0]["data"]["attributes"]["position"]
    assert (
        position["itemSize"] == 3 and len(position["array"].data) == 4 * 3 * n
    )  # float32 bytes (msgpack ext)
    assert any(p.endswith("camera_path/line") for p in objects)
    assert any(p.endswith("camera_path/frustums") for p in objects)


def test_side_by_side_video_is_ego_beside_the_body(inferred, runs):
    out, report = inferred
    frames = read_video(out / "side_by_side.mp4")
    ego_w, ego_h = report.facts["video_size"]["ego"]
    panel_w, panel_h = report.facts["video_size"]["panel"]
    assert (ego_w, ego_h) == (128, 128) and panel_h == ego_h
    assert frames.shape == (runs["frames"], ego_h, ego_w + panel_w, 3)
    ego = read_video(runs["video"])
    assert (
        np.abs(frames[:, 20:, :ego_w].astype(float) - ego[:, 20:].astype(float)).mean() < 6
    )  # under the label


def test_slam_points_and_cameras_live_in_the_head_track_world(inferred):
    _, report = inferred
    est = report.head
    sim = slam_to_world(est)
    assert sim is not None and est.slam is not None
    row = est.rows["slam+S+G"]
    ev = est.evidence
    T_slam = ev.T_slam_cam[row.frames]
    np.testing.assert_allclose(sim.apply(T_slam[:, :3, 3]), row.p + row.R @ ev.T_head_cam[:3, 3], atol=1e-6)
    np.testing.assert_allclose(
        sim.apply_rotation(T_slam[:, :3, :3]), row.R @ ev.T_head_cam[:3, :3], atol=1e-6
    )
    # the track the body follows (the "full" row) has these positions on the SLAM frames
    cams = camera_track(est)
    np.testing.assert_allclose(est.track.p[row.frames], row.p, atol=1e-9)
    np.testing.assert_allclose(
        cams[:, :3, 3], est.track.p + np.einsum("tij,j->ti", est.track.R, ev.T_head_cam[:3, 3])
    )


def test_errors_name_the_stage(runs, tmp_path, capsys):
    # no intrinsics and a camera that never moves: nothing to estimate the focal length from
    still = np.random.default_rng(0).integers(0, 255, (1, 64, 64, 3), dtype=np.uint8).repeat(40, axis=0)
    video = write_video(tmp_path / "still.mp4", still)
    assert infer_command(video, tmp_path / "a", progress=False, **_runs(runs)) == 2
    err = capsys.readouterr().err
    assert "error: input:" in err and "estimate the focal length" in err
    assert "--fov" in err and "--intrinsics" in err and "Traceback" not in err
    (tmp_path / "junk.mp4").write_bytes(b"this is not a video")
    assert infer_command(tmp_path / "junk.mp4", tmp_path / "b", fov=90.0, progress=False, **_runs(runs)) == 2
    err = capsys.readouterr().err
    assert "error: input:" in err and "not a readable video" in err and "ffmpeg version" not in err
    write_video(tmp_path / "one.mp4", np.full((1, 64, 64, 3), 128, np.uint8))
    assert infer_command(tmp_path / "one.mp4", tmp_path / "c", fov=90.0, progress=False, **_runs(runs)) == 2
    assert "at least 2 frames" in capsys.readouterr().err
    (tmp_path / "a_file").write_text("x")
    assert infer_command(video, tmp_path / "a_file" / "out", fov=90.0, progress=False, **_runs(runs)) == 2
    assert "error: output:" in capsys.readouterr().err
    assert infer_command(video, tmp_path / "d", fov=90.0, samples=0, progress=False) == 2
    assert "samples" in capsys.readouterr().err


def test_a_reused_out_holds_only_the_new_run(inferred, runs, tmp_path, capsys):
    """A 1-sample run into the folder of a 3-sample run with exports: the other samples and exports go,
    a file infer does not own stays, and the listing is this run's."""
    first, _ = inferred
    out = tmp_path / "reused"
    shutil.copytree(first, out)
    (out / "notes.txt").write_text("mine")
    assert infer_command(runs["video"], out, samples=1, fov=90.0, steps=2, progress=False, **_runs(runs)) == 0
    capsys.readouterr()
    names = {p.name for p in out.iterdir()}
    expected = {"notes.txt", "body_sample0.npz", infer_mod.CACHE_DIR, *infer_mod.ARTIFACTS.values()}
    assert names == expected, names
    summary = json.loads((out / "summary.json").read_text())
    assert {Path(p).name for p in summary["files"].values()} == names - {"notes.txt", infer_mod.CACHE_DIR}
    assert summary["resumed"] == ["flow", "slam"]  # the copied folder's cache: same video, same settings
    assert load_body_samples(out / "body.npz").samples.joints.shape[0] == 1


def test_a_failed_diffusion_keeps_the_head_track_and_a_rerun_resumes(runs, tmp_path, monkeypatch, capsys):
    def boom(*args, **kwargs):
        raise RuntimeError("out of memory (simulated)")

    monkeypatch.setattr(Stage2Predictor, "predict", boom)
    out = tmp_path / "out"
    models = {k: runs[k] for k in ("gravitynet", "headnet", "diffusion")}  # no --slam-cache: OUT's own cache
    assert infer_command(runs["video"], out, fov=90.0, steps=2, progress=False, **models) == 2
    err = capsys.readouterr().err
    assert "error: diffusion: out of memory (simulated)" in err and "head.npz" in err
    assert load_head_track(out / "head.npz")[0].shape == (runs["frames"], 3)
    summary = json.loads((out / "summary.json").read_text())
    assert not summary["ok"] and summary["error"]["stage"] == "diffusion"
    assert "stage1" in summary["timings_s"] and "diffusion" not in summary["timings_s"]
    assert not (out / "body.npz").exists() and summary["resumed"] == []
    head = load_head_track(out / "head.npz")

    monkeypatch.undo()  # the rerun: SLAM and flow come from OUT/.infer-cache, the head track is the same
    assert infer_command(runs["video"], out, fov=90.0, steps=2, progress=False, **models) == 0
    capsys.readouterr()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["ok"] and summary["resumed"] == ["flow", "slam"]
    assert summary["resume_cache"].startswith(str(out / infer_mod.CACHE_DIR))
    for a, b in zip(load_head_track(out / "head.npz"), head, strict=True):
        np.testing.assert_allclose(a, b, atol=1e-9)
    assert (out / "body.npz").is_file()


def test_body_panel_draws_the_body_in_the_middle():
    dirs, side, faces = capsule_template()
    pos = dirs + side[:, None] * [0.0, 0.0, 0.5]
    n = np.cross(pos[faces[:, 1]] - pos[faces[:, 0]], pos[faces[:, 2]] - pos[faces[:, 0]])
    big = np.linalg.norm(n, axis=1) > 1e-9
    assert (np.einsum("fi,fi->f", n, pos[faces].mean(1))[big] > 0).all(), "faces must wind outwards"
    clip = MotionClip.load(DATA_TINY / "clips" / "humanoid3d_walk.npz").slice(0, 4)
    cfg = BodyViewConfig(width=128, height=96)
    frames = list(render_body_frames(clip.joints, clip.rotations, cfg))
    assert len(frames) == 4 and frames[0].shape == (96, 128, 3)
    rgb = frames[0].astype(int)
    red = (rgb[..., 0] > 80) & (rgb[..., 0] > 2 * rgb[..., 1])  # the body colour, lit or in shade
    assert red[:, 44:84].sum() > 150 and red[:, :24].sum() == red[:, -24:].sum() == 0, "body in the middle"


def test_frustum_segments_reach_the_image_corners():
    T = np.eye(4)
    T[:3, 3] = [1.0, 2.0, 3.0]
    seg = frustum_segments(T[None], (90.0, 60.0), depth=2.0)[0]
    assert seg.shape == (16, 3)
    np.testing.assert_allclose(seg[0], [1.0, 2.0, 3.0])
    np.testing.assert_allclose(seg[1], [1.0 - 2.0, 2.0 - 2.0 * np.tan(np.radians(30)), 5.0])


def test_any_video_odd_size_other_fps_and_no_slam(runs, tmp_path, monkeypatch, capsys):
    """A 25 fps, 75 x 61 pan over a texture where SLAM finds nothing: a degraded but complete result."""
    from egoego_lib.pipeline import stage1 as stage1_mod
    from egoego_lib.slam import SlamError

    def fail(*args, **kwargs):
        raise SlamError("nothing registered (simulated)")

    monkeypatch.setattr(stage1_mod, "run_slam", fail)
    rng = np.random.default_rng(0)
    texture = (rng.random((80, 160, 3)) * 255).astype(np.uint8)
    frames = np.stack([texture[10:71, 2 * t : 2 * t + 75] for t in range(20)])
    import imageio_ffmpeg

    writer = imageio_ffmpeg.write_frames(  # yuv444p: H.264 with odd sizes
        str(tmp_path / "pan.mp4"), (75, 61), fps=25, macro_block_size=1, pix_fmt_out="yuv444p"
    )
    writer.send(None)
    for f in frames:
        writer.send(np.ascontiguousarray(f))
    writer.close()
    out = tmp_path / "out"
    args = {k: runs[k] for k in ("gravitynet", "headnet", "diffusion")}
    assert infer_command(tmp_path / "pan.mp4", out, samples=2, fov=70.0, steps=2, progress=False, **args) == 0
    err = capsys.readouterr().err
    assert "warning: SLAM failed" in err and "resampled to 30 fps" in err
    summary = json.loads((out / "summary.json").read_text())
    T = summary["frames"]
    assert T == 23 and summary["scene_points"] == 0 and summary["slam"] is None  # 0.76 s at 30 fps
    assert load_body_samples(out / "body.npz").samples.joints.shape == (2, T, NUM_JOINTS, 3)
    assert summary["video_size"] == {"ego": [74, 60], "panel": [60, 60]}  # even sizes for H.264
    assert read_video(out / "side_by_side.mp4").shape == (T, 60, 134, 3)


def test_an_interrupted_run_says_so_and_keeps_the_head_track(runs, tmp_path, monkeypatch):
    def interrupt(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(Stage2Predictor, "predict", interrupt)
    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        infer_mod.infer_video(
            runs["video"], out, fov=90.0, options=infer_mod.InferOptions(samples=1, sampler_steps=2),
            gravitynet=runs["gravitynet"], headnet=runs["headnet"], diffusion=runs["diffusion"],
            slam_cache=runs["slam_cache"], progress=False,
        )  # fmt: skip
    summary = json.loads((out / "summary.json").read_text())
    assert not summary["ok"] and summary["error"] == {"stage": "diffusion", "message": "interrupted"}
    assert load_head_track(out / "head.npz")[0].shape == (runs["frames"], 3)
    assert not list(out.glob(f"{infer_mod.STAGING_PREFIX}*"))  # nothing half-written left behind
