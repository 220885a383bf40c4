"""HeadNet: flow features (the rigid-motion fit recovers a known rotation), angular-velocity targets and
their integration, the windowed prediction, and the losses (zero for perfect predictions)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from egoego_lib.conventions import FPS
from egoego_lib.geometry import axis_angle_to_matrix, quat_to_matrix, random_rotations, relative_angle
from egoego_lib.geometry.torch_rotations import axis_angle_to_quat, quat_multiply
from egoego_lib.models import (
    FlowFeatureConfig,
    HeadNetConfig,
    build_model,
    flow_features,
    integrate_numpy,
    integrate_rotations,
    model_preset,
    rigid_motion_fit,
)
from egoego_lib.train.head_data import head_targets, window_starts

K = np.array([[56.0, 0.0, 55.5], [0.0, 56.0, 55.5], [0.0, 0.0, 1.0]])
MICRO = HeadNetConfig(
    features=FlowFeatureConfig(size=0, grid=4), window=12, d_k=8, d_model=16, d_ff=32, dropout=0.0, mlp=(16,)
)


def rotation_flow(w_cam: np.ndarray, size: int = 112) -> np.ndarray:
    """Exact flow of a camera rotating by ``exp(w)`` (camera frame) in front of any scene: the homography
    K R^T K^-1 (points are fixed, the camera turns)."""
    R = axis_angle_to_matrix(w_cam)
    H = K @ R.T @ np.linalg.inv(K)
    v, u = np.mgrid[0:size, 0:size].astype(np.float64)
    x = np.stack([u, v, np.ones_like(u)], -1) @ H.T
    return np.stack([x[..., 0] / x[..., 2] - u, x[..., 1] / x[..., 2] - v], -1)[None]


@settings(max_examples=25, deadline=None)
@given(st.tuples(*[st.floats(-0.03, 0.03)] * 3))
def test_rigid_fit_recovers_the_camera_rotation(w):
    w = np.array(w)
    fit = rigid_motion_fit(rotation_flow(w), K)[0]
    np.testing.assert_allclose(fit[:3], w, atol=5e-4 + 0.05 * np.abs(w).max())  # first-order model
    np.testing.assert_allclose(fit[3:6], w, atol=5e-4 + 0.1 * np.abs(w).max())


def test_flow_features_of_real_frames_and_of_black_ones():
    rng = np.random.default_rng(0)
    base = (rng.random((64, 80, 3)) * 255).astype(np.uint8)
    frames = np.stack([np.roll(base, k, axis=1) for k in range(4)])  # 1 px per frame to the right
    cfg = FlowFeatureConfig(size=0, grid=4)
    f = flow_features(frames, np.array([[40.0, 0, 39.5], [0, 40.0, 31.5], [0, 0, 1]]), cfg)
    assert f.shape == (3, cfg.dim) and np.isfinite(f).all()
    grid_u = f[:, : 2 * 4 * 4 : 2]
    assert np.median(grid_u) == pytest.approx(1 / 80, rel=0.2)  # image widths per frame
    black = flow_features(
        np.zeros((3, 32, 32, 3), np.uint8), np.eye(3) * 16 + [[0, 0, 16], [0, 0, 16], [0, 0, -15]]
    )
    assert np.isfinite(black).all() and np.abs(black[:, :32]).max() < 1e-6
    with pytest.raises(ValueError, match="at least 2 frames"):
        flow_features(frames[:1], np.eye(3), cfg)
    assert FlowFeatureConfig().dim == 533


@settings(max_examples=10, deadline=None)
@given(st.integers(0, 10_000))
def test_targets_integrate_back_to_the_rotations(seed):
    rng = np.random.default_rng(seed)
    w = rng.normal(scale=0.05, size=(30, 3))
    R = np.empty((31, 3, 3))
    R[0] = random_rotations(1, rng)[0]
    for t in range(30):
        R[t + 1] = R[t] @ axis_angle_to_matrix(w[t])
    p = np.cumsum(rng.normal(size=(31, 3)), axis=0)
    omega, step, q = head_targets(R, p, FPS)
    np.testing.assert_allclose(omega, w * FPS, atol=1e-9)
    np.testing.assert_allclose(step, np.linalg.norm(np.diff(p, axis=0), axis=1))
    assert np.degrees(relative_angle(integrate_numpy(R[0], omega), R)).max() < 1e-4
    assert np.degrees(relative_angle(quat_to_matrix(q), R)).max() < 1e-4


@settings(max_examples=10, deadline=None)
@given(st.integers(1, 70), st.integers(0, 1000))
def test_the_parallel_scan_equals_sequential_integration(n, seed):
    g = torch.Generator().manual_seed(seed)
    om = torch.randn(2, n, 3, generator=g, dtype=torch.float64) * 4
    q0 = torch.nn.functional.normalize(torch.randn(2, 4, generator=g, dtype=torch.float64), dim=-1)
    q, seq = q0, []
    for t in range(n):
        q = torch.nn.functional.normalize(quat_multiply(q, axis_angle_to_quat(om[:, t] / FPS)), dim=-1)
        seq.append(q)
    torch.testing.assert_close(
        integrate_rotations(None, q0, om, 1 / FPS), torch.stack(seq, 1), atol=1e-12, rtol=0
    )


def test_prediction_covers_every_pair_of_any_length():
    torch.manual_seed(0)
    net = build_model(MICRO).eval()
    D = MICRO.features.dim
    feats = np.random.default_rng(0).normal(size=(50, D)).astype(np.float32)
    for n in (1, 7, 12, 13, 50):
        om, st_ = net.predict(feats[:n])
        assert om.shape == (n, 3) and st_.shape == (n,) and (st_ >= 0).all()
    # a sequence that fits one window gives the same numbers whatever the long-input strategy
    blocks = build_model(HeadNetConfig(**{**MICRO.__dict__, "inference": "blocks"})).eval()
    blocks.load_state_dict(net.state_dict())
    np.testing.assert_allclose(blocks.predict(feats[:12])[0], net.predict(feats[:12])[0], atol=1e-6)
    assert not np.allclose(blocks.predict(feats)[0], net.predict(feats)[0], atol=1e-4)
    assert window_starts(50, 12, 5) == [0, 5, 10, 15, 20, 25, 30, 35, 38] and window_starts(7, 12, 5) == [0]


@pytest.mark.parametrize("loss", ["paper", "release"])
def test_loss_is_zero_for_perfect_predictions_and_grows_with_errors(loss, monkeypatch):
    cfg = HeadNetConfig(**{**MICRO.__dict__, "loss": loss})
    net = build_model(cfg)
    rng = np.random.default_rng(1)
    omega = torch.from_numpy(rng.normal(size=(2, 12, 3))).float()
    step = torch.from_numpy(rng.uniform(0.0, 0.05, size=(2, 12))).float()
    q0 = torch.nn.functional.normalize(torch.randn(2, 4), dim=-1)
    q = integrate_rotations(None, q0, omega, 1 / FPS)
    valid = torch.ones(2, 12, dtype=torch.bool)
    valid[1, 8:] = False
    batch = {
        "features": torch.zeros(2, 12, cfg.features.dim),
        "valid": valid,
        "omega": omega,
        "step": step,
        "q0": q0,
        "q": q,
    }
    monkeypatch.setattr(net, "forward", lambda f, v: (omega, cfg.dist_scale * step))
    total, count = net.loss_terms(batch, None)  # type: ignore[arg-type]
    assert float(total) < 1e-4 and float(count) == 20
    monkeypatch.setattr(net, "forward", lambda f, v: (omega + 0.3, cfg.dist_scale * step))
    assert float(net.loss_terms(batch, None)[0]) > 1.0  # type: ignore[arg-type]


def test_statistics_and_height_prior_travel_with_the_weights():
    net = build_model(MICRO)
    feats = np.random.default_rng(0).normal(loc=3.0, scale=2.0, size=(500, MICRO.features.dim))
    net.set_statistics(feats, height_prior=1.62)
    state = net.state_dict()
    assert {"feat_mean", "feat_std", "height_prior"} <= set(state)
    assert float(state["height_prior"]) == pytest.approx(1.62) and float(
        state["feat_mean"].mean()
    ) == pytest.approx(3.0, abs=0.1)


def test_paper_preset_has_the_official_sizes():
    c = model_preset("headnet", "paper")
    assert (c.window, c.n_layers, c.n_heads, c.d_k, c.d_model, c.mlp, c.dist_scale) == (
        60,
        2,
        4,
        256,
        256,
        (1024, 512, 256),
        10.0,
    )


def test_dense_flow_field_is_the_cell_mean_in_normalized_units():
    from egoego_lib.models.flow_encoder import dense_flow_field, split_dense

    rng = np.random.default_rng(3)
    flow = rng.normal(size=(2, 12, 18, 2))
    flow[0, 0, 0] = np.nan  # skipped, not propagated
    f = dense_flow_field(flow, K, 3)
    assert f.shape == (2, 2 * 9 + 6) and np.isfinite(f).all()
    cfg = FlowFeatureConfig(size=0, grid=4, dense=3)
    feats = np.concatenate([np.zeros((2, cfg.handmade_dim), np.float32), f], axis=1)
    assert feats.shape[1] == cfg.dim
    field, xs, ys = split_dense(feats, cfg)
    # cell (row 1, col 2) covers rows 4-7, columns 12-17; u / fx, v / fy
    want = flow[1, 4:8, 12:18].reshape(-1, 2).mean(0) / [K[0, 0], K[1, 1]]
    np.testing.assert_allclose(field[1, 1, 2], want, rtol=1e-5)
    np.testing.assert_allclose(
        field[0, 0, 0], np.nanmean(flow[0, :4, :6].reshape(-1, 2), 0) / 56.0, rtol=1e-5
    )
    np.testing.assert_allclose(xs[0], (np.array([2.5, 8.5, 14.5]) - K[0, 2]) / K[0, 0], rtol=1e-6)
    np.testing.assert_allclose(ys[0], (np.array([1.5, 5.5, 9.5]) - K[1, 2]) / K[1, 1], rtol=1e-6)
    tf, tx, _ = split_dense(torch.from_numpy(feats), cfg)  # torch and numpy split alike
    np.testing.assert_allclose(tf.numpy(), field) and np.testing.assert_allclose(tx.numpy(), xs)
    with pytest.raises(ValueError, match="at least that size"):
        dense_flow_field(flow, K, 13)
    with pytest.raises(ValueError, match="no dense flow field"):
        split_dense(feats, FlowFeatureConfig(size=0, grid=4))
    # caches of the hand-made features keep their key; the dense ones get another
    from egoego_lib.train.head_data import feature_key

    assert "dense" not in FlowFeatureConfig().cache_dict()
    assert feature_key(FlowFeatureConfig(dense=28)) != feature_key(FlowFeatureConfig())


@pytest.mark.parametrize("encoder", ["cnn", "cnn+features"])
def test_cnn_encoder_learns_a_rotation_from_the_dense_field(encoder):
    """The CNN sees the dense field (and only it, for ``cnn``): a few steps on rotation flows lower the
    angular-velocity error; the hand-made part is ignored by ``cnn``; configs without a field are refused."""
    from egoego_lib.models.flow_encoder import dense_flow_field
    from egoego_lib.models.headnet import headnet_with_encoder

    cfg = headnet_with_encoder(MICRO, encoder)
    assert cfg.features.dense == 28 and cfg.encoder == encoder
    assert headnet_with_encoder(cfg, "features") == MICRO
    with pytest.raises(ValueError, match="dense flow field"):
        HeadNetConfig(**{**MICRO.__dict__, "encoder": "cnn"})
    rng = np.random.default_rng(0)
    w = rng.uniform(-0.02, 0.02, size=(24, 3))
    dense = np.concatenate([dense_flow_field(rotation_flow(x, 56), K / [[2], [2], [1]], 28) for x in w])
    feats = np.concatenate([rng.normal(size=(24, cfg.features.handmade_dim)), dense], axis=1)
    x = torch.from_numpy(feats).float().reshape(2, 12, -1)
    target = torch.from_numpy(w * FPS).float().reshape(2, 12, 3)
    valid = torch.ones(2, 12, dtype=torch.bool)
    torch.manual_seed(0)
    net = build_model(cfg)
    net.set_statistics(feats, 1.6)
    if encoder == "cnn":  # the hand-made part does not reach the output
        noisy = x.clone()
        noisy[..., : cfg.features.handmade_dim] += 5.0
        torch.testing.assert_close(net(noisy, valid)[0], net(x, valid)[0])
    opt = torch.optim.Adam(net.parameters(), lr=3e-3)
    errs = []
    for _ in range(60):
        err = (net(x, valid)[0] - target).abs().mean()
        opt.zero_grad()
        err.backward()
        opt.step()
        errs.append(err.item())
    assert errs[-1] < 0.5 * errs[0], errs[::10]
