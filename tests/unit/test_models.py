"""Stage-2 models: the official denoiser's structure, the diffusion schedule and samplers (checked against
an oracle denoiser), and the baselines' causality and head-only inputs."""

from __future__ import annotations

import dataclasses
import math

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from egoego_lib.conventions import HEAD_POS_SLICE, HEAD_ROT6D_SLICE, POSE_DIMS
from egoego_lib.models import (
    HEAD_DIMS,
    AvatarPoserConfig,
    AvatarPoserHead,
    DenoiserConfig,
    DiffusionConfig,
    DiffusionModelConfig,
    HeadDiffusion,
    KinpolyHead,
    KinpolyHeadConfig,
    SamplerConfig,
    StepRandom,
    beta_schedule,
    build_model,
    ddim_timesteps,
    from_dict,
    model_config_from_dict,
    model_preset,
    noisiest_steps,
    num_parameters,
    to_dict,
)

MICRO = DenoiserConfig(n_layers=1, n_heads=2, d_k=8, d_model=16, d_ff=32, dropout=0.0, time_hidden=16)


def micro_diffusion(timesteps: int = 20, **kw) -> HeadDiffusion:
    torch.manual_seed(0)
    return HeadDiffusion(
        DiffusionModelConfig(denoiser=MICRO, diffusion=DiffusionConfig(timesteps=timesteps, **kw))
    )


def test_head_dims_are_the_official_nine():
    assert list(HEAD_DIMS) == [*range(45, 48), *range(156, 162)]
    assert HEAD_POS_SLICE == slice(45, 48) and HEAD_ROT6D_SLICE == slice(156, 162)


def test_paper_preset_has_the_official_sizes():
    model = build_model(model_preset("diffusion", "paper"))
    c = model.config.denoiser
    assert (c.n_layers, c.n_heads, c.d_k, c.d_model, c.dropout) == (4, 4, 256, 512, 0.1)
    assert model.denoiser.input.in_features == 2 * POSE_DIMS  # [x_t | x_cond]
    # EGOEGO_OFFICIAL.md: ~2.63 M per layer x 4 + input 0.20 M + step MLP 0.15 M + output 0.10 M = 11.0 M.
    assert 10.9e6 < num_parameters(model) < 11.1e6
    layer = sum(p.numel() for p in model.denoiser.stack.layers[0].parameters())
    assert 2.60e6 < layer < 2.66e6


def test_tiny_preset_is_small_and_dropout_free():
    # d_model 240 (wider than the head-relative 213-d input, issue 12): about 1.15 M parameters, a
    # tenth of the release's 11 M.
    model = build_model(model_preset("diffusion", "tiny"))
    assert 1.0e6 < num_parameters(model) < 1.25e6 and model.config.denoiser.dropout == 0.0


def test_step_token_is_prepended_and_changes_the_output():
    model = micro_diffusion().denoiser.eval()
    x = torch.randn(2, 30, POSE_DIMS)
    valid = torch.ones(2, 30, dtype=torch.bool)
    a = model(x, torch.tensor([0, 0]), x, valid)
    b = model(x, torch.tensor([7, 7]), x, valid)
    assert a.shape == (2, 30, POSE_DIMS)
    assert (a - b).abs().max() > 1e-4


def test_padding_does_not_leak_into_valid_frames():
    """Padded keys are masked: what the padding holds cannot change a valid frame's output."""
    model = micro_diffusion().denoiser.eval()
    x = torch.randn(1, 40, POSE_DIMS)
    valid = torch.zeros(1, 40, dtype=torch.bool)
    valid[:, :25] = True
    t = torch.tensor([5])
    a = model(x, t, x, valid)
    y = x.clone()
    y[:, 25:] = 100 * torch.randn_like(y[:, 25:])
    b = model(y, t, y, valid)
    torch.testing.assert_close(a[:, :25], b[:, :25], atol=1e-5, rtol=1e-5)


def test_cosine_schedule_matches_its_closed_form():
    cfg = DiffusionConfig()
    betas = beta_schedule(cfg)
    assert betas.shape == (1000,) and (betas > 0).all() and (betas <= 0.999).all()
    ac = torch.cumprod(1 - betas, 0)
    assert (ac[1:] < ac[:-1]).all() and ac[-1] < 1e-4
    f = lambda t: math.cos((t / 1000 + 0.008) / 1.008 * math.pi / 2) ** 2  # noqa: E731
    for t in (0, 100, 500, 900):
        assert ac[t].item() == pytest.approx(f(t + 1) / f(0), rel=1e-6)


def test_q_sample_has_the_marginal_of_the_forward_process():
    model = micro_diffusion(timesteps=100)
    x0 = torch.full((4000, 1, 3), 0.7)
    t = torch.full((4000,), 40)
    xt = model.q_sample(x0, t, torch.randn(4000, 1, 3, generator=torch.Generator().manual_seed(1)))
    a = model.alphas_cumprod[40].item()
    assert xt.mean().item() == pytest.approx(math.sqrt(a) * 0.7, abs=0.02)
    assert xt.var().item() == pytest.approx(1 - a, rel=0.05)


@given(st.integers(1, 1000))
@settings(max_examples=30, deadline=None)
def test_ddim_timesteps_are_descending_and_span_the_schedule(k):
    steps = ddim_timesteps(1000, k)
    assert steps == sorted(set(steps), reverse=True) and len(steps) == k
    assert steps[0] == 999 and (k == 1 or steps[-1] == 0)


def test_ddim_timesteps_reject_too_many_steps():
    with pytest.raises(ValueError, match="DDIM steps"):
        ddim_timesteps(50, 51)


class _Oracle(torch.nn.Module):
    """A denoiser that always predicts the same clean x0 (so every sampler must return it)."""

    def __init__(self, target):
        super().__init__()
        self.target = target
        self.calls = 0

    def forward(self, x_t, t, x_cond, valid):
        self.calls += 1
        return self.target.expand_as(x_t)


@pytest.mark.parametrize(
    "sampler",
    [SamplerConfig("ddpm"), SamplerConfig("ddim", steps=7), SamplerConfig("ddim", steps=5, eta=1.0)],
)
def test_samplers_recover_x0_from_an_oracle_denoiser(sampler):
    model = micro_diffusion(timesteps=50)
    target = torch.rand(1, 12, POSE_DIMS) * 1.6 - 0.8
    model.denoiser = _Oracle(target)
    cond, valid = torch.zeros(2, 12, POSE_DIMS), torch.ones(2, 12, dtype=torch.bool)
    out = model.predict(cond, valid, generator=torch.Generator().manual_seed(0), sampler=sampler)
    torch.testing.assert_close(out, target.expand(2, -1, -1), atol=1e-5, rtol=0)
    assert model.denoiser.calls == (50 if sampler.method == "ddpm" else sampler.steps)


def test_predicted_x0_is_clamped():
    model = micro_diffusion(timesteps=20)
    model.denoiser = _Oracle(torch.full((1, 8, POSE_DIMS), 3.0))
    cond, valid = torch.zeros(1, 8, POSE_DIMS), torch.ones(1, 8, dtype=torch.bool)
    out = model.predict(cond, valid, sampler=SamplerConfig("ddim", steps=4))
    assert out.max().item() == pytest.approx(1.0)
    free = model.predict(cond, valid, sampler=SamplerConfig("ddim", steps=4, clip_x0=False))
    assert free.max().item() == pytest.approx(3.0)


@pytest.mark.parametrize("mode", ["clean", "noised"])
def test_prefix_frames_are_kept(mode):
    model = micro_diffusion(timesteps=20).eval()
    prefix = torch.rand(3, 5, POSE_DIMS) - 0.5
    cond, valid = torch.zeros(3, 16, POSE_DIMS), torch.ones(3, 16, dtype=torch.bool)
    for sampler in (SamplerConfig("ddpm", prefix=mode), SamplerConfig("ddim", steps=6, prefix=mode)):
        out = model.predict(cond, valid, prefix, torch.Generator().manual_seed(2), sampler)
        torch.testing.assert_close(out[:, :5], prefix)


def test_sampling_is_reproducible_and_diverse():
    model = micro_diffusion(timesteps=20).eval()
    cond, valid = torch.zeros(2, 10, POSE_DIMS), torch.ones(2, 10, dtype=torch.bool)
    s = SamplerConfig("ddim", steps=5)
    a = model.predict(cond, valid, None, torch.Generator().manual_seed(3), s)
    b = model.predict(cond, valid, None, torch.Generator().manual_seed(3), s)
    torch.testing.assert_close(a, b)
    assert (a[0] - a[1]).abs().max() > 1e-3  # two draws of one batch differ


def test_step_random_rows_are_slices_of_the_global_draw():
    full = StepRandom(5, 17, 6)
    part = StepRandom(5, 17, 6, rows=torch.tensor([1, 3, 5]))
    torch.testing.assert_close(part.randint(1000), full.randint(1000)[1::2])
    torch.testing.assert_close(part.randn(4, 2), full.randn(4, 2)[1::2])
    assert not torch.equal(StepRandom(5, 18, 6).randn(4), StepRandom(5, 17, 6).randn(4))


def test_diffusion_loss_is_deterministic_per_step():
    model = micro_diffusion(timesteps=30)
    x0, valid = torch.rand(4, 20, POSE_DIMS) - 0.5, torch.ones(4, 20, dtype=torch.bool)
    a = model.loss_terms(x0, valid, StepRandom(0, 3, 4))
    b = model.loss_terms(x0, valid, StepRandom(0, 3, 4))
    c = model.loss_terms(x0, valid, StepRandom(0, 4, 4))
    assert a.shape == (4, 20, POSE_DIMS) and (a >= 0).all()
    torch.testing.assert_close(a, b)
    assert not torch.allclose(a, c)


def test_high_noise_share_redraws_that_share_of_steps_from_the_noisiest_fifth():
    uniform = StepRandom(0, 1, 4000).randint(1000)
    rng = StepRandom(0, 1, 4000)
    assert torch.equal(noisiest_steps(rng, rng.randint(1000), 1000, 0.0), uniform)  # the release's draw
    rng = StepRandom(0, 1, 4000)
    t = noisiest_steps(rng, rng.randint(1000), 1000, 0.5)
    changed = t != uniform
    assert (t[changed] >= 800).all() and t.max() <= 999
    # half redrawn (a fifth of those land where they were drawn from anyway): P(t >= 800) = 0.5 + 0.5 * 0.2
    assert abs((t >= 800).float().mean().item() - 0.6) < 0.03
    rng = StepRandom(0, 1, 4000)
    assert (noisiest_steps(rng, rng.randint(1000), 1000, 1.0) >= 800).all()
    with pytest.raises(ValueError, match="high_noise_share"):
        noisiest_steps(rng, uniform, 1000, 1.5)


@pytest.mark.parametrize("scaling", ["none", "signal"])
def test_input_scaling_hands_the_denoiser_the_signal_share_of_x_t(scaling):
    model = micro_diffusion(timesteps=30, input_scaling=scaling)
    seen = []
    model.denoiser.forward = lambda x, t, c, v: seen.append((x, t)) or torch.zeros_like(x)  # type: ignore[method-assign]
    x0, valid = torch.rand(3, 12, POSE_DIMS), torch.ones(3, 12, dtype=torch.bool)
    model.loss_terms(x0, valid, StepRandom(0, 0, 3))
    rng = StepRandom(0, 0, 3)  # the same draws again: x_t as the loss made it
    t = rng.randint(30)
    x_t = model.q_sample(x0, t, rng.randn(12, POSE_DIMS))
    scale = model.sqrt_ac[t][:, None, None] if scaling == "signal" else 1.0
    torch.testing.assert_close(seen[0][0], scale * x_t)
    # sampling starts at the noisiest step, where the signal-scaled input is all but zero
    model.predict(x0, valid, sampler=SamplerConfig(method="ddim", steps=3, temperature=1.0))
    x_first, t_first = seen[1]
    assert int(t_first[0]) == 29
    assert (x_first.abs().max() < 0.05) == (scaling == "signal")


def _head_only_check(model, predict):
    """Changing every non-head dim of the condition must not change the prediction."""
    cond = torch.rand(2, 30, POSE_DIMS) - 0.5
    other = cond.clone()
    off = torch.ones(POSE_DIMS, dtype=torch.bool)
    off[list(HEAD_DIMS)] = False
    other[..., off] = torch.rand_like(other[..., off]) * 5
    valid = torch.ones(2, 30, dtype=torch.bool)
    torch.testing.assert_close(predict(cond, valid), predict(other, valid))


def test_every_model_sees_only_the_head():
    torch.manual_seed(0)
    diff = micro_diffusion(timesteps=10).eval()
    s = SamplerConfig("ddim", steps=3)
    _head_only_check(diff, lambda c, v: diff.predict(c, v, None, torch.Generator().manual_seed(0), s))
    ap = AvatarPoserHead(AvatarPoserConfig(d_model=16, n_layers=1, n_heads=2, d_ff=16)).eval()
    _head_only_check(ap, lambda c, v: ap.predict(c, v))
    kp = KinpolyHead(KinpolyHeadConfig(hidden=16, n_layers=1)).eval()
    torch.nn.init.normal_(kp.mlp[-1].weight, std=0.1)
    _head_only_check(kp, lambda c, v: kp.predict(c, v))


def test_look_back_mask_by_hand():
    from egoego_lib.models.denoiser import look_back_mask

    assert look_back_mask(5, 0, torch.device("cpu")) is None
    # tokens: step, f0, f1, f2, f3; context 2 -> each frame sees itself and the one before, and the step
    expected = torch.tensor(
        [
            [1, 1, 1, 1, 1],
            [1, 1, 0, 0, 0],
            [1, 1, 1, 0, 0],
            [1, 0, 1, 1, 0],
            [1, 0, 0, 1, 1],
        ],
        dtype=torch.bool,
    )
    assert torch.equal(look_back_mask(5, 2, torch.device("cpu")), expected)
    with pytest.raises(ValueError, match="context"):
        look_back_mask(5, -1, torch.device("cpu"))


def test_a_one_layer_look_back_denoiser_does_not_see_later_frames_or_frames_out_of_its_band():
    """One layer: frame i's output depends on frames i - 3 .. i only (and on the step token, which in the
    first layer holds only the step's embedding); with full attention it depends on every frame."""
    torch.manual_seed(0)
    banded = HeadDiffusion(
        DiffusionModelConfig(denoiser=dataclasses.replace(MICRO, context=4))
    ).denoiser.eval()
    x = torch.randn(1, 30, POSE_DIMS)
    valid = torch.ones(1, 30, dtype=torch.bool)
    t = torch.tensor([3])
    base = banded(x, t, x, valid)
    y = x.clone()
    y[:, 20] += 5.0
    out = banded(y, t, y, valid)
    torch.testing.assert_close(out[:, :20], base[:, :20])  # a later frame never reaches an earlier one
    torch.testing.assert_close(out[:, 24:], base[:, 24:])  # nor beyond the band
    assert (out[:, 20:24] - base[:, 20:24]).abs().amax(-1).min() > 1e-4
    full = micro_diffusion().denoiser.eval()
    assert (full(y, t, y, valid)[:, :20] - full(x, t, x, valid)[:, :20]).abs().amax(-1).min() > 1e-6


def test_avatarposer_sees_only_its_40_frame_past():
    torch.manual_seed(0)
    model = AvatarPoserHead(AvatarPoserConfig(d_model=16, n_layers=2, n_heads=2, d_ff=16, context=40)).eval()
    cond = torch.rand(1, 120, POSE_DIMS) - 0.5
    valid = torch.ones(1, 120, dtype=torch.bool)
    base = model.predict(cond, valid)
    future = cond.clone()
    future[:, 80:, list(HEAD_DIMS)] += 1.0
    # Two layers of a 40-frame band reach back 78 frames, the velocity feature one more; nothing reaches forward.
    torch.testing.assert_close(model.predict(future, valid)[:, :80], base[:, :80])
    past = cond.clone()
    past[:, :1, list(HEAD_DIMS)] += 1.0
    torch.testing.assert_close(model.predict(past, valid)[:, 80:], base[:, 80:], atol=1e-6, rtol=0)
    assert (model.predict(past, valid)[:, 79] - base[:, 79]).abs().max() > 1e-7
    assert (model.predict(past, valid)[:, :5] - base[:, :5]).abs().max() > 1e-4


def test_kinpoly_rolls_out_causally_from_the_prefix():
    torch.manual_seed(0)
    model = KinpolyHead(KinpolyHeadConfig(hidden=16, n_layers=1)).eval()
    torch.nn.init.normal_(model.mlp[-1].weight, std=0.05)
    cond = torch.rand(2, 20, POSE_DIMS) - 0.5
    valid = torch.ones(2, 20, dtype=torch.bool)
    prefix = torch.rand(2, 4, POSE_DIMS)
    out = model.predict(cond, valid, prefix)
    torch.testing.assert_close(out[:, :4], prefix)
    later = cond.clone()
    later[:, 10:, list(HEAD_DIMS)] += 1.0
    torch.testing.assert_close(model.predict(later, valid, prefix)[:, :10], out[:, :10])
    assert (model.predict(later, valid, prefix)[:, 10:] - out[:, 10:]).abs().max() > 1e-4
    assert model.loss_terms(cond, valid, StepRandom(0, 0, 2)).shape == (2, 20, POSE_DIMS)


@pytest.mark.parametrize("kind", ["diffusion", "avatarposer", "kinpoly_head"])
@pytest.mark.parametrize("preset", ["paper", "tiny"])
def test_model_configs_round_trip_through_plain_dicts(kind, preset):
    cfg = model_preset(kind, preset)
    assert model_config_from_dict(to_dict(cfg)) == cfg


def test_config_errors_name_the_bad_field():
    d = to_dict(model_preset("diffusion", "tiny"))
    d["denoiser"]["n_layerz"] = 3
    with pytest.raises(ValueError, match="n_layerz"):
        model_config_from_dict(d)
    with pytest.raises(ValueError, match="kind"):
        model_config_from_dict({"kind": "vae"})
    with pytest.raises(ValueError, match="method"):
        from_dict(SamplerConfig, {"method": "euler"})


def test_head_only_prior_is_trained_as_a_regressor_and_the_diffusion_runs_on_the_residual():
    from egoego_lib.models.diffusion import diffusion_with_prior

    base = DiffusionModelConfig(
        denoiser=DenoiserConfig(**{**MICRO.__dict__, "cond_dims": 15}),
        diffusion=DiffusionConfig(timesteps=30),
    )
    with pytest.raises(ValueError, match="prior_input"):
        DiffusionModelConfig(denoiser=base.denoiser, diffusion=DiffusionConfig(prior="head_only"))
    with pytest.raises(ValueError, match="head-relative"):
        diffusion_with_prior(DiffusionModelConfig(denoiser=MICRO), "head_only")
    cfg = diffusion_with_prior(base, "head_only")
    assert diffusion_with_prior(cfg, "none") == base
    torch.manual_seed(0)
    model = HeadDiffusion(cfg)
    assert model.denoiser.input.in_features == 2 * POSE_DIMS + 15
    calls = []
    real = model.denoiser.forward

    def spy(x, t, c, v, prior=None):
        out = real(x, t, c, v, prior)
        calls.append((x, t, prior, out))
        return out

    model.denoiser.forward = spy  # type: ignore[method-assign]
    x0, cond = torch.randn(3, 12, POSE_DIMS), torch.randn(3, 12, 15)
    valid = torch.ones(3, 12, dtype=torch.bool)
    terms = model.loss_terms(x0, valid, StepRandom(0, 0, 3), cond)
    (head, t_head, p_head, answer), (x_t, t, p_diff, pred) = calls
    # the head-only pass: no noisy input, no prior, the noisiest step; its answer, detached, is the prior
    assert not head.any() and not p_head.any() and (t_head == 29).all()
    torch.testing.assert_close(p_diff, answer.detach())
    assert not p_diff.requires_grad and answer.requires_grad
    # the diffusion pass noises the residual x0 - prior (the same draws as the release's loss makes)
    rng = StepRandom(0, 0, 3)
    t_draw = rng.randint(30)
    noise = rng.randn(12, POSE_DIMS)
    torch.testing.assert_close(t, t_draw)
    torch.testing.assert_close(x_t, model.q_sample(x0 - p_diff, t, noise))
    # the loss: x0 as prior + predicted residual, plus the head-only answer's x0 loss (both L1 here)
    torch.testing.assert_close(terms, (p_diff + model._x0(pred, x_t, t) - x0).abs() + (answer - x0).abs())
    # sampling: one head-only pass, then every denoising step gets its answer; the sample is prior + residual
    calls.clear()
    with torch.no_grad():
        model.predict(cond, valid, sampler=SamplerConfig(method="ddim", steps=4))
    assert len(calls) == 5 and not calls[0][0].any()
    for _, _, prior, _ in calls[1:]:
        torch.testing.assert_close(prior, calls[0][3])
    model.denoiser.forward = lambda x, t, c, v, prior=None: (  # type: ignore[method-assign]
        real(x, t, c, v, prior) if not x.any() else torch.zeros_like(x)  # residual 0 at every step
    )
    with torch.no_grad():
        first = x0[:, :3] + 5.0
        out = model.predict(cond, valid, prefix=first, sampler=SamplerConfig(method="ddim", steps=4))
        torch.testing.assert_close(out[:, 3:], model.head_only(cond, valid)[:, 3:])
        torch.testing.assert_close(out[:, :3], first)  # a known prefix stays as given
    # the denoiser refuses a missing or a surplus prior
    model.denoiser.forward = real  # type: ignore[method-assign]
    with pytest.raises(ValueError, match="prior"):
        model.denoiser(x0, torch.zeros(3, dtype=torch.long), cond, valid)
    with pytest.raises(ValueError, match="prior"):
        HeadDiffusion(base).denoiser(x0, torch.zeros(3, dtype=torch.long), cond, valid, x0)
