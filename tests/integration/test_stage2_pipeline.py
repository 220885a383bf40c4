"""Stage 2 end to end: the sliding-window pipeline's geometry (with an oracle model it must give back the
ground truth exactly), the head-track entry point, the train and evaluate commands, the metrics JSON."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest
import torch

from egoego_lib.body import canonicalize, to_pose_vector
from egoego_lib.conventions import HEAD
from egoego_lib.eval.metrics import PAPER_METRICS, evaluate_motion
from egoego_lib.eval.stage2 import (
    evaluate_stage2_command,
    sampler_tradeoff,
    seam_frames,
    seam_report,
    table3_markdown,
)
from egoego_lib.models import SamplerConfig
from egoego_lib.motion import MotionClip, load_clips
from egoego_lib.paths import DATA_TINY
from egoego_lib.pipeline import (
    Stage2Options,
    Stage2Predictor,
    body_from_head_track,
    head_of,
    load_head_track,
    save_head_track,
    window_starts,
)
from egoego_lib.pipeline.guidance import ContactGuidance, settle_body
from egoego_lib.train import load_run, train_command
from tests.unit.test_train import small_data


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The three models, trained for a few steps through the CLI function (tiny profile)."""
    root = tmp_path_factory.mktemp("stage2")
    data = small_data(root / "data")
    out = {}
    for kind in ("diffusion", "avatarposer", "kinpoly_head"):
        rc = train_command(
            kind, profile="tiny", out=root / kind, data=[data], steps=3, batch_size=4, progress=False
        )
        assert rc == 0
        out[kind] = root / kind
    rc = train_command(
        "diffusion",
        profile="tiny",
        out=root / "official",
        data=[data],
        steps=3,
        batch_size=4,
        representation="official",
        progress=False,
    )
    assert rc == 0
    out["official"] = root / "official"
    return data, out


def _oracle(predictor: Stage2Predictor, clip: MotionClip, T: int):
    """Make the predictor's model return the ground-truth window (in the run's representation, normalized)."""
    J, R = clip.joints.astype(np.float64)[:T], clip.rotations.astype(np.float64)[:T]
    o = predictor.options
    starts = iter(window_starts(T, o.window, o.overlap + o.blend))
    codec = predictor.codec

    def model(cond, valid, prefix, generator, guide=None):
        s = next(starts)
        e = min(s + predictor.options.window, T)
        x = np.zeros((predictor.options.window, 198))
        if predictor.representation == "official":
            cj, cr, _ = canonicalize(J[s:e], R[s:e])
            x[: e - s] = predictor.normalizer.normalize(to_pose_vector(cj, cr))
        else:
            frame = codec.frame(J[s, HEAD], R[s, HEAD])
            x[: e - s] = codec.encode(J[None, s:e], R[None, s:e], J[s:e, HEAD], frame)[0]
        if prefix is not None:  # the stitched prefix must be the previous window's result, re-canonicalized
            np.testing.assert_allclose(prefix[0].numpy(), x[: prefix.shape[1]], atol=1e-4)
        return torch.from_numpy(x).float()[None].expand(cond.shape[0], -1, -1)

    predictor._model_predict = model  # type: ignore[method-assign]
    return J, R


@pytest.mark.parametrize("T", [2, 5, 119, 120, 121, 250, 400])
@pytest.mark.parametrize(("joints", "blend"), [("fk", 0), ("predicted", 0), ("fk", 10)])
@pytest.mark.parametrize("run", ["diffusion", "official"])
def test_oracle_model_reproduces_the_clip_through_windows(runs, T, joints, blend, run):
    """Both representations: the windowing, stitching and decoding give back the ground truth exactly."""
    clip = load_clips(DATA_TINY, "train")[1]  # 01_03, 1128 frames
    options = Stage2Options(joints=joints, blend=blend, foot_lock="off")
    predictor = Stage2Predictor(load_run(runs[1][run]), options)
    assert predictor.representation == ("official" if run == "official" else "head_relative")
    J, R = _oracle(predictor, clip, T)
    out = predictor.predict(J[:, HEAD], R[:, HEAD], num_samples=2)
    assert out.joints.shape == (2, T, 22, 3) and out.rotations.shape == (2, T, 22, 3, 3)
    np.testing.assert_allclose(out.joints, np.broadcast_to(J, out.joints.shape), atol=2e-4)
    np.testing.assert_allclose(out.rotations, np.broadcast_to(R, out.rotations.shape), atol=2e-4)


def test_contact_guidance_runs_in_the_head_relative_sampler_and_after_any_model(runs):
    """Default options guide a head-relative diffusion run's sampler (a different, still head-exact
    body), never the release's representation or a baseline; mode "after" settles any finished body."""
    clip = load_clips(DATA_TINY, "train")[1]  # 01_03, two windows of it
    p, R = head_of(clip.slice(0, 150))
    off = Stage2Options(contact_guidance=ContactGuidance(strength=0.0), foot_lock="off")
    on = replace(off, contact_guidance=ContactGuidance())
    assert ContactGuidance().enabled and Stage2Options().contact_guidance == ContactGuidance()
    for name, guided in (("diffusion", True), ("official", False), ("avatarposer", False)):
        assert Stage2Predictor(load_run(runs[1][name]), on).guided is guided, name
    run = load_run(runs[1]["diffusion"])
    plain = Stage2Predictor(run, off).predict(p, R, 2, seed=4)
    guided = Stage2Predictor(run, on).predict(p, R, 2, seed=4)
    assert np.abs(guided.joints - plain.joints).max() > 1e-4
    np.testing.assert_allclose(guided.joints[:, :, HEAD], np.broadcast_to(p, (2, *p.shape)), atol=1e-9)
    after = replace(off, contact_guidance=ContactGuidance(mode="after"))
    ap = load_run(runs[1]["avatarposer"])
    base = Stage2Predictor(ap, off).predict(p, R, 1)
    settled = Stage2Predictor(ap, after).predict(p, R, 1)
    np.testing.assert_allclose(settled.joints, settle_body(base.joints, ContactGuidance()), atol=1e-9)
    with pytest.raises(ValueError, match="joints='fk'"):
        Stage2Predictor(ap, replace(after, joints="fk"))


def test_window_starts_cover_the_input_with_the_official_overlap():
    assert window_starts(120) == [0]
    assert window_starts(121) == [0, 110]
    assert window_starts(400) == [0, 110, 220, 330]
    assert window_starts(10) == [0]
    assert Stage2Options().stride == 100 and Stage2Options(blend=0).stride == 110  # default adds a cross-fade
    assert window_starts(400, 120, 20) == [0, 100, 200, 300]
    with pytest.raises(ValueError, match="overlap"):
        Stage2Options(overlap=60, blend=60)


def test_head_track_entry_point(runs, tmp_path):
    clip = load_clips(DATA_TINY, "test")[0]
    p, R = head_of(clip)
    path = save_head_track(tmp_path / "head.npz", p, R)
    p2, R2 = load_head_track(path)
    np.testing.assert_allclose(p2, p, atol=1e-9)
    np.testing.assert_allclose(R2, R, atol=1e-6)
    samples = body_from_head_track(runs[1]["diffusion"], path, num_samples=3, seed=1)
    assert samples.joints.shape == (3, clip.num_frames, 22, 3)
    assert np.isfinite(samples.joints).all()
    assert np.abs(samples.joints[0] - samples.joints[1]).max() > 1e-4  # several different samples
    c = samples.clip(0)  # MotionClip-compatible, with IK'd local rotations
    assert c.local_rotations().shape == (clip.num_frames, 22, 3, 3)
    fk = body_from_head_track(
        runs[1]["diffusion"], path, num_samples=1, options=Stage2Options(joints="fk", foot_lock="off")
    )
    assert (
        fk.clip(0).fk_residual() < 1e-4
    )  # joints="fk": positions follow the rotations on the canonical body
    np.testing.assert_allclose(fk.joints[0, :, HEAD], p, atol=1e-9)  # hung from the given head
    np.savez(
        tmp_path / "bad.npz",
        t=np.arange(5) / 30,
        p=np.zeros((5, 3)),
        q_wxyz=np.tile([1.0, 0, 0, 0], (5, 1)),
        frame="camera",
    )
    with pytest.raises(ValueError, match="frame"):
        load_head_track(tmp_path / "bad.npz")
    np.savez(
        tmp_path / "slow.npz", t=np.arange(5) / 10, p=np.zeros((5, 3)), q_wxyz=np.tile([1.0, 0, 0, 0], (5, 1))
    )
    with pytest.raises(ValueError, match="30 fps"):
        load_head_track(tmp_path / "slow.npz")


def test_evaluate_command_writes_the_metrics_json(runs, tmp_path):
    data, run_dirs = runs
    out = tmp_path / "metrics.json"
    rc = evaluate_stage2_command(data, list(run_dirs.values()), out, samples=2, steps=3, progress=False)
    assert rc == 0
    res = json.loads(out.read_text())
    expected = {
        "diffusion",
        "diffusion best-of-2 (oracle)",
        "avatarposer",
        "kinpoly_head",
        "diffusion [whole]",
        "diffusion best-of-2 (oracle) [whole]",
        "avatarposer [whole]",
        "kinpoly_head [whole]",
        "_meta",
        "_per_clip",
    }
    official = "diffusion (official repr.)"
    expected |= {official, f"{official} best-of-2 (oracle)", f"{official} [whole]"}
    expected |= {f"{official} best-of-2 (oracle) [whole]"}
    assert set(res) == expected
    for key in expected - {"_meta", "_per_clip"}:
        assert set(PAPER_METRICS) <= set(res[key]) and all(math.isfinite(res[key][m]) for m in PAPER_METRICS)
    assert res["diffusion best-of-2 (oracle)"]["MPJPE"] <= res["diffusion"]["MPJPE"] + 1e-9
    assert res["diffusion"]["APD"] > 0
    meta = res["_meta"]
    assert {"profile", "data", "git", "seed", "samples", "protocol"} <= set(meta)
    assert (
        meta["samples"] == 2
        and meta["profile"] == "tiny"
        and set(meta["clips"]) == {p.stem for p in data.glob("*.npz")}
    )
    # per-clip numbers average to the reported ones (metrics per sequence, then averaged)
    per = res["_per_clip"]["avatarposer"]
    assert np.mean([v["MPJPE"] for v in per.values()]) == pytest.approx(res["avatarposer"]["MPJPE"])
    # single-sample numbers are the mean of each draw's metrics, recomputable from the samples
    clip = MotionClip.load(data / "humanoid3d_kick.npz")
    pred = Stage2Predictor.from_run(run_dirs["avatarposer"])
    s = pred.predict(*head_of(clip.slice(0, min(120, clip.num_frames))), 1)
    direct = evaluate_motion(s.joints[0], s.rotations[0], clip.joints[:120], clip.rotations[:120])
    assert per["humanoid3d_kick"]["MPJPE"] == pytest.approx(direct["MPJPE"], rel=1e-6)
    table = table3_markdown(res)
    assert "AvatarPoser (paper)" in table and "124.70" in table and "oracle" in table


def test_seams_are_where_windows_hand_over():
    assert seam_frames(400, Stage2Options(blend=0)) == [120, 230, 340]  # the release: prefix, then own frames
    assert seam_frames(400, Stage2Options()) == [110, 120, 210, 220, 310, 320]  # start and end of each fade
    assert seam_frames(100, Stage2Options()) == []


def test_sampler_tradeoff_and_seam_report_run(runs):
    run = load_run(runs[1]["diffusion"])
    clip = load_clips(DATA_TINY, "train")[0].slice(0, 260)
    rows = sampler_tradeoff(
        run, [clip], [SamplerConfig("ddim", 2), SamplerConfig("ddim", 4)], samples=2, repeats=1
    )
    assert [r["sampler"] for r in rows] == ["DDIM-2", "DDIM-4"] and [r["evaluations"] for r in rows] == [2, 4]
    assert all(r["seconds_per_window"] > 0 and r["MPJPE_oracle"] <= r["MPJPE"] + 1e-9 for r in rows)
    report = seam_report(
        Stage2Predictor(run, Stage2Options(sampler=SamplerConfig("ddim", 2))), [clip], samples=2
    )
    assert report["clips"] == 1 and report["Accel_at_seams"] > 0 and report["Accel_gt_at_seams"] > 0


@pytest.mark.parametrize("which", ["diffusion", "official"])
def test_the_diffusion_views_show_the_true_window_at_step_0_and_the_sample_at_the_end(runs, which):
    from egoego_lib.pipeline.diffusion_views import noised_bodies, reverse_process

    data, out = runs
    clip = load_clips(data)[0].slice(0, 40)
    predictor = Stage2Predictor(load_run(out[which]), Stage2Options(foot_lock="off", joints="predicted"))
    noised = noised_bodies(predictor, clip, [0, 500, 999], seed=3)
    assert list(noised) == [0, 500, 999] and noised[0].shape == (40, 22, 3)
    # step 0 is the data itself (up to the 1 - a_0 ~ 4e-5 of noise the cosine schedule leaves there)
    assert np.abs(noised[0] - clip.joints).max() < 0.02
    assert np.abs(noised[999] - clip.joints).mean() > 10 * np.abs(noised[0] - clip.joints).mean()
    with pytest.raises(ValueError, match="diffusion steps"):
        noised_bodies(predictor, clip, [1000])
    sampler = SamplerConfig("ddim", 5)
    seen = reverse_process(predictor, clip, sampler, keep=[999, 600, 0, 1], seed=7)
    # 600 and 1 snap to the visited 500 and 0 (DDIM-5 visits 999, 749, 500, 250, 0), in visiting order
    assert list(seen) == [999, 500, 0]
    body = Stage2Predictor(
        load_run(out[which]), Stage2Options(sampler=sampler, foot_lock="off", joints="predicted")
    ).predict(*head_of(clip), 1, seed=7)
    np.testing.assert_allclose(seen[0], body.joints[0], atol=1e-5)  # the last x0 estimate is the sample


def test_best_of_n_never_rises_with_n_and_starts_at_one_draw(runs):
    from egoego_lib.eval.stage2 import best_of_n_curve

    data, out = runs
    clips = [c.slice(0, 30) for c in load_clips(data)[:2]]
    predictor = Stage2Predictor(load_run(out["diffusion"]), Stage2Options(sampler=SamplerConfig("ddim", 3)))
    curve = best_of_n_curve(predictor, clips, 4, seed=1)
    assert curve.shape == (2, 4) and np.all(np.diff(curve, axis=1) <= 0)
    one = predictor.predict(*head_of(clips[0]), 4, seed=1)
    first = evaluate_motion(one.joints[0], one.rotations[0], clips[0].joints, clips[0].rotations)["MPJPE"]
    assert curve[0, 0] == pytest.approx(first)
    assert curve[0, 3] == pytest.approx(
        min(
            evaluate_motion(one.joints[i], one.rotations[i], clips[0].joints, clips[0].rotations)["MPJPE"]
            for i in range(4)
        )
    )
