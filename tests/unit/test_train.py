"""The training loop and its data: windows, normalizer, batch order, EMA, atomic and strict checkpoints,
determinism and resume (in process; the SIGKILL and DDP checks are integration tests)."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from egoego_lib.conventions import HEAD, POSE_DIMS
from egoego_lib.geometry.gravity import yaw_of_direction
from egoego_lib.models import DenoiserConfig, DiffusionConfig, DiffusionModelConfig, build_model
from egoego_lib.motion import load_clips
from egoego_lib.motion.windows import WindowConfig, make_windows, mirrored, window_spans
from egoego_lib.paths import DATA_TINY
from egoego_lib.train import (
    EMA,
    CheckpointError,
    DataConfig,
    TrainConfig,
    batch_indices,
    default_config,
    load_run,
    load_state_strict,
    load_training_data,
    read_checkpoint,
    train,
)
from egoego_lib.train import checkpoint as ckpt_mod

MICRO_MODEL = DiffusionModelConfig(
    denoiser=DenoiserConfig(n_layers=1, n_heads=2, d_k=8, d_model=16, d_ff=32, dropout=0.0, time_hidden=16),
    diffusion=DiffusionConfig(timesteps=50),
)
SMALL_CLIPS = ("humanoid3d_kick", "humanoid3d_jump", "humanoid3d_roll")


def small_data(folder: Path, names=SMALL_CLIPS) -> Path:
    """A folder with a few short real clips from data_tiny."""
    folder.mkdir(parents=True, exist_ok=True)
    for n in names:
        shutil.copy(DATA_TINY / "clips" / f"{n}.npz", folder / f"{n}.npz")
    return folder


def micro_train_config(data: Path, steps: int = 12, **kw) -> TrainConfig:
    """A seconds-long run: a 16-wide one-layer denoiser, 50 diffusion steps, three short clips."""
    base = dict(
        model=MICRO_MODEL,
        data=DataConfig(sources=(str(data),), windows=WindowConfig(stride=15)),
        steps=steps,
        batch_size=4,
        lr=1e-3,
        ema_beta=0.9,
        ema_update_every=2,
        ema_update_after=3,
        checkpoint_every=4,
        log_every=2,
    )
    base.update(kw)
    return TrainConfig(**base)


# --- windows -----------------------------------------------------------------------------------------
@given(st.integers(1, 700), st.sampled_from([15, 30, 60, 90, 120]))
@settings(max_examples=80, deadline=None)
def test_window_spans_follow_the_official_rule(num_frames, stride):
    cfg = WindowConfig(stride=stride)
    spans = window_spans(num_frames, cfg)
    for s, e in spans:
        assert s % stride == 0 and 30 <= e - s <= 120 and e <= num_frames
    if num_frames < 30:
        assert spans == []
    elif stride <= 120 - 30:  # then every frame is in some window (a dropped tail is inside the previous one)
        covered = np.zeros(num_frames, bool)
        for s, e in spans:
            covered[s:e] = True
        assert covered.all()


def test_windows_are_canonicalized_per_window_and_padded():
    clips = load_clips(DATA_TINY, "train")[:4]
    ws = make_windows(clips, WindowConfig())
    assert ws.x.shape[1:] == (120, POSE_DIMS) and len(ws) == len(ws.valid)
    head0 = ws.x[:, 0, 3 * HEAD : 3 * HEAD + 3]
    np.testing.assert_allclose(head0[:, :2], 0.0, atol=1e-5)  # frame-0 head x, y at the origin
    R0 = ws.x[:, 0, 66 + 6 * HEAD : 66 + 6 * HEAD + 6]  # first two rows of R_head
    left = np.stack([R0[:, 0], R0[:, 3], np.zeros(len(R0))], -1)  # first column's x, y: R @ [1, 0, 0]
    np.testing.assert_allclose(yaw_of_direction(left), 0.0, atol=1e-5)  # head's left axis along +x
    np.testing.assert_array_equal(ws.x[~ws.valid], 0.0)
    # heights are kept: the canonical frame only yaws and shifts horizontally
    k = 0
    c = clips[ws.clip[k]]
    np.testing.assert_allclose(
        ws.x[k, : ws.valid[k].sum(), 2], c.joints[ws.start[k] :, 0, 2][: ws.valid[k].sum()], atol=1e-5
    )


def test_mirroring_swaps_sides_and_stays_on_the_canonical_body():
    clip = load_clips(DATA_TINY, "train")[0].slice(0, 60)
    m = mirrored(clip)
    assert m.fk_residual() < 1e-5  # exactly on the canonical skeleton
    np.testing.assert_allclose(np.linalg.det(m.rotations.astype(np.float64)), 1.0, atol=1e-5)
    flip = np.array([-1.0, 1.0, 1.0])
    np.testing.assert_allclose(m.joints[:, 0], clip.joints[:, 0] * flip, atol=1e-6)  # pelvis mirrored
    # the mirrored left ankle is the right ankle's mirror image, up to the body's own asymmetry (~1.5 cm)
    np.testing.assert_allclose(m.joints[:, 7], clip.joints[:, 8] * flip, atol=0.03)
    back = mirrored(m)
    np.testing.assert_allclose(back.joints, clip.joints, atol=1e-5)
    np.testing.assert_allclose(back.rotations, clip.rotations, atol=1e-6)


def test_mirror_option_doubles_the_windows():
    plain = load_training_data(DataConfig(sources=("data_tiny:train",)))
    both = load_training_data(DataConfig(sources=("data_tiny:train",), mirror=True))
    assert len(both) == 2 * len(plain)


def test_normalizer_maps_training_positions_into_the_unit_box():
    data = load_training_data(DataConfig(sources=("data_tiny:train",)))
    pos = data.x[data.valid][:, :66]
    assert pos.min() >= -1 - 1e-5 and pos.max() <= 1 + 1e-5
    assert (pos.min(0).values < -0.99).all() and (pos.max(0).values > 0.99).all()
    rot = data.x[data.valid][:, 66:]
    raw = torch.from_numpy(data.windows.valid_frames()[:, 66:]).float()
    torch.testing.assert_close(rot, raw)  # 6D left raw


def test_unknown_holdout_names_are_an_error():
    with pytest.raises(ValueError, match="no_such_clip"):
        load_training_data(DataConfig(sources=("data_tiny:train",), exclude=("no_such_clip",)))


def test_holdout_clips_are_left_out():
    data = load_training_data(DataConfig(sources=("data_tiny",), exclude=("01_01", "humanoid3d_run")))
    assert "01_01" not in data.windows.names and "humanoid3d_run" not in data.windows.names
    assert len(data.windows.names) == 15


@given(st.integers(1, 50), st.integers(1, 16), st.integers(0, 3))
@settings(max_examples=40, deadline=None)
def test_batch_order_visits_every_window_once_per_epoch(n, batch, seed):
    stream = torch.cat([batch_indices(n, batch, s, seed) for s in range(2 * n)])
    for e in range(2):
        assert sorted(stream[e * n : (e + 1) * n].tolist()) == list(range(n))
    torch.testing.assert_close(batch_indices(n, batch, 5, seed), batch_indices(n, batch, 5, seed))


# --- EMA ----------------------------------------------------------------------------------------------
def test_ema_copies_then_averages_every_k_steps():
    model = torch.nn.Linear(1, 1, bias=False)
    ema = EMA(model, beta=0.5, update_every=2, update_after=2)
    values = []
    for step in range(6):
        model.weight.data.fill_(float(step + 1))
        ema.update(model, step)
        values.append(ema.model.weight.item())
    # steps 0, 1 copy (1, 2); step 2: 0.5*2 + 0.5*3; step 3 skipped; step 4: 0.5*2.5 + 0.5*5; step 5 skipped
    assert values == [1.0, 2.0, 2.5, 2.5, 3.75, 3.75]


# --- checkpoints --------------------------------------------------------------------------------------
def test_atomic_save_never_leaves_half_a_file(tmp_path, monkeypatch):
    path = tmp_path / "last.pt"
    ckpt_mod.atomic_save({"a": torch.ones(3)}, path)

    def dies_midway(obj, f):
        f.write(b"partial bytes")
        raise KeyboardInterrupt("killed while writing")

    monkeypatch.setattr(ckpt_mod.torch, "save", dies_midway)
    with pytest.raises(KeyboardInterrupt):
        ckpt_mod.atomic_save({"a": torch.zeros(3)}, path)
    assert torch.load(path, weights_only=True)["a"].sum() == 3  # the old checkpoint is intact
    assert [p.name for p in tmp_path.iterdir()] == ["last.pt"]  # no temporary file left behind


def test_truncated_checkpoint_fails_loudly(tmp_path):
    run = train(micro_train_config(small_data(tmp_path / "d"), steps=2), tmp_path / "run", progress=False)
    data = (run.run_dir / "last.pt").read_bytes()
    (run.run_dir / "last.pt").write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match="unreadable checkpoint"):
        read_checkpoint(run.run_dir)
    with pytest.raises(CheckpointError, match="no checkpoint here"):
        load_run(tmp_path / "nowhere")


def test_strict_loading_names_missing_and_unexpected_keys():
    model = build_model(MICRO_MODEL)
    state = dict(model.state_dict())
    state.pop("denoiser.output.bias")
    state["denoiser.extra.weight"] = torch.zeros(1)
    with pytest.raises(CheckpointError, match=r"missing keys \['denoiser.output.bias'\].*unexpected keys"):
        load_state_strict(model, state, "test.pt")
    state = dict(model.state_dict())
    state["denoiser.output.bias"] = torch.zeros(5)
    with pytest.raises(CheckpointError, match=r"shape mismatch denoiser\.output\.bias"):
        load_state_strict(model, state, "test.pt")


# --- the loop -------------------------------------------------------------------------------------------
def test_run_folder_carries_config_normalizer_and_provenance(tmp_path):
    cfg = micro_train_config(small_data(tmp_path / "d"), steps=4)
    result = train(cfg, tmp_path / "run", progress=False)
    doc = json.loads((result.run_dir / "config.json").read_text())
    assert TrainConfig.from_dict(doc["config"]) == cfg
    assert len(doc["normalizer"]["pos_min"]) == 66
    assert {"git", "dirty", "seed", "versions"} <= set(doc["provenance"])
    ck = read_checkpoint(result.run_dir)
    assert ck["complete"] and ck["step"] == 4 and ck["config"] == cfg.to_dict()
    lines = (result.run_dir / "loss.jsonl").read_text().splitlines()
    assert [json.loads(x)["step"] for x in lines] == [2, 4]
    run = load_run(result.run_dir)
    assert run.config == cfg and run.step == 4 and not run.model.training


def test_training_is_deterministic_and_resume_matches_an_uninterrupted_run(tmp_path):
    data = small_data(tmp_path / "d")
    cfg = micro_train_config(data, steps=12)
    full = train(cfg, tmp_path / "full", progress=False)
    again = train(cfg, tmp_path / "again", progress=False)
    part = train(cfg, tmp_path / "resumed", progress=False, stop_after=5)  # "interrupted" after step 5
    assert part.step == 5 and read_checkpoint(tmp_path / "resumed")["step"] == 5
    resumed = train(cfg, tmp_path / "resumed", progress=False)
    assert resumed.resumed_from == 5 and resumed.step == 12
    a, b, c = (read_checkpoint(r.run_dir) for r in (full, again, resumed))
    for key in ("model", "ema"):
        for name, value in a[key].items():
            torch.testing.assert_close(b[key][name], value, rtol=0, atol=0)
            torch.testing.assert_close(c[key][name], value, rtol=0, atol=1e-7)
    assert [h["loss"] for h in c["history"]] == pytest.approx([h["loss"] for h in a["history"]], abs=1e-7)


def test_resume_refuses_a_different_config(tmp_path):
    data = small_data(tmp_path / "d")
    train(micro_train_config(data, steps=2), tmp_path / "run", progress=False)
    with pytest.raises(CheckpointError, match=r"different config.*lr"):
        train(micro_train_config(data, steps=2, lr=5e-4), tmp_path / "run", progress=False)


def test_cosine_decay_runs_from_lr_to_the_floor_and_the_optimiser_uses_it(tmp_path, monkeypatch):
    from egoego_lib.train import loop
    from egoego_lib.train.config import LR_DECAY_FLOOR

    cfg = micro_train_config(small_data(tmp_path / "d"), steps=5, lr=1e-3, lr_decay="cosine")
    expected = [
        1e-3 * (LR_DECAY_FLOOR + (1 - LR_DECAY_FLOOR) * (1 + np.cos(np.pi * k / 4)) / 2) for k in range(5)
    ]
    assert [loop.learning_rate(cfg, k) for k in range(5)] == pytest.approx(expected, rel=1e-12)
    assert expected[0] == pytest.approx(1e-3) and expected[-1] == pytest.approx(LR_DECAY_FLOOR * 1e-3)
    assert loop.learning_rate(micro_train_config(tmp_path, steps=5, lr=1e-3), 4) == 1e-3  # constant

    seen: list[float] = []
    step = torch.optim.Adam.step

    def recording_step(self, *a, **k):
        seen.append(self.param_groups[0]["lr"])
        return step(self, *a, **k)

    monkeypatch.setattr(torch.optim.Adam, "step", recording_step)
    train(cfg, tmp_path / "run", progress=False)
    assert seen == pytest.approx(expected, rel=1e-12)


def test_a_field_added_at_its_default_leaves_the_cache_key_alone(tmp_path):
    cfg = micro_train_config(tmp_path)
    assert "lr_decay" in cfg.to_dict() and "lr_decay" not in cfg.key_dict()
    without = {k: v for k, v in cfg.to_dict().items() if k != "lr_decay"}
    without["model"]["denoiser"].pop("context")
    assert cfg.key_dict() == without  # what a config written before the fields existed hashed
    decayed = micro_train_config(tmp_path, lr_decay="cosine")
    assert decayed.key_dict()["lr_decay"] == "cosine" and decayed.fingerprint() != cfg.fingerprint()

    # a nested field (the diffusion denoiser's look-back context) is left out the same way
    assert "context" in cfg.to_dict()["model"]["denoiser"]
    assert "context" not in cfg.key_dict()["model"]["denoiser"]
    banded = replace(cfg, model=replace(cfg.model, denoiser=replace(cfg.model.denoiser, context=40)))
    assert banded.key_dict()["model"]["denoiser"]["context"] == 40
    assert banded.fingerprint() != cfg.fingerprint()


def test_training_lowers_the_loss(tmp_path):
    cfg = micro_train_config(small_data(tmp_path / "d"), steps=60, log_every=10, checkpoint_every=60, lr=3e-3)
    hist = train(cfg, tmp_path / "run", progress=False).history
    assert hist[-1]["loss"] < 0.8 * hist[0]["loss"]


@pytest.mark.parametrize("kind", ["avatarposer", "kinpoly_head"])
def test_the_same_loop_trains_the_baselines(tmp_path, kind):
    from egoego_lib.models import model_preset

    micro = {
        "avatarposer": dict(d_model=16, n_layers=1, n_heads=2, d_ff=16),
        "kinpoly_head": dict(hidden=16, n_layers=1),
    }
    model = type(model_preset(kind, "tiny"))(**micro[kind])
    cfg = micro_train_config(
        small_data(tmp_path / "d"), steps=30, log_every=10, checkpoint_every=30, lr=3e-3, model=model
    )
    result = train(cfg, tmp_path / "run", progress=False)
    assert result.history[-1]["loss"] < result.history[0]["loss"]
    assert load_run(result.run_dir).config.kind == kind


def test_profiles_resolve():
    for kind in ("diffusion", "avatarposer", "kinpoly_head"):
        tiny, full = default_config(kind, "tiny"), default_config(kind, "full")
        assert tiny.profile == "tiny" and full.profile == "full" and full.data.sources == ()
        assert TrainConfig.from_dict(tiny.to_dict()) == tiny
    with pytest.raises(ValueError, match="no training data"):
        load_training_data(default_config("diffusion", "full").data)


def test_resolve_config_switches_headnet_to_the_release_loss_and_nothing_else():
    from egoego_lib.train import resolve_config

    paper = resolve_config("headnet", "tiny")
    release = resolve_config("headnet", "tiny", headnet_loss="release")
    assert paper.model.loss == "paper" and release.model.loss == "release"
    assert resolve_config("headnet", "tiny", headnet_loss="paper") == paper  # the same run hash
    with pytest.raises(ValueError, match="applies to HeadNet"):
        resolve_config("diffusion", "tiny", headnet_loss="release")


def test_resolve_config_sets_the_headnet_encoder_and_the_diffusion_prior_and_checks_the_model():
    from egoego_lib.train import resolve_config

    plain = resolve_config("headnet", "tiny")
    cnn = resolve_config("headnet", "tiny", encoder="cnn")
    assert cnn.model.encoder == "cnn" and cnn.model.features.dense > 0 and plain.model.features.dense == 0
    assert resolve_config("headnet", "tiny", encoder="features") == plain  # the same run hash
    assert cnn.fingerprint() != plain.fingerprint()
    with pytest.raises(ValueError, match="applies to HeadNet"):
        resolve_config("gravitynet", "tiny", encoder="cnn")
    prior = resolve_config("diffusion", "tiny", prior="head_only")
    assert prior.model.diffusion.prior == "head_only" and prior.model.denoiser.prior_input
    assert resolve_config("diffusion", "tiny", prior="none") == resolve_config("diffusion", "tiny")
    with pytest.raises(ValueError, match="applies to the diffusion model"):
        resolve_config("avatarposer", "tiny", prior="head_only")
    with pytest.raises(ValueError, match="head-relative"):
        resolve_config("diffusion", "tiny", representation="official", prior="head_only")


def test_two_callers_of_the_same_cached_run_train_it_once(tmp_path, monkeypatch):
    """Two notebooks (or test workers) asking for one run: the second waits for the first and reuses it."""
    import threading
    import time
    from types import SimpleNamespace

    from egoego_lib.train import command as train_command

    run_dir = tmp_path / "runs" / "gravitynet-abc"
    trained: list[Path] = []

    def fake_train(config, out, progress=True):
        time.sleep(0.3)  # long enough for the second caller to arrive while the first trains
        trained.append(out)
        out.mkdir(parents=True)
        (out / "done").write_text("1")
        return SimpleNamespace(run_dir=out)

    monkeypatch.setattr(train_command, "cached_run_dir", lambda c, r: (run_dir, (run_dir / "done").exists()))
    monkeypatch.setattr(train_command, "train", fake_train)
    got: list[Path] = []
    threads = [
        threading.Thread(target=lambda: got.append(train_command.cached_run(None, tmp_path))) for _ in "ab"
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert trained == [run_dir] and got == [run_dir, run_dir]
