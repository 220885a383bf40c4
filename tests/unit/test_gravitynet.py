"""GravityNet: the official 18-d features, exact gauge invariances of the tiny preset, its training data
(pool, exclusions, augmentation) and its training through the one loop (loss falls, resume is exact)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from egoego_lib.geometry import matrix_to_rot6d, random_rotations
from egoego_lib.models import GravityNetConfig, StepRandom, build_model, gravity_features, model_preset
from egoego_lib.motion import MotionClip
from egoego_lib.train import TrainConfig, load_run, read_checkpoint, train
from egoego_lib.train.config import GravityDataConfig, default_config
from egoego_lib.train.gravity_data import allowed_runs, augment, make_pool
from tests.unit.test_train import small_data

MICRO = GravityNetConfig(
    d_k=8, d_model=16, d_ff=32, dropout=0.0, mlp=(16,), normalize_scale=True, canonical=True
)


def random_track(L: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    R = random_rotations(L, rng)
    p = np.cumsum(rng.normal(size=(L, 3)), axis=0)
    return R, p


def test_features_are_the_official_18_dims():
    R, p = random_track(6, 0)
    Rt, pt = torch.from_numpy(R)[None], torch.from_numpy(p)[None]
    f, valid = gravity_features(Rt, pt, torch.ones(1, 6, dtype=torch.bool), normalize_scale=False)
    assert f.shape == (1, 5, 18) and valid.all()
    t = 2
    expected = np.concatenate(
        [matrix_to_rot6d(R[t]), p[t] - p[0], matrix_to_rot6d(R[t + 1] @ R[t].T), p[t + 1] - p[t]]
    )
    np.testing.assert_allclose(f[0, t].numpy(), expected, atol=1e-12)
    # padding: steps touching an invalid pose are masked and zeroed
    valid_poses = torch.tensor([[True] * 4 + [False] * 2])
    f, sv = gravity_features(Rt, pt, valid_poses, normalize_scale=False)
    assert sv.tolist() == [[True, True, True, False, False]] and (f[0, 3:] == 0).all()


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.01, 100.0))
def test_tiny_preset_is_exactly_gauge_invariant(seed, scale):
    """Rotating the SLAM frame rotates the predicted up; scaling it changes nothing (canonical +
    normalize_scale), so the net never has to learn the gauge."""
    torch.manual_seed(0)
    net = build_model(MICRO).double().eval()
    R, p = random_track(40, seed)
    G = random_rotations(1, np.random.default_rng(seed + 1))[0]
    up = net.predict_up(R, p)
    up_g = net.predict_up(G @ R, scale * p @ G.T + 3.0)
    np.testing.assert_allclose(up_g, G @ up, atol=1e-5)
    assert np.linalg.norm(up) == pytest.approx(1.0)


def test_the_official_preset_is_not_invariant_by_construction():
    torch.manual_seed(0)
    net = build_model(replace(MICRO, canonical=False, normalize_scale=False)).double().eval()
    R, p = random_track(40, 3)
    G = random_rotations(1, np.random.default_rng(4))[0]
    assert np.abs(net.predict_up(G @ R, p @ G.T) - G @ net.predict_up(R, p)).max() > 1e-3


def test_paper_preset_has_the_official_sizes():
    c = model_preset("gravitynet", "paper")
    assert (c.window, c.n_layers, c.n_heads, c.d_k, c.d_model, c.mlp) == (120, 2, 4, 256, 256, (512, 256))
    assert not c.canonical and not c.normalize_scale


def test_averaged_windows_cover_long_tracks_and_short_ones_work():
    torch.manual_seed(0)
    net = build_model(MICRO).eval()
    R, p = random_track(300, 5)
    first = net.predict_up(R, p, mode="first")
    np.testing.assert_allclose(first, net.predict_up(R[:121], p[:121]), atol=1e-6)  # official truncation
    assert not np.allclose(first, net.predict_up(R, p, mode="average"), atol=1e-4)
    assert net.predict_up(R[:2], p[:2]).shape == (3,)
    with pytest.raises(ValueError, match="finite"):
        net.predict_up(R[:1], p[:1])


def test_the_ensemble_averages_every_window_read_forwards_and_backwards():
    torch.manual_seed(0)
    net = build_model(MICRO).eval()
    R, p = random_track(200, 6)
    L = net.config.window + 1
    starts = sorted({*range(0, 200 - L + 1, 30), 200 - L})

    def unit(R_w, p_w):
        with torch.no_grad():
            up = net(
                torch.from_numpy(R_w[None]).float(),
                torch.from_numpy(p_w[None]).float(),
                torch.ones(1, L, dtype=torch.bool),
            )
        return torch.nn.functional.normalize(up.double(), dim=-1)[0].numpy()

    ups = [unit(R[s : s + L], p[s : s + L]) for s in starts]
    ups += [unit(R[s : s + L][::-1].copy(), p[s : s + L][::-1].copy()) for s in starts]
    want = np.mean(ups, axis=0)
    np.testing.assert_allclose(net.predict_up(R, p, mode="ensemble"), want / np.linalg.norm(want), atol=1e-5)
    assert not np.allclose(
        net.predict_up(R, p, mode="ensemble"), net.predict_up(R, p, mode="average"), atol=1e-4
    )
    with pytest.raises(ValueError, match="gravity mode"):
        net.predict_up(R, p, mode="median")  # type: ignore[arg-type]


# --- data -------------------------------------------------------------------------------------------------
def test_excluded_windows_are_never_cropped():
    clip = MotionClip(joints=np.zeros((100, 22, 3)), rotations=np.tile(np.eye(3), (100, 22, 1, 1)), name="c")
    runs = allowed_runs(clip, (("c", 20, 40), ("other", 0, 100), ("c", 90, 200)), min_len=10)
    assert runs == [(0, 20), (40, 90)]
    assert allowed_runs(clip, (("c", 0, 95),), min_len=10) == []


def test_pool_is_seeded_world_up_and_respects_exclusions(tmp_path):
    data = small_data(tmp_path / "d")
    cfg = GravityDataConfig(sources=(str(data),), pool=24, min_poses=20)
    a, b = make_pool(cfg, 40, seed=1), make_pool(cfg, 40, seed=1)
    np.testing.assert_array_equal(a["p"], b["p"])
    assert not np.array_equal(a["p"], make_pool(cfg, 40, seed=2)["p"])
    n = a["valid"].sum(1)
    assert n.min() >= 20 and n.max() <= 41 and (a["p"][:, 0] == 0).all()
    # without a gauge the tracks stay in the world: the head's up axis points roughly up
    R = a["R"][a["valid"]]
    assert np.median(R[:, 2, 1]) > 0.5
    with pytest.raises(ValueError, match="excluded"):
        make_pool(replace(cfg, exclude_windows=tuple((p.stem, 0, 10_000) for p in data.glob("*.npz"))), 40, 1)


def test_real_slam_tracks_make_their_share_of_the_pool(tmp_path):
    """Crops of the given real-SLAM tracks fill the end of the pool (``slam_share``), frame-0 relative, in
    the tracks' own (world) orientation; without tracks the pool is all simulated."""
    data = small_data(tmp_path / "d")
    cfg = GravityDataConfig(sources=(str(data),), pool=40, min_poses=20, slam_share=0.25)
    rng = np.random.default_rng(0)
    tracks = []
    for n in (50, 30):
        R = np.tile(np.diag([1.0, -1.0, -1.0]), (n, 1, 1))  # a marker no simulated track has
        tracks.append((R, np.cumsum(rng.normal(size=(n, 3)), axis=0)))
    pool = make_pool(cfg, 40, seed=1, tracks=tracks)
    assert pool["source"].tolist() == [0] * 30 + [1] * 10
    real = pool["valid"][30:]
    assert np.allclose(pool["R"][30:][real], np.diag([1.0, -1.0, -1.0]))
    assert not np.allclose(pool["R"][:30][pool["valid"][:30]][:, 2, 2], -1.0)
    assert (pool["p"][30:, 0] == 0).all() and real.sum(1).min() >= 20 and real.sum(1).max() <= 41
    # each crop is a piece of one of the tracks (up to the frame-0 shift, or played backwards)
    for k in range(30, 40):
        crop = pool["p"][k][pool["valid"][k]]
        steps = np.linalg.norm(np.diff(crop, axis=0), axis=1)
        whole = [np.linalg.norm(np.diff(t, axis=0), axis=1) for _, t in tracks]
        found = any(
            np.allclose(steps, w[i : i + len(steps)], atol=1e-4)
            or np.allclose(steps[::-1], w[i : i + len(steps)], atol=1e-4)
            for w in whole
            for i in range(len(w) - len(steps) + 1)
        )
        assert found, k
    assert make_pool(cfg, 40, seed=1, tracks=[])["source"].sum() == 0


def test_augmentation_rotates_the_target_with_the_track():
    pool_R = (
        torch.from_numpy(random_rotations(8, np.random.default_rng(0))).float()[:, None].expand(8, 5, 3, 3)
    )
    pool_p = torch.randn(8, 5, 3)
    cfg = GravityDataConfig()
    R, p, up = augment(pool_R, pool_p, cfg, StepRandom(3, 7, 8))
    A = R[:, 0] @ pool_R[:, 0].transpose(-1, -2)  # the applied rotation
    torch.testing.assert_close(up, A[:, :, 2], atol=1e-5, rtol=0)
    scale = p.norm(dim=-1) / pool_p.norm(dim=-1)
    assert ((scale.std(1) < 1e-4) & (scale[:, 0] >= 0.1) & (scale[:, 0] <= 10)).all()
    # the same rows of a larger global batch get the same draws (DDP consistency)
    _, _, up2 = augment(pool_R[4:], pool_p[4:], cfg, StepRandom(3, 7, 8, torch.arange(4, 8)))
    torch.testing.assert_close(up2, up[4:])


# --- training through the one loop ------------------------------------------------------------------------
def micro_config(data, steps=30, **kw) -> TrainConfig:
    base = dict(
        model=MICRO,
        data=GravityDataConfig(sources=(str(data),), pool=64, min_poses=20),
        steps=steps,
        batch_size=8,
        lr=3e-3,
        ema_beta=0.9,
        ema_update_every=1,
        ema_update_after=5,
        checkpoint_every=10,
        log_every=10,
    )
    base.update(kw)
    return TrainConfig(**base)


def test_gravitynet_trains_and_resumes_exactly_through_the_loop(tmp_path):
    data = small_data(tmp_path / "d")
    cfg = micro_config(data, steps=40, model=replace(MICRO, window=40))
    full = train(cfg, tmp_path / "full", progress=False)
    assert full.history[-1]["loss"] < full.history[0]["loss"]
    part = train(cfg, tmp_path / "resumed", progress=False, stop_after=15)
    assert part.step == 15
    resumed = train(cfg, tmp_path / "resumed", progress=False)
    assert resumed.resumed_from == 15
    a, b = read_checkpoint(full.run_dir), read_checkpoint(resumed.run_dir)
    for key in ("model", "ema"):
        for name, value in a[key].items():
            torch.testing.assert_close(b[key][name], value, rtol=0, atol=1e-7)
    run = load_run(full.run_dir)
    assert run.config.kind == "gravitynet" and run.normalizer is None and run.complete
    assert run.config == cfg and TrainConfig.from_dict(cfg.to_dict()) == cfg
    assert set(a["data"]) >= {"clips", "tracks", "frames"}


def test_profiles_and_their_held_out_motions():
    tiny = default_config("gravitynet", "tiny")
    assert tiny.profile == "tiny" and tiny.data.exclude_windows, "the ARES-tiny test motions must be excluded"
    full = default_config("gravitynet", "full")
    assert full.data.sources == () and full.model == model_preset("gravitynet", "paper")
    assert TrainConfig.from_dict(tiny.to_dict()) == tiny
