"""Stage 1 end to end on a micro ARES dataset: GravityNet and HeadNet trained through the one loop, the
`egoego head` command on a sequence folder and on a raw video (its track feeds stage 2), the bad-input
paths (clear errors or degraded results with a warning), and the Table 2 / 4 evaluation with its relations."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace

import numpy as np
import pytest

from egoego_lib.eval.stage1 import evaluate_stage1, relations, table2_markdown, table4_markdown
from egoego_lib.models import SamplerConfig
from egoego_lib.paths import DATA_TINY
from egoego_lib.pipeline import Stage1Models, Stage1Warning, estimate_head, head_command
from egoego_lib.pipeline import stage1 as stage1_mod
from egoego_lib.pipeline.stage2 import Stage2Options, body_from_head_track, load_head_track
from egoego_lib.render.io import write_video
from egoego_lib.slam import SlamError
from egoego_lib.synth import SynthConfig, ensure_dataset, load_manifest, slam_cache_dir
from egoego_lib.synth import cache as cache_mod
from egoego_lib.train import resolve_config, train, train_command
from tests.unit.test_train import small_data

CLIPS = ("humanoid3d_walk", "humanoid3d_spin", "humanoid3d_run")


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    """A micro ARES dataset (3 clips, 2 rooms, 160 px) in a private cache, and two micro runs."""
    root = tmp_path_factory.mktemp("stage1")
    mp = pytest.MonkeyPatch()
    mp.setattr(cache_mod, "CACHE", root / "cache")
    mp.setattr(cache_mod, "ARES_CACHE", root / "cache" / "ares")
    motions = root / "motions"
    motions.mkdir()
    for name in CLIPS:
        shutil.copy(DATA_TINY / "clips" / f"{name}.npz", motions / f"{name}.npz")
    cfg = SynthConfig(seed=0, scenes=2, test_fraction=0.5, size=160, skip_short=True, depth=False)
    dataset = ensure_dataset(motions, cfg)
    assert ensure_dataset(motions, cfg) == dataset  # the second call reuses the cached folder
    rows = load_manifest(dataset)
    assert {r["split"] for r in rows} == {"train", "test"}
    # GravityNet: through the CLI function (tiny profile, a few steps)
    rc = train_command(
        "gravitynet",
        profile="tiny",
        out=root / "gravitynet",
        data=[small_data(root / "clips")],
        steps=15,
        progress=False,
    )
    assert rc == 0
    # HeadNet: on the micro dataset's train rooms (no exclusions: these are not ARES-tiny's test motions)
    hcfg = resolve_config("headnet", "tiny", data=[dataset], steps=25, batch_size=4)
    hcfg = replace(hcfg, data=replace(hcfg.data, exclude_windows=()), checkpoint_every=25, log_every=5)
    run = train(hcfg, root / "headnet", progress=False)
    assert run.history[-1]["loss"] < run.history[0]["loss"]
    models = Stage1Models.load(root / "gravitynet", root / "headnet")
    yield root, dataset, rows, models
    mp.undo()


def test_head_command_on_a_sequence_folder_feeds_stage_2(world, tmp_path, capsys):
    root, dataset, rows, _ = world
    test = next(r for r in rows if r["split"] == "test")
    out = tmp_path / "head.npz"
    rc = head_command(
        dataset / test["path"],
        out,
        gravitynet=root / "gravitynet",
        headnet=root / "headnet",
        slam_cache=slam_cache_dir(dataset, test["id"]),
    )
    assert rc == 0
    p, _R = load_head_track(out)
    assert p.shape == (test["frames"], 3) and np.isfinite(p).all()
    summary = json.loads(out.with_suffix(".json").read_text())
    assert (
        summary["protocol"] == "gt_free"
        and summary["scale_m_per_unit"] > 0
        and summary["frames"] == test["frames"]
    )
    assert abs(p[0, 2] - summary["height_prior_m"]) < 1e-6  # GT-free: frame 0 at the height prior
    # the official protocol on the same folder uses the ground truth it finds there
    assert (
        head_command(
            dataset / test["path"],
            tmp_path / "official.npz",
            protocol="official",
            gravitynet=root / "gravitynet",
            headnet=root / "headnet",
            slam_cache=slam_cache_dir(dataset, test["id"]),
        )
        == 0
    )
    # video -> head -> body: the track is what stage 2 reads
    stage2 = tmp_path / "diffusion"
    assert (
        train_command(
            "diffusion",
            profile="tiny",
            out=stage2,
            data=[small_data(tmp_path / "c")],
            steps=2,
            progress=False,
        )
        == 0
    )
    body = body_from_head_track(stage2, out, options=Stage2Options(sampler=SamplerConfig("ddim", 2)))
    assert body.joints.shape == (1, test["frames"], 22, 3)
    capsys.readouterr()


def test_raw_video_needs_intrinsics_and_gets_the_gt_free_protocol(world, tmp_path, capsys):
    root, dataset, rows, _ = world
    test = next(r for r in rows if r["split"] == "test")
    video = tmp_path / "mine.mp4"
    shutil.copy(dataset / test["path"] / "video.mp4", video)
    runs = {"gravitynet": root / "gravitynet", "headnet": root / "headnet"}
    # no intrinsics and a camera that never moves: no focal length to estimate (a moving one gets one,
    # tests/integration/test_slam_focal.py)
    texture = np.random.default_rng(0).integers(0, 255, (1, 64, 64, 3), dtype=np.uint8)
    still = write_video(tmp_path / "still.mp4", texture.repeat(40, axis=0))
    assert head_command(still, tmp_path / "a.npz", **runs) == 2
    assert "estimate the focal length" in capsys.readouterr().err
    assert head_command(video, tmp_path / "b.npz", protocol="official", fov=90.0, **runs) == 2
    assert "ground-truth" in capsys.readouterr().err
    assert head_command(video, tmp_path / "c.npz", fov=90.0, **runs) == 0
    summary = json.loads((tmp_path / "c.json").read_text())
    assert any("T_HEAD_CAM" in w for w in summary["warnings"])  # no camera.json: says what it assumed
    assert load_head_track(tmp_path / "c.npz")[0].shape == (test["frames"], 3)


def test_bad_videos_give_clear_errors(world, tmp_path, capsys):
    root = world[0]
    runs = {"gravitynet": root / "gravitynet", "headnet": root / "headnet", "fov": 90.0}
    (tmp_path / "junk.mp4").write_bytes(b"this is not a video")
    assert head_command(tmp_path / "junk.mp4", tmp_path / "o.npz", **runs) == 2
    assert "not a readable video" in capsys.readouterr().err
    write_video(tmp_path / "one.mp4", np.full((1, 64, 64, 3), 128, np.uint8))
    assert head_command(tmp_path / "one.mp4", tmp_path / "o.npz", **runs) == 2
    assert "at least 2 frames" in capsys.readouterr().err
    write_video(tmp_path / "black.mp4", np.zeros((10, 64, 64, 3), np.uint8))
    assert head_command(tmp_path / "black.mp4", tmp_path / "o.npz", **runs) == 2
    assert "black or textureless" in capsys.readouterr().err
    assert head_command(tmp_path / "nowhere.mp4", tmp_path / "o.npz", **runs) == 2
    assert head_command(tmp_path / "junk.mp4", tmp_path / "o.txt", **runs) == 2


def test_slam_failure_degrades_to_headnet_alone_with_a_warning(world, monkeypatch):
    _, dataset, rows, models = world
    test = next(r for r in rows if r["split"] == "test")

    def fail(*args, **kwargs):
        raise SlamError("nothing registered (simulated)")

    monkeypatch.setattr(stage1_mod, "run_slam", fail)
    with pytest.warns(Stage1Warning, match="SLAM failed"):
        est = estimate_head(dataset / test["path"], models)
    assert est.rows == {} and est.evidence.up_slam is None
    assert est.track.p.shape == (test["frames"], 3) and np.isfinite(est.track.p).all()
    steps = np.linalg.norm(np.diff(est.track.p, axis=0), axis=1)
    np.testing.assert_allclose(steps, est.evidence.step, atol=1e-9)  # dead reckoning on HeadNet's steps


def test_slam_failure_on_a_video_without_motion_is_refused_or_marked(world, monkeypatch):
    """A static camera: SLAM fails and HeadNet alone would invent a walk. strict refuses; otherwise the
    estimate is marked unreliable, says so in a warning, and its summary is strict JSON."""
    from egoego_lib.atomic import dumps_strict
    from egoego_lib.pipeline.stage1 import NoMotionError
    from egoego_lib.slam.inputs import load_input

    _, dataset, rows, models = world
    test = next(r for r in rows if r["split"] == "test")

    def fail(*args, **kwargs):
        raise SlamError("no initial image pair (simulated)")

    monkeypatch.setattr(stage1_mod, "run_slam", fail)
    inp = load_input(dataset / test["path"])
    still = replace(inp, frames=np.repeat(inp.frames[:1], inp.num_frames, axis=0))
    with pytest.raises(
        NoMotionError, match=r"no head track: SLAM failed .* consecutive frames barely change"
    ):
        estimate_head(still, models, strict=True)
    with pytest.warns(Stage1Warning, match="UNRELIABLE head track"):
        est = estimate_head(still, models, strict=False)
    assert not est.reliable and est.summary()["reliable"] is False
    parsed = json.loads(dumps_strict(est.summary()), parse_constant=lambda c: pytest.fail(f"bare {c}"))
    assert parsed["scale_m_per_unit"] is None  # NaN without SLAM: null, not NaN
    with pytest.warns(Stage1Warning, match="SLAM failed"):
        assert estimate_head(inp, models, strict=True).reliable  # the moving original: HeadNet alone, kept


def test_tables_and_relations_on_the_test_rooms(world):
    _, dataset, _, models = world
    metrics, results = evaluate_stage1(dataset, models, "test", progress=False)
    for v in ("official", "gt_free", "gt_free+yaw"):
        for r in ("slam", "slam+S", "slam+S+G", "full"):
            assert np.isfinite(metrics[f"{v}/{r}"]["T_head"]) and np.isfinite(metrics[f"{v}/{r}"]["O_head"])
    rel = relations(metrics)
    assert set(rel) == {"official", "gt_free", "gt_free+yaw"}
    assert all(isinstance(x["holds"], bool) for rs in rel.values() for x in rs.values())
    assert rel == metrics["_relations"]
    # the yaw oracle can only help the rotation error
    assert metrics["gt_free+yaw/full"]["O_head"] <= metrics["gt_free/full"]["O_head"] + 1e-9
    assert {"profile", "data", "git", "seed"} <= set(metrics["_meta"])
    assert "411.33" in table4_markdown(metrics) and "176.5" in table2_markdown(metrics)
    assert len(results) == len(metrics["_meta"]["sequences"]) >= 1
