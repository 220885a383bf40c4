"""The ARES generator end to end on a tiny setting: contents, determinism, resumption, shards, errors."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from egoego_lib.motion.clip import MotionClip
from egoego_lib.render.camera import camera_poses
from egoego_lib.render.effects import CameraEffects
from egoego_lib.scene.procedural import ProceduralSceneConfig
from egoego_lib.synth import (
    SynthConfig,
    SynthInputError,
    load_manifest,
    load_sequence,
    procedural_walk,
    synth_command,
    synthesize,
)
from egoego_lib.synth.generator import camera_options

CONFIG = SynthConfig(
    seed=3, scenes=3, size=64, procedural=ProceduralSceneConfig(atlas_size=1024, texels_per_metre=50.0)
)


@pytest.fixture(scope="module")
def motions(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("motions")
    (root / "sub").mkdir()
    for name, n, speed, turn in (("a", 190, 0.9, 25.0), ("sub/b", 160, 0.6, -30.0), ("c", 90, 0.4, 60.0)):
        procedural_walk(n, speed=speed, turn_rate_deg=turn, seed=len(name), name=name).save(
            root / f"{name}.npz"
        )
    return root


@pytest.fixture(scope="module")
def dataset(motions, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ares")
    report = synthesize(motions, out, CONFIG, progress=False)
    assert report.written > 0 and report.skipped == 0
    return out


def test_dataset_folder_follows_the_contract(dataset):
    manifest = load_manifest(dataset)
    folders = sorted(p.name for p in (dataset / "sequences").iterdir())
    assert [m["id"] for m in manifest] == folders and len(folders) >= 2
    for row in manifest:
        seq = load_sequence(dataset / row["path"])
        assert {"video", "motion", "camera", "trajectory", "scene", "depth"} <= set(row["files"])
        assert 70 <= row["frames"] <= 140 and seq.motion.num_frames == row["frames"]
        assert seq.frames().shape == (row["frames"], 64, 64, 3)
        assert seq.depth().shape == (row["frames"], 64, 64) and seq.depth().min() > 0
        cam = json.loads((seq.folder / "camera.json").read_text())
        assert cam["convention"] == "opencv" and cam["fx"] == pytest.approx(32.0)
        np.testing.assert_allclose(
            seq.T_world_cam, camera_poses(seq.motion.joints, seq.motion.rotations), atol=1e-5
        )
        placement = seq.scene["placement"]
        assert placement["accepted"] and placement["kept_frames"] == row["frames"]
        trace = np.array(placement["penetration_trace"])
        assert np.all(trace[: row["frames"]] <= placement["penetration_threshold"])
        assert seq.scene["source"]["frames"] == row["source_frames"]
        assert seq.motion.joints[..., 2].min() > -0.05  # on the floor of the scene
    stats = json.loads((dataset / "stats.json").read_text())
    assert stats["sequences"] == len(manifest) and stats["frames"] == sum(m["frames"] for m in manifest)
    rejects = [json.loads(line) for line in (dataset / "rejects.jsonl").read_text().splitlines()]
    assert stats["rejects"] == len(rejects) and all(r["reason"] for r in rejects)
    # 3 clips -> windows [0,150) [150,190) | [0,150) [150,160) | [0,90): two tails are too short
    assert stats["sequences"] + stats["rejects"] == 5
    assert stats["rejects_by_reason"].get("window_too_short") == 2


def test_split_is_by_scene(dataset):
    info = json.loads((dataset / "dataset.json").read_text())
    splits = {s["scene_id"]: s["split"] for s in info["scenes"]}
    assert sorted(splits.values()).count("test") == 1  # round(0.25 * 3), at least one
    for row in load_manifest(dataset):
        assert row["split"] == splits[row["scene"]]


def test_same_seed_same_dataset(dataset, motions, tmp_path):
    synthesize(motions, tmp_path, CONFIG, progress=False)
    for row in load_manifest(dataset):
        a, b = load_sequence(dataset / row["path"]), load_sequence(tmp_path / row["path"])
        np.testing.assert_array_equal(a.motion.joints, b.motion.joints)
        np.testing.assert_array_equal(a.frames(), b.frames())
        np.testing.assert_array_equal(a.depth(), b.depth())
        for name in ("scene.json", "camera.json"):
            assert (a.folder / name).read_text() == (b.folder / name).read_text()
    assert (dataset / "manifest.jsonl").read_text() == (tmp_path / "manifest.jsonl").read_text()
    other = synthesize(motions, tmp_path / "other", replace(CONFIG, seed=4), progress=False)
    assert other.stats["frames"] != json.loads((dataset / "stats.json").read_text())["frames"] or [
        m["id"] for m in load_manifest(tmp_path / "other")
    ] != [m["id"] for m in load_manifest(dataset)]


def test_clean_camera_changes_only_the_pixels(dataset, motions, tmp_path):
    """--camera clean: the same placements, bodies, depth and camera track; sharp noiseless frames; the
    effects recorded in dataset.json and in each sequence's meta.json."""
    options = camera_options("clean")
    assert options["effects"] == CameraEffects.clean() and options["crf"] == 18
    assert CONFIG.effects == CameraEffects() and CONFIG.crf == 23, "head-mounted by default"
    synthesize(motions, tmp_path, replace(CONFIG, **options), progress=False)
    info = {
        n: json.loads((root / "dataset.json").read_text())
        for n, root in (("fx", dataset), ("clean", tmp_path))
    }
    assert info["fx"]["config"]["effects"]["exposure_ms"] == 16.0
    assert info["clean"]["config"]["effects"]["exposure_ms"] == 0.0
    assert [m["id"] for m in load_manifest(tmp_path)] == [m["id"] for m in load_manifest(dataset)]
    for row in load_manifest(dataset):
        a, b = load_sequence(dataset / row["path"]), load_sequence(tmp_path / row["path"])
        np.testing.assert_array_equal(a.motion.joints, b.motion.joints)
        # the sharp frame's depth sits in another tile of the framebuffer than without subframes: a pixel
        # here and there rounds to the next millimetre (depth.npz's unit)
        da, db = a.depth(), b.depth()
        np.testing.assert_allclose(da, db, rtol=0, atol=1.5e-3)  # one step of 1 mm (float32)
        assert (da == db).mean() > 0.99
        np.testing.assert_array_equal(a.T_world_cam, b.T_world_cam)
        assert a.scene["placement"] == b.scene["placement"]
        noisy, sharp = a.frames().astype(np.float64), b.frames().astype(np.float64)
        assert np.abs(noisy - sharp).mean() > 3.0
        # noise: neighbouring pixels of the head-mounted video differ more than those of the clean one
        assert np.abs(np.diff(noisy, axis=2)).mean() > np.abs(np.diff(sharp, axis=2)).mean()
        meta = {
            n: json.loads((s.folder / "meta.json").read_text())["effects"]
            for n, s in (("fx", a), ("clean", b))
        }
        assert meta["fx"]["camera_effects"] == ["blur", "auto-exposure", "noise"]
        assert meta["fx"]["blur_px_max"] > 0 and meta["fx"]["gain_min"] <= meta["fx"]["gain_max"]
        assert meta["clean"] == {
            "camera_effects": [],
            "gain_min": 1.0,
            "gain_max": 1.0,
            "blur_px_mean": 0.0,
            "blur_px_max": 0.0,
        }
    with pytest.raises(SynthInputError, match="exposure_ms"):
        synth_command(motions, tmp_path / "bad", exposure_ms=-1.0, progress=False)


def test_resume_skips_finished_work_and_clears_half_written_folders(dataset, motions, tmp_path):
    out = tmp_path / "ds"
    shutil.copytree(dataset, out)
    victim = load_manifest(out)[0]["id"]
    shutil.rmtree(out / "sequences" / victim)
    stale = out / "sequences" / f".tmp-{victim}-0of1"
    stale.mkdir()
    (stale / "video.mp4").write_bytes(b"half")
    (out / "manifest.jsonl").unlink()
    report = synthesize(motions, out, CONFIG, progress=False)
    assert report.written == 1 and report.rejected == 0 and report.skipped == 4
    assert not stale.exists()
    assert (out / "manifest.jsonl").read_text() == (dataset / "manifest.jsonl").read_text()
    np.testing.assert_array_equal(
        MotionClip.load(out / "sequences" / victim / "motion.npz").joints,
        MotionClip.load(dataset / "sequences" / victim / "motion.npz").joints,
    )


def test_an_interrupted_sequence_never_looks_finished(motions, tmp_path, monkeypatch):
    import egoego_lib.synth.sequence as sequence

    def crash(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(sequence, "save_depth", crash)
    with pytest.raises(KeyboardInterrupt):
        synthesize(motions, tmp_path, CONFIG, progress=False)
    assert not any((tmp_path / "sequences").iterdir())  # neither final nor temporary folders
    monkeypatch.undo()
    report = synthesize(motions, tmp_path, CONFIG, progress=False)
    assert report.written == len(load_manifest(tmp_path))


def test_shards_together_make_the_whole_dataset(dataset, motions, tmp_path):
    for i in range(2):
        synthesize(motions, tmp_path, CONFIG, shard=(i, 2), progress=False)
    assert (tmp_path / "manifest.jsonl").read_text() == (dataset / "manifest.jsonl").read_text()


def test_file_scene_and_command_function(motions, tmp_path):
    trimesh = pytest.importorskip("trimesh")
    room = trimesh.creation.box(extents=(5.0, 6.0, 2.6))
    room.apply_translation((0, 0, 1.3))
    room.invert()
    path = tmp_path / "room.ply"
    room.export(path)
    out = tmp_path / "ds"
    summary = synth_command(
        motions, out, scenes=1, seed=1, size=48, scene_files=(path,), flow=True, depth=False, progress=False
    )
    manifest = load_manifest(out)
    assert summary["dataset"]["sequences"] == len(manifest) > 0
    assert {m["scene_kind"] for m in manifest} <= {"file", "procedural"}
    info = json.loads((out / "dataset.json").read_text())
    assert [s["kind"] for s in info["scenes"]] == ["procedural", "file"]
    seq = out / manifest[0]["path"]
    assert not (seq / "depth.npz").exists() and "depth" not in manifest[0]["files"]
    with np.load(seq / "flow.npz") as f:
        assert f["flow"].shape == (manifest[0]["frames"] - 1, 48, 48, 2)
        assert np.isfinite(f["flow"]).mean() > 0.99  # a closed room: every pixel has depth


def test_bad_inputs_name_the_file(motions, dataset, tmp_path):
    with pytest.raises(SynthInputError, match="nowhere"):
        synthesize(tmp_path / "nowhere", tmp_path / "o1", CONFIG, progress=False)
    (tmp_path / "empty").mkdir()
    with pytest.raises(SynthInputError, match=r"empty.*no \.npz"):
        synthesize(tmp_path / "empty", tmp_path / "o2", CONFIG, progress=False)
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "corrupt.npz").write_bytes(b"not a zip")
    with pytest.raises(SynthInputError, match=r"corrupt\.npz"):
        synthesize(bad, tmp_path / "o3", CONFIG, progress=False)
    short = tmp_path / "short"
    short.mkdir()
    procedural_walk(40).save(short / "tiny.npz")
    with pytest.raises(SynthInputError, match=r"tiny\.npz.*too short"):
        synthesize(short, tmp_path / "o4", CONFIG, progress=False)
    with pytest.raises(SynthInputError, match=r"nothing to synthesize: all 1 motions were rejected"):
        synthesize(short, tmp_path / "o4", replace(CONFIG, skip_short=True), progress=False)
    assert not (tmp_path / "o4").exists()  # --skip-short rejecting everything writes no empty dataset
    before = (dataset / "dataset.json").read_text()
    with pytest.raises(SynthInputError, match="different config_digest"):
        synthesize(motions, dataset, replace(CONFIG, seed=9), progress=False)
    assert (dataset / "dataset.json").read_text() == before
    with pytest.raises(SynthInputError, match=r"scene\.xyz.*not found"):
        synthesize(
            motions,
            tmp_path / "o5",
            replace(CONFIG, scene_files=(str(tmp_path / "scene.xyz"),)),
            progress=False,
        )
    (tmp_path / "walls.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 0 1\nf 1 2 3\n")  # one vertical triangle
    with pytest.raises(ValueError, match=r"walls\.obj.*no floor"):
        synthesize(
            motions,
            tmp_path / "o7",
            replace(CONFIG, scene_files=(str(tmp_path / "walls.obj"),)),
            progress=False,
        )
    with pytest.raises(SynthInputError, match="shard"):
        synth_command(motions, tmp_path / "o6", shard="2/2", progress=False)


BARREL = "opencv:-0.3,0.08,0.0,0.0"


def test_a_lens_records_wider_distorted_frames_that_slam_undistorts(motions, tmp_path):
    """--lens: every pixel of the distorted video and depth shows what the pinhole render shows along the same
    ray (the corners see past the pinhole frame's edge); camera.json records the lens, so load_input and the
    flow features undistort with it; a pinhole config keeps its digest."""
    from egoego_lib.slam import load_input
    from egoego_lib.slam.intrinsics import Intrinsics
    from egoego_lib.slam.lens import Lens, _grid, _undistort_points

    assert "lens" not in CONFIG.to_json(), "datasets from before the lens keep their digest"
    clean = replace(CONFIG, **camera_options("clean"), scenes=1, test_fraction=0.0)
    wide = replace(clean, lens=BARREL)
    assert wide.render_camera.width > wide.camera.width and wide.render_camera.fy == pytest.approx(32.0)
    for root, cfg in ((tmp_path / "pin", clean), (tmp_path / "lens", wide)):
        synthesize(motions, root, cfg, progress=False)
    row = load_manifest(tmp_path / "lens")[0]
    pin, lens = (load_sequence(tmp_path / n / row["path"]) for n in ("pin", "lens"))
    cam = json.loads((lens.folder / "camera.json").read_text())
    assert cam["lens"] == Lens.parse(BARREL).spec() and cam["fx"] == pytest.approx(32.0)
    assert json.loads((tmp_path / "lens" / "dataset.json").read_text())["config"]["lens"] == BARREL
    assert lens.frames().shape == pin.frames().shape and lens.depth().shape == pin.depth().shape
    # where each lens pixel's ray meets the pinhole image
    K = Intrinsics.from_fov(90.0, 64, 64)
    xy = _undistort_points(_grid(64, 64), K, Lens.parse(BARREL)).reshape(64, 64, 2)
    uv = np.rint(xy * 32.0 + 31.5).astype(int)
    inside = ((uv >= 0) & (uv < 64)).all(-1)
    assert 0.3 < inside.mean() < 0.95, "the barrel lens sees past the pinhole frame at its corners"
    d_pin, d_lens = pin.depth(), lens.depth()
    sampled = d_pin[:, uv[..., 1].clip(0, 63), uv[..., 0].clip(0, 63)]
    err = np.abs(sampled - d_lens)[:, inside]
    assert np.median(err) < 0.01 and np.mean(err < 0.05) > 0.95, (np.median(err), np.mean(err < 0.05))
    assert np.abs(d_lens[:, 32, 32] - d_pin[:, 32, 32]).max() < 0.02  # the centre is not moved
    inp = load_input(lens.folder)
    assert inp.lens == cam["lens"] and inp.frames.shape[1:3] == (64, 64)
    frames, K_new = lens.pinhole_frames()
    assert frames.shape == lens.frames().shape and K_new[0, 0] == pytest.approx(inp.intrinsics.fx)
    with pytest.raises(SynthInputError, match="lens"):
        synth_command(motions, tmp_path / "bad", lens="opencv:-0.3", progress=False)
    with pytest.raises(SynthInputError, match="flow"):
        synth_command(motions, tmp_path / "bad", lens=BARREL, flow=True, progress=False)


def test_photo_textures_are_recorded_with_their_licences(motions, tmp_path):
    """--textures photos: the same placements in rooms surfaced with the scikit-image photographs;
    dataset.json lists every photograph's source and licence (a noise dataset lists none)."""
    synth_command(motions, tmp_path / "photos", scenes=1, size=64, textures="photos", progress=False)
    info = json.loads((tmp_path / "photos" / "dataset.json").read_text())
    assert info["config"]["procedural"]["textures"] == "photos"
    names = {t["image"] for t in info["texture_sources"]}
    assert {"brick", "gravel", "coffee"} <= names and all(t["licence"] for t in info["texture_sources"])
    synth_command(motions, tmp_path / "noise", scenes=1, size=64, progress=False)
    plain = json.loads((tmp_path / "noise" / "dataset.json").read_text())
    assert "texture_sources" not in plain and "textures" not in plain["config"]["procedural"]
    rows = load_manifest(tmp_path / "photos")
    assert [r["id"] for r in rows] == [r["id"] for r in load_manifest(tmp_path / "noise")]
    a, b = (load_sequence(tmp_path / n / rows[0]["path"]) for n in ("photos", "noise"))
    np.testing.assert_array_equal(a.T_world_cam, b.T_world_cam)
    assert np.abs(a.frames().astype(float) - b.frames()).mean() > 5.0
    with pytest.raises(SynthInputError, match="textures"):
        synth_command(motions, tmp_path / "bad", textures="marble", progress=False)  # type: ignore[arg-type]
