"""The video baselines (PoseReg, Kinpoly-OF): the pose state and its decoding, the models' shapes and
causality, the one training loop on their task (loss decreases, resume matches, strict loading), the
inference API, and the profiles (the same ARES sequences as HeadNet)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from egoego_lib.conventions import PELVIS, R_WORLD_REST
from egoego_lib.geometry.gravity import yaw_rotation
from egoego_lib.models import (
    FlowFeatureConfig,
    KinpolyOFConfig,
    PoseRegConfig,
    StepRandom,
    build_model,
    model_config_from_dict,
    model_preset,
    to_dict,
)
from egoego_lib.models.video_baselines import BODY_DIMS, VEL_DIMS, decode_state, heading_yaw, video_targets
from egoego_lib.motion.clip import MotionClip
from egoego_lib.paths import DATA_TINY
from egoego_lib.pipeline.video_baselines import StartPose, VideoBaselinePredictor, predict_video_baseline
from egoego_lib.train import (
    CheckpointError,
    TrainConfig,
    default_config,
    load_run,
    load_state_strict,
    read_checkpoint,
    train,
    video_data,
)
from egoego_lib.train.config import HeadDataConfig

FEATS = FlowFeatureConfig(grid=2, rigid_fit=False)  # 20-d features: enough for a synthetic task
MICRO = {
    "posereg": PoseRegConfig(features=FEATS, window=20, embed=16, hidden=16, n_layers=1, mlp=(16,)),
    "kinpoly_of": KinpolyOFConfig(features=FEATS, window=20, hidden=32, n_layers=1),
}
CLIPS = ("humanoid3d_walk", "humanoid3d_cartwheel", "humanoid3d_spin", "01_01")


def clip(name: str, frames: int = 90) -> MotionClip:
    c = MotionClip.load(DATA_TINY / "clips" / f"{name}.npz")
    return c.slice(0, min(frames, c.num_frames))


# --- the pose state ------------------------------------------------------------------------------------
@given(st.floats(-np.pi, np.pi), st.floats(-0.5, 0.5))
@settings(max_examples=20, deadline=None)
def test_heading_is_exact_for_an_upright_body(yaw, tilt):
    R = yaw_rotation(yaw) @ R_WORLD_REST
    assert heading_yaw(R) == pytest.approx(yaw, abs=1e-9)
    # leaning forwards or back (about the body's left axis) does not change the heading
    left = R[:, 0]
    K = np.array([[0, -left[2], left[1]], [left[2], 0, -left[0]], [-left[1], left[0], 0]])
    lean = np.eye(3) + np.sin(tilt) * K + (1 - np.cos(tilt)) * K @ K
    assert heading_yaw(lean @ R) == pytest.approx(yaw, abs=1e-6)


@pytest.mark.parametrize("name", CLIPS)
def test_pose_state_decodes_back_to_the_motion(name):
    c = clip(name)
    body, vel = video_targets(c.joints, c.rotations)
    assert body.shape == (c.num_frames, BODY_DIMS) and vel.shape == (c.num_frames - 1, VEL_DIMS)
    j, R = decode_state(body, vel, c.joints[0, PELVIS, :2], heading_yaw(c.rotations[0, PELVIS]))
    np.testing.assert_allclose(j, c.joints, atol=1e-5)
    np.testing.assert_allclose(R, c.rotations, atol=1e-5)


@given(st.floats(-np.pi, np.pi), st.floats(-3, 3), st.floats(-3, 3))
@settings(max_examples=15, deadline=None)
def test_pose_state_ignores_where_the_subject_stands_and_faces(yaw, x, y):
    c = clip("humanoid3d_spin", 40)
    moved = c.with_rigid(yaw_rotation(yaw), np.array([x, y, 0.0]))
    a, b = video_targets(c.joints, c.rotations), video_targets(moved.joints, moved.rotations)
    np.testing.assert_allclose(a[0], b[0], atol=1e-5)
    np.testing.assert_allclose(a[1], b[1], atol=1e-4)


def test_start_poses_place_the_trajectory():
    c = clip("humanoid3d_walk")
    body, vel = video_targets(c.joints, c.rotations)
    s = StartPose.from_motion(c.joints, c.rotations)
    assert s.body is not None and np.allclose(s.body, body[0])
    j, _ = decode_state(body, vel, s.xy, s.yaw)
    np.testing.assert_allclose(j, c.joints, atol=1e-5)
    j0, R0 = decode_state(body, vel, StartPose.canonical().xy, StartPose.canonical().yaw)
    np.testing.assert_allclose(j0[0, PELVIS, :2], 0.0, atol=1e-9)  # GT-free: at the origin,
    assert heading_yaw(R0[0, PELVIS]) == pytest.approx(0.0, abs=1e-6)  # facing -y
    np.testing.assert_allclose(j0[:, :, 2], c.joints[:, :, 2], atol=1e-5)  # heights are the state's own


# --- the models --------------------------------------------------------------------------------------------
def random_batch(B: int = 3, N: int = 20, seed: int = 0) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    valid = torch.ones(B, N, dtype=torch.bool)
    valid[0, 15:] = False
    body = torch.randn(B, N, BODY_DIMS, generator=g)
    return {
        "features": torch.randn(B, N, FEATS.dim, generator=g),
        "valid": valid,
        "body0": torch.randn(B, BODY_DIMS, generator=g),
        "body": body,
        "vel": torch.randn(B, N, VEL_DIMS, generator=g),
    }


@pytest.mark.parametrize("kind", sorted(MICRO))
def test_models_are_causal_and_shaped(kind):
    torch.manual_seed(0)
    model = build_model(MICRO[kind])
    if kind == "kinpoly_of":  # the zero-initialised output would hide any dependence on the inputs
        torch.nn.init.normal_(model.mlp[-1].weight, std=0.1)
    b = random_batch()
    body, vel = model.sequence(b["features"], b["valid"], b["body0"])
    assert body.shape == (3, 20, BODY_DIMS) and vel.shape == (3, 20, VEL_DIMS)
    later = b["features"].clone()
    later[:, 12:] += 1.0
    body2, vel2 = model.sequence(later, b["valid"], b["body0"])
    torch.testing.assert_close(body2[:, :12], body[:, :12])  # pair t sees only pairs <= t
    torch.testing.assert_close(vel2[:, :12], vel[:, :12])
    assert (body2[:, 12:] - body[:, 12:]).abs().max() > 1e-4
    total, count = model.loss_terms(b, StepRandom(0, 0, 3))
    assert count == int(b["valid"].sum()) and torch.isfinite(total)


def test_kinpoly_of_starts_from_the_given_body_and_posereg_takes_none():
    feats = np.random.default_rng(0).normal(size=(30, FEATS.dim))
    start = np.random.default_rng(1).normal(size=BODY_DIMS)
    kin = build_model(MICRO["kinpoly_of"])
    body, vel = kin.predict(feats, start)
    assert body.shape == (31, BODY_DIMS) and vel.shape == (30, VEL_DIMS)
    np.testing.assert_allclose(body[0], start, atol=1e-6)
    np.testing.assert_allclose(body[1], start, atol=1e-6)  # zero-initialised step: keeps the pose
    reg = build_model(MICRO["posereg"])
    a, _ = reg.predict(feats, start)
    b, _ = reg.predict(feats, None)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a[0], a[1])  # frame 0 repeats frame 1


@pytest.mark.parametrize("kind", ["posereg", "kinpoly_of"])
@pytest.mark.parametrize("preset", ["paper", "tiny"])
def test_configs_round_trip_and_the_cli_knows_the_kinds(kind, preset):
    cfg = model_preset(kind, preset)
    assert cfg.kind == kind and model_config_from_dict(to_dict(cfg)) == cfg
    assert cfg.features == FlowFeatureConfig()  # HeadNet's features: one cache for both
    full, tiny = default_config(kind, "full"), default_config(kind, "tiny")
    assert full.model == model_preset(kind, "paper") and isinstance(full.data, HeadDataConfig)
    assert TrainConfig.from_dict(tiny.to_dict()) == tiny


def test_tiny_profiles_train_on_exactly_headnets_sequences():
    head = default_config("headnet", "tiny").data
    for kind in ("posereg", "kinpoly_of"):
        data = default_config(kind, "tiny").data
        assert data == head and data.exclude_windows  # the ARES-tiny test motions are held out


# --- the training loop on a synthetic ARES-like task ------------------------------------------------------
@pytest.fixture
def fake_sequences(monkeypatch):
    """Three data_tiny clips as "sequences" whose features are a fixed random projection of the true
    state change (so the task is learnable) plus noise; no rendering, no flow."""
    proj = np.random.default_rng(0).normal(size=(BODY_DIMS + VEL_DIMS, FEATS.dim)) * 0.3

    def rows(config, progress=False):
        return [(Path("fake"), {"id": n}) for n in ("humanoid3d_walk", "humanoid3d_spin", "humanoid3d_kick")]

    def load(folder, row, model):
        c = clip(row["id"], 60)
        body, vel = video_targets(c.joints, c.rotations)
        change = np.concatenate([np.diff(body, axis=0) * 10, vel], axis=1)
        noise = np.random.default_rng(1).normal(size=(len(vel), FEATS.dim)) * 0.05
        return video_data.VideoSequence(row["id"], (change @ proj + noise).astype(np.float32), body, vel)

    monkeypatch.setattr(video_data, "training_rows", rows)
    monkeypatch.setattr(video_data, "load_video_sequence", load)


def micro_config(kind: str, steps: int = 30, **kw) -> TrainConfig:
    base = dict(
        model=MICRO[kind],
        data=HeadDataConfig(folders=("fake",), stride=10),
        steps=steps,
        batch_size=4,
        lr=1e-2,
        grad_clip=1.0,
        ema_beta=0.9,
        ema_update_every=1,
        ema_update_after=5,
        checkpoint_every=10,
        log_every=5,
    )
    return TrainConfig(**(base | kw))


@pytest.mark.parametrize("kind", ["posereg", "kinpoly_of"])
def test_the_common_loop_trains_them_and_resumes_exactly(kind, tmp_path, fake_sequences):
    cfg = micro_config(kind, steps=60)
    full = train(cfg, tmp_path / "full", progress=False)
    assert full.history[-1]["loss"] < 0.8 * full.history[0]["loss"]
    part = train(cfg, tmp_path / "resumed", progress=False, stop_after=10)
    assert part.step == 10
    resumed = train(cfg, tmp_path / "resumed", progress=False)
    assert resumed.resumed_from == 10 and resumed.step == 60
    a, c = read_checkpoint(full.run_dir), read_checkpoint(resumed.run_dir)
    for name, value in a["ema"].items():
        torch.testing.assert_close(c["ema"][name], value, rtol=0, atol=1e-6)
    assert a["data"]["sequences"] == ["humanoid3d_walk", "humanoid3d_spin", "humanoid3d_kick"]
    run = load_run(full.run_dir)
    assert run.config == cfg and float(run.model.feat_std.min()) > 0  # statistics travel with the weights
    # strict loading: the weights of one kind do not fit the other, and the error names the keys
    other = build_model(MICRO["kinpoly_of" if kind == "posereg" else "posereg"])
    with pytest.raises(CheckpointError, match="missing keys"):
        load_state_strict(other, a["ema"], "x.pt")
    # inference: a whole sequence of any length, in the world, from either start
    feats = np.random.default_rng(2).normal(size=(75, FEATS.dim))
    c0 = clip("humanoid3d_walk")
    for start in (None, StartPose.from_motion(c0.joints, c0.rotations)):
        s = predict_video_baseline(full.run_dir, feats, start, num_samples=2)
        assert s.joints.shape == (2, 76, 22, 3) and s.rotations.shape == (2, 76, 22, 3, 3)
        assert np.isfinite(s.joints).all() and s.method in ("PoseReg", "Kinpoly-OF")
    with pytest.raises(ValueError, match="flow features"):
        VideoBaselinePredictor(run).predict(feats[:, :5])


def test_a_stage2_run_is_not_a_video_baseline(tmp_path, fake_sequences):
    run = train(micro_config("posereg", steps=2), tmp_path / "r", progress=False)
    loaded = load_run(run.run_dir)
    with pytest.raises(CheckpointError, match="not a video baseline"):
        VideoBaselinePredictor(replace(loaded, config=default_config("diffusion", "tiny")))
