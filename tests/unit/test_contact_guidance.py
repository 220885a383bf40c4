"""Contact guidance (egoego_lib.pipeline.guidance): the weights, the smoothing as a gradient step, the
window conventions (a guided x0 decodes to the settled world feet), and the sampler's use of a guide."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from egoego_lib.body.head_relative import HeadWindowFrame, ZScoreNormalizer, decode_body
from egoego_lib.conventions import FOOT_JOINTS, HEAD, NUM_JOINTS, POSE_DIMS
from egoego_lib.models import SamplerConfig
from egoego_lib.pipeline.guidance import (
    ContactGuidance,
    contact_guide,
    rest_weight,
    settle_body,
    settle_feet,
    smooth_resting,
)
from tests.unit.test_models import _Oracle, micro_diffusion


def test_rest_weight_is_the_fs_height_weight_capped_at_one():
    H = torch.tensor([0.08, 0.04, 0.08, 0.04])
    h = torch.tensor([[[0.0, 0.04, 0.04, 0.02], [-0.05, 0.2, 0.08, 0.0]]])
    w = rest_weight(h, H)
    expected = [[[1.0, 0.0, 2 - 2**0.5, 2 - 2**0.5], [1.0, 0.0, 0.0, 1.0]]]
    torch.testing.assert_close(w, torch.tensor(expected), atol=1e-6, rtol=0)


def test_smoothing_is_a_gradient_step_on_the_sliding_of_resting_feet():
    g = torch.Generator().manual_seed(0)
    xy = torch.randn(2, 9, 4, 2, generator=g, dtype=torch.float64)
    w = torch.rand(2, 9, 4, generator=g, dtype=torch.float64)
    leaf = xy.clone().requires_grad_(True)
    pair = torch.minimum(w[:, 1:], w[:, :-1])
    energy = 0.5 * (pair[..., None] * (leaf[:, 1:] - leaf[:, :-1]) ** 2).sum()
    energy.backward()
    torch.testing.assert_close(smooth_resting(xy, w, 0.3, 1), xy - 0.3 * leaf.grad)


def test_a_resting_foot_stops_sliding_and_a_flying_foot_is_not_touched():
    T = 30
    xy = torch.zeros(1, T, 4, 2, dtype=torch.float64)
    xy[..., 0] = torch.linspace(0.0, 0.6, T, dtype=torch.float64)[
        None, :, None
    ]  # every joint slides 0.6 m forward
    w = torch.zeros(1, T, 4, dtype=torch.float64)
    w[:, :, 0] = 1.0  # joint 0 rests the whole time; the others fly

    def slide(a):
        return (a[:, 1:] - a[:, :-1]).norm(dim=-1).sum(1)[0, 0].item()

    out = smooth_resting(xy, w, 0.5, 400)
    assert slide(out) < 0.1 * 0.6 < slide(smooth_resting(xy, w, 0.5, 40)) < 0.6
    torch.testing.assert_close(out[:, :, 1:], xy[:, :, 1:])
    # the smoothing moves the foot to its run's centre, it does not drag it anywhere
    assert out[0, :, 0, 0].mean().item() == pytest.approx(0.3, abs=1e-9)


def test_feet_above_the_floor_keep_their_path_and_heights_never_change():
    T = 20
    feet = torch.zeros(1, T, 4, 3, dtype=torch.float64)
    feet[..., 0] = torch.linspace(0, 1, T)[None, :, None]
    feet[..., 2] = 0.02
    feet[:, :, 2:, 2] = 0.5  # the right ankle and toe are up in the air
    out = settle_feet(feet, ContactGuidance(strength=0.5, iterations=50, floor_quantile=0.0))
    torch.testing.assert_close(out[..., 2], feet[..., 2])
    torch.testing.assert_close(out[:, :, 2:], feet[:, :, 2:])
    assert (out[:, 1:, :2, 0] - out[:, :-1, :2, 0]).abs().sum() < 0.5 * (
        feet[:, 1:, :2, 0] - feet[:, :-1, :2, 0]
    ).abs().sum()


def test_a_guided_window_decodes_to_the_settled_world_feet():
    """The guide works in normalized window coordinates; decoded, it must equal settle_feet in the world."""
    rng = np.random.default_rng(3)
    T = 16
    norm = ZScoreNormalizer(
        rng.normal(0, 0.3, POSE_DIMS), rng.uniform(0.1, 0.5, POSE_DIMS), np.zeros(15), np.ones(15)
    )
    p = np.cumsum(rng.normal(0, 0.03, (T, 3)), 0) + np.array([4.0, -2.0, 1.6])
    frame = HeadWindowFrame(yaw=0.7, origin_xy=p[0, :2].copy())
    R = np.broadcast_to(np.eye(3), (T, 3, 3))
    x0 = torch.from_numpy(rng.normal(0, 1, (2, 24, POSE_DIMS))).float()  # 8 padding frames
    cfg = ContactGuidance(strength=0.4, iterations=10, start=0.5, ankle_height=5.0, toe_height=5.0)
    guide = contact_guide(cfg, norm, p, frame, timesteps=1000)
    assert guide(500, x0) is x0  # the noisier half of the schedule is not guided
    out = guide(10, x0)
    changed = (out != x0).any(dim=(0, 1)).nonzero().flatten().tolist()
    assert changed and set(changed) <= {3 * j + a for j in FOOT_JOINTS for a in range(2)}
    torch.testing.assert_close(out[:, T:], x0[:, T:])  # padding untouched
    before, _ = decode_body(norm.denormalize(x0[:, :T].double().numpy()), p, R, frame)
    after, _ = decode_body(norm.denormalize(out[:, :T].double().numpy()), p, R, frame)
    want = settle_feet(torch.from_numpy(before[:, :, list(FOOT_JOINTS)]), cfg).numpy()
    np.testing.assert_allclose(after[:, :, list(FOOT_JOINTS)], want, atol=2e-5)
    np.testing.assert_allclose(after[:, :, HEAD], p[None].repeat(2, 0), atol=1e-12)


def test_eased_corrections_keep_the_rest_and_release_the_foot_without_a_jump():
    T = 30
    feet = torch.zeros(1, T, 4, 3, dtype=torch.float64)
    feet[..., 0] = torch.linspace(0.0, 1.5, T, dtype=torch.float64)[None, :, None]  # sliding at 1.5 m/s
    feet[:, 15:, :, 2] = 0.3  # on the floor for 15 frames, then lifted
    hard = settle_feet(feet, ContactGuidance(ease=0, floor_quantile=0.0))
    eased = settle_feet(feet, ContactGuidance(ease=4, floor_quantile=0.0))
    torch.testing.assert_close(eased[:, :15], hard[:, :15])  # resting frames keep their full correction
    torch.testing.assert_close(hard[:, 15:], feet[:, 15:])  # without easing, the lifted foot is left alone
    # ... so it jumps back to its own path at the first lifted frame; easing spreads that over a few frames
    assert np.linalg.norm(eased[:, 15:, 0, :2] - feet[:, 15:, 0, :2], axis=-1).max() > 0.01

    def steps(a: torch.Tensor) -> float:  # the largest one-frame move of the first foot joint
        return (a[0, 1:, 0, :2] - a[0, :-1, 0, :2]).norm(dim=-1).max().item()

    assert steps(eased) < 0.8 * steps(hard)


def test_settle_body_moves_only_the_feet():
    rng = np.random.default_rng(0)
    j = rng.normal(0, 0.01, (2, 10, NUM_JOINTS, 3))
    out = settle_body(j, ContactGuidance(strength=0.5))
    others = [k for k in range(NUM_JOINTS) if k not in FOOT_JOINTS]
    np.testing.assert_array_equal(out[:, :, others], j[:, :, others])
    assert not np.allclose(out[:, :, list(FOOT_JOINTS)], j[:, :, list(FOOT_JOINTS)])


def test_the_sampler_goes_on_from_the_guided_estimate():
    model = micro_diffusion(timesteps=50)
    model.denoiser = _Oracle(torch.full((1, 12, POSE_DIMS), 0.5))
    cond, valid = torch.zeros(2, 12, POSE_DIMS), torch.ones(2, 12, dtype=torch.bool)
    seen: list[int] = []

    def guide(t, x0):
        seen.append(t)
        return x0 * 0 - 0.25

    sampler = SamplerConfig("ddim", steps=5)
    out = model.predict(cond, valid, sampler=sampler, guide=guide)
    torch.testing.assert_close(out, torch.full_like(out, -0.25))
    assert seen == sorted(seen, reverse=True) and len(seen) == 5 and seen[-1] == 0


@pytest.mark.parametrize(
    "kw",
    [
        {"strength": -0.1},
        {"strength": 0.6},
        {"iterations": 0},
        {"start": 0.0},
        {"mode": "before"},
        {"ease": -1},
    ],
)
def test_bad_guidance_settings_are_refused(kw):
    with pytest.raises(ValueError, match="contact guidance"):
        ContactGuidance(**kw)
