"""Conditional Gaussian diffusion over 120-frame motion windows (official ``CondGaussianDiffusion``;
``reference/EGOEGO_OFFICIAL.md`` sections 4 and 5).

Training: cosine schedule (s = 0.008, betas clipped at 0.999), 1000 steps, t ~ U{0 .. 999}, the denoiser
predicts x0, L1 loss on all 198 dims. The condition tensor holds the clean head dims and fresh N(0, 1)
noise on every other dim (official ``p_losses``).

Sampling: ancestral DDPM over all steps (the paper) or DDIM over ``k`` evenly spaced steps (Song et al.
2021; a deviation the paper does not use); the predicted x0 is clamped to [-1, 1] at every step. A
``prefix`` (the frames a previous window already decided) is written into the first frames after every
step, as the release's sliding-window sampler does (``clean``), or noised to the current step
(``noised``, RePaint-style). The clamp applies to the release's min-max representation only (the
head-relative one is z-scored and unbounded); its condition is a separate compact tensor
(``DenoiserConfig.cond_dims``) instead of the head dims of the 198-d one.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Literal

import torch
from jaxtyping import Bool, Float, Int
from torch import Tensor, nn

from egoego_lib.conventions import POSE_DIMS
from egoego_lib.models.common import StepRandom, add_velocity_terms, head_mask
from egoego_lib.models.denoiser import DenoiserConfig, HeadConditionedDenoiser


@dataclass(frozen=True)
class DiffusionConfig:
    """The forward process and the training objective."""

    timesteps: int = 1000
    """Diffusion steps (official 1000)."""
    schedule: Literal["cosine", "linear"] = "cosine"
    """Beta schedule (official cosine; linear exists in the release but is unused)."""
    cosine_s: float = 0.008
    """Offset of the cosine schedule (official 0.008)."""
    loss: Literal["l1", "l2"] = "l1"
    """Element-wise loss between predicted and true x0 (official L1)."""
    cond_fill: Literal["noise", "zeros"] = "noise"
    """What the condition tensor holds off the head dims: fresh N(0, 1) noise (official) or zeros."""
    velocity_weight: float = 0.0
    """Weight of the same loss on frame-to-frame differences of the predicted x0 (0 = the release)."""
    parameterization: Literal["x0", "v"] = "x0"
    """What the network outputs: x0 itself (the release) or v, with ``x0 = sqrt(a_t) x_t - sqrt(1 - a_t) v``
    (Salimans & Ho 2022): the same x0 loss, but a skip connection that hands the network the noisy input
    at low noise, so its capacity goes to the high-noise steps."""
    input_scaling: Literal["none", "signal"] = "none"
    """What the denoiser is handed as its noisy input: x_t itself (the release) or ``sqrt(a_t) x_t``
    (``signal``), which fades the input out as it becomes noise, so that at the noisiest steps the
    frame tokens hold the head condition alone instead of 198 dims of noise the network must learn to
    ignore with the same weights that pass x_t through at low noise. The v-parameterization's skip
    (``x0 = sqrt(a_t) x_t - sqrt(1 - a_t) v``) still hands it x_t in full. Measured on the held-out CMU
    subjects with the benchmark's recipe (6000 steps), it sharpens the answer from the head alone (one
    DDIM step: 131.5 -> 127.7 mm MPJPE) but the low-noise steps then move away from it (DDIM-50 at
    temperature 0.3: 130.9 -> 137.1 mm, FS 10.8 -> 17.0 mm): off by default."""
    high_noise_share: float = 0.0
    """Share of training windows whose diffusion step is drawn from the noisiest fifth of the schedule
    (``t >= 0.8 T``) instead of uniformly (0 = the release). There x_t carries almost nothing of x0, so
    the network answers from the head alone: the step every sample starts from, and the one that sets its
    accuracy (one DDIM step from t = T - 1 is within 3 mm of 50 steps' MPJPE). Measured on the held-out
    CMU subjects after 2000 steps of the benchmark's recipe, 0.5 barely moves the one-step answer
    (133.1 -> 132.6 mm) and leaves the low-noise steps under-trained (DDIM-50 138 -> 153 mm): off by
    default."""
    cond_drop: float = 0.0
    """Share of training windows whose condition is replaced by zeros, so that the same network also
    models the unconditional motion and can be sampled with classifier-free guidance (0 = the release;
    head-relative condition only)."""
    prior: Literal["none", "head_only"] = "none"
    """``head_only`` (not in the release; head-relative condition only): the same network also answers
    from the head alone, in a pass with no noisy input (x_t = 0, step T - 1, prior 0) trained at every
    step with the x0 loss, as a regressor is; the diffusion then runs on the **residual** x0 - answer
    (gradient stopped through the answer), with the answer as one more input of every denoising pass, at
    training and at sampling (residual diffusion around a regressor's mean, as CARD, Han et al. 2022,
    does with a separately trained one). A sample is the head-only answer plus a drawn residual. Needs
    ``DenoiserConfig.prior_input``; costs a second network pass per training step (1.7x the step time)
    and one per sampled window. Measured on the held-out CMU subjects with the benchmark's recipe (6000
    steps, first 120 frames, single sample): the head-only answer itself reaches 131.7 mm MPJPE (FS 6.9),
    not the 121.9 of AvatarPoser-head trained alike, and the drawn residual adds error as a sample does
    around its mean (DDIM-50 at temperature 0.3 / 0: 137.6 / 136.8 mm against the default's 130.9 /
    129.1) while it lowers foot skating (FS 7.8 / 6.4 mm against 10.8 / 9.4). With the tiny profile's
    budget (1000 steps at batch 8, notebook 50's protocol) it fails outright (MPJPE 268 mm, FS 119 mm,
    against 220 / 22 without it): off by default."""


@dataclass(frozen=True)
class SamplerConfig:
    """How a window is sampled."""

    method: Literal["ddpm", "ddim"] = "ddpm"
    """Ancestral DDPM over every step (the paper) or DDIM over ``steps`` steps."""
    steps: int = 50
    """DDIM steps (ignored by DDPM, which always takes all ``timesteps``)."""
    eta: float = 0.0
    """DDIM stochasticity (0 = deterministic given x_T, 1 = DDPM-like variance)."""
    clip_x0: bool = True
    """Clamp the predicted x0 to [-1, 1] at every step (official ``clip_denoised=True``)."""
    prefix: Literal["clean", "noised"] = "clean"
    """How known prefix frames are written back after each step (official: clean values)."""
    temperature: float | None = None
    """Scale of the initial noise x_T (1 = a true sample, the release; below 1 with deterministic DDIM
    moves the draw towards the mode: a deviation the paper does not use). None: 1 for the release's
    representation, :data:`HEAD_RELATIVE_TEMPERATURE` for the head-relative one."""
    guidance: float = 1.0
    """Classifier-free guidance weight: x0 = x0(no condition) + w (x0(condition) - x0(no condition));
    1 = plain conditional sampling (the release). Needs a model trained with ``cond_drop > 0``. Measured
    on the held-out CMU subjects after 2000 steps of the benchmark's recipe with cond_drop 0.15: weights
    1 / 2 / 3 give MPJPE 142 / 163 / 181 mm; stronger guidance does not make the legs follow the head."""

    @property
    def num_evaluations(self) -> int | None:
        """Denoiser evaluations per window (None = the schedule's timesteps)."""
        return self.steps if self.method == "ddim" else None


@dataclass(frozen=True)
class DiffusionModelConfig:
    """EgoEgo's stage-2 model: denoiser + diffusion process."""

    kind: Literal["diffusion"] = "diffusion"
    """Tag of the model in serialized configs."""
    denoiser: DenoiserConfig = field(default_factory=DenoiserConfig)
    """The network (sizes; ``DenoiserConfig.preset``)."""
    diffusion: DiffusionConfig = field(default_factory=DiffusionConfig)
    """The forward process and the loss."""
    sampler: SamplerConfig = field(default_factory=SamplerConfig)
    """Default sampler when the caller does not choose one."""

    def __post_init__(self) -> None:
        prior = self.diffusion.prior
        if prior not in ("none", "head_only"):
            raise ValueError(f"diffusion prior must be 'none' or 'head_only', got {prior!r}")
        if (prior == "head_only") != self.denoiser.prior_input:
            raise ValueError(
                f"diffusion prior {prior!r} needs denoiser.prior_input={prior == 'head_only'} "
                "(use diffusion_with_prior)"
            )
        if prior == "head_only" and self.denoiser.cond_dims == POSE_DIMS:
            raise ValueError(
                "the head_only prior needs the head-relative condition (not the release's 198-d)"
            )


def diffusion_with_prior(
    config: DiffusionModelConfig, prior: Literal["none", "head_only"]
) -> DiffusionModelConfig:
    """``config`` with the given ``DiffusionConfig.prior`` and the matching denoiser input."""
    return replace(
        config,
        denoiser=replace(config.denoiser, prior_input=prior == "head_only"),
        diffusion=replace(config.diffusion, prior=prior),
    )


HEAD_RELATIVE_TEMPERATURE = 0.3
"""Default sampler temperature of head-relative models: on the held-out CMU subjects (bench_stage2_accuracy,
first 120 frames, DDIM-50) temperature 0 / 0.3 / 0.5 / 1 gave MPJPE 129 / 131 / 134 / 145 mm and FS 9.4 /
9.9 / 10.3 / 15.3 mm with samples 0 / 34 / 55 / (larger) mm apart (APD); 0.3 keeps most of the mode's
accuracy and still draws different bodies."""


def _normal_quantile(p: float) -> float:
    """x with P(N(0, 1) < x) = p (so ``randn > x`` keeps a share 1 - p)."""
    return float(torch.distributions.Normal(0.0, 1.0).icdf(torch.tensor(p)))


HIGH_NOISE_FROM = 0.8
"""Where the noisiest part of the schedule starts, as a share of its steps (``high_noise_share``)."""


def noisiest_steps(
    rng: StepRandom, uniform: Int[Tensor, " B"], timesteps: int, share: float
) -> Int[Tensor, " B"]:
    """Training steps: ``uniform`` (the release's t ~ U{0 .. T-1}) with a ``share`` of the rows redrawn
    from U{0.8 T .. T-1}. The extra draws come after the release's, so share 0 leaves its stream as it is."""
    if not 0.0 <= share <= 1.0:
        raise ValueError(f"high_noise_share must be in [0, 1], got {share}")
    if share == 0.0:
        return uniform
    lo = int(HIGH_NOISE_FROM * timesteps)
    high = rng.randint(timesteps - lo).to(uniform.device) + lo
    pick = rng.randn(1)[:, 0].to(uniform.device) > _normal_quantile(1.0 - share) if share < 1.0 else None
    return high if pick is None else torch.where(pick, high, uniform)


def beta_schedule(config: DiffusionConfig) -> Float[Tensor, " T"]:
    T = config.timesteps
    if config.schedule == "linear":
        scale = 1000 / T
        return torch.linspace(scale * 1e-4, scale * 0.02, T, dtype=torch.float64)
    x = torch.linspace(0, T, T + 1, dtype=torch.float64)
    ac = torch.cos(((x / T) + config.cosine_s) / (1 + config.cosine_s) * math.pi * 0.5) ** 2
    ac = ac / ac[0]
    return torch.clip(1 - ac[1:] / ac[:-1], 0, 0.999)


def ddim_timesteps(timesteps: int, steps: int) -> list[int]:
    """``steps`` evenly spaced diffusion steps from ``timesteps - 1`` down to 0 (both included)."""
    if not 1 <= steps <= timesteps:
        raise ValueError(f"DDIM steps must be in 1 .. {timesteps}, got {steps}")
    if steps == 1:
        return [timesteps - 1]
    return sorted({round(v) for v in torch.linspace(0, timesteps - 1, steps).tolist()}, reverse=True)


class HeadDiffusion(nn.Module):
    """Denoiser + schedule: training loss and samplers in the normalized, canonical window space."""

    stochastic = True
    betas: Tensor
    alphas_cumprod: Tensor
    sqrt_ac: Tensor
    sqrt_one_minus_ac: Tensor
    post_log_var: Tensor
    post_coef_x0: Tensor
    post_coef_xt: Tensor
    cond_mask: Tensor

    def __init__(self, config: DiffusionModelConfig) -> None:
        super().__init__()
        self.config = config
        self.denoiser = HeadConditionedDenoiser(config.denoiser)
        betas = beta_schedule(config.diffusion)
        alphas = 1.0 - betas
        ac = torch.cumprod(alphas, 0)
        ac_prev = torch.cat([torch.ones(1, dtype=torch.float64), ac[:-1]])
        post_var = betas * (1 - ac_prev) / (1 - ac)
        tables = {
            "betas": betas,
            "alphas_cumprod": ac,
            "sqrt_ac": ac.sqrt(),
            "sqrt_one_minus_ac": (1 - ac).sqrt(),
            "post_log_var": post_var.clamp(min=1e-20).log(),
            "post_coef_x0": betas * ac_prev.sqrt() / (1 - ac),
            "post_coef_xt": (1 - ac_prev) * alphas.sqrt() / (1 - ac),
        }
        for name, value in tables.items():
            self.register_buffer(name, value.float(), persistent=False)
        self.register_buffer("cond_mask", head_mask(), persistent=False)

    @property
    def timesteps(self) -> int:
        return self.config.diffusion.timesteps

    # --- pieces ------------------------------------------------------------------------------------
    def _at(self, table: Tensor, t: Int[Tensor, " B"]) -> Float[Tensor, "B 1 1"]:
        return table[t][:, None, None]

    def q_sample(
        self, x0: Float[Tensor, "B T D"], t: Int[Tensor, " B"], noise: Float[Tensor, "B T D"]
    ) -> Float[Tensor, "B T D"]:
        return self._at(self.sqrt_ac, t) * x0 + self._at(self.sqrt_one_minus_ac, t) * noise

    @property
    def official_condition(self) -> bool:
        """The release's 198-d condition (head dims of the pose vector); else a separate compact one."""
        return self.config.denoiser.cond_dims == POSE_DIMS

    def condition(self, cond: Float[Tensor, "B T C"], noise: Float[Tensor, "B T 198"] | None) -> Tensor:
        """Official: head dims from ``cond``, elsewhere noise (official) or zeros. Head-relative: ``cond``."""
        if not self.official_condition:
            return cond
        fill = (
            torch.zeros_like(cond) if noise is None or self.config.diffusion.cond_fill == "zeros" else noise
        )
        return cond * self.cond_mask + fill * (1.0 - self.cond_mask)

    def _denoise(
        self, x_t: Tensor, t: Tensor, cond: Tensor, valid: Tensor, prior: Tensor | None = None
    ) -> Tensor:
        """The network's raw output on x_t (scaled by ``input_scaling``)."""
        if self.config.diffusion.input_scaling == "signal":
            x_t = self._at(self.sqrt_ac, t).to(x_t.dtype) * x_t
        return (
            self.denoiser(x_t, t, cond, valid) if prior is None else self.denoiser(x_t, t, cond, valid, prior)
        )

    def head_only(self, cond: Float[Tensor, "B T C"], valid: Bool[Tensor, "B T"]) -> Float[Tensor, "B T 198"]:
        """The ``head_only`` prior's pass: x0 from the head alone (no noisy input, step T - 1, prior 0)."""
        B, T, _ = cond.shape
        zeros = cond.new_zeros(B, T, POSE_DIMS)
        t = torch.full((B,), self.timesteps - 1, dtype=torch.long, device=cond.device)
        return self.denoiser(zeros, t, cond, valid, zeros)

    def _x0(self, out: Tensor, x_t: Tensor, t: Tensor) -> Tensor:
        """The network's x0 estimate from its output (``parameterization``)."""
        if self.config.diffusion.parameterization == "x0":
            return out
        return self._at(self.sqrt_ac, t) * x_t - self._at(self.sqrt_one_minus_ac, t) * out

    # --- training ------------------------------------------------------------------------------------
    def loss_terms(
        self,
        x0: Float[Tensor, "B T 198"],
        valid: Bool[Tensor, "B T"],
        rng: StepRandom,
        cond: Float[Tensor, "B T C"] | None = None,
    ) -> Float[Tensor, "B T 198"]:
        T = x0.shape[1]
        t = rng.randint(self.timesteps).to(x0.device)
        noise = rng.randn(T, POSE_DIMS).to(x0.device)
        cond_noise = rng.randn(T, POSE_DIMS).to(x0.device)
        t = noisiest_steps(rng, t, self.timesteps, self.config.diffusion.high_noise_share)
        if self.official_condition:
            cond = x0
        elif cond is None:
            raise ValueError("a head-relative diffusion model trains on a separate condition (cond=None)")
        elif self.config.diffusion.cond_drop > 0:
            keep = (rng.randn(1)[:, 0] > _normal_quantile(self.config.diffusion.cond_drop)).to(x0.device)
            cond = cond * keep[:, None, None].to(cond.dtype)
        answer = self.head_only(cond, valid) if self.config.diffusion.prior == "head_only" else None
        prior = None if answer is None else answer.detach()
        x_t = self.q_sample(x0 if prior is None else x0 - prior, t, noise)  # head_only: the residual
        out = self._x0(self._denoise(x_t, t, self.condition(cond, cond_noise), valid, prior), x_t, t)
        if answer is None:
            return self._x0_loss(out, x0)
        return self._x0_loss(prior + out, x0) + self._x0_loss(answer, x0)

    def _x0_loss(
        self, pred: Float[Tensor, "B T 198"], x0: Float[Tensor, "B T 198"]
    ) -> Float[Tensor, "B T 198"]:
        d = self.config.diffusion
        diff = pred.float() - x0
        terms = diff.abs() if d.loss == "l1" else diff.square()
        return add_velocity_terms(terms, pred, x0, d.velocity_weight, d.loss)

    # --- sampling ------------------------------------------------------------------------------------
    @torch.no_grad()
    def predict(
        self,
        cond: Float[Tensor, "B T 198"],
        valid: Bool[Tensor, "B T"],
        prefix: Float[Tensor, "B K 198"] | None = None,
        generator: torch.Generator | None = None,
        sampler: SamplerConfig | None = None,
        trace: Callable[[int, Tensor], None] | None = None,
        guide: Callable[[int, Tensor], Tensor] | None = None,
    ) -> Float[Tensor, "B T 198"]:
        """One window per batch row from its condition. ``trace(t, x0_hat)``, when given, sees the network's
        x0 estimate at every step it takes (diffusion step ``t``, 999 down to 0): what notebook 50 draws.
        ``guide(t, x0_hat)``, when given, returns a corrected estimate that the step goes on from (the
        pipeline's contact guidance, :mod:`egoego_lib.pipeline.guidance`); it sees the whole x0 (with the
        head-only prior, prior + residual)."""
        s = sampler or self.config.sampler
        B, T, C = cond.shape
        D = POSE_DIMS
        assert C == self.config.denoiser.cond_dims and valid.shape == (B, T)
        K = 0 if prefix is None else prefix.shape[1]
        assert prefix is None or prefix.shape == (B, K, D)
        clip = s.clip_x0 and self.official_condition  # z-scored head-relative data is not bounded

        def randn() -> Tensor:
            return torch.randn((B, T, D), generator=generator).to(cond.device)

        def write_prefix(x: Tensor, t_next: int) -> Tensor:
            if prefix is None:
                return x
            x = x.clone()
            if t_next < 0 or s.prefix == "clean":
                x[:, :K] = prefix
            else:
                tt = torch.full((B,), t_next, dtype=torch.long, device=cond.device)
                x[:, :K] = self.q_sample(prefix, tt, randn()[:, :K])
            return x

        guided = s.guidance != 1.0
        if guided and (self.official_condition or self.config.diffusion.cond_drop <= 0):
            raise ValueError(
                "classifier-free guidance needs a head-relative model trained with cond_drop > 0"
            )
        prior = self.head_only(cond, valid) if self.config.diffusion.prior == "head_only" else None
        if guided and prior is not None:
            raise ValueError("classifier-free guidance is not defined for the head_only prior")
        # with the head-only prior the chain runs on the residual x0 - prior (prefix included)
        offset = torch.zeros_like(cond[..., :1]) if prior is None else prior
        if prefix is not None:
            prefix = prefix - offset[:, :K]

        def x0_hat(x: Tensor, t: int) -> Tensor:
            tt = torch.full((B,), t, dtype=torch.long, device=cond.device)
            out = self._x0(self._denoise(x, tt, self.condition(cond, randn()), valid, prior).float(), x, tt)
            if guided:
                free = self._x0(self._denoise(x, tt, torch.zeros_like(cond), valid).float(), x, tt)
                out = free + s.guidance * (out - free)
            out = out.clamp(-1.0, 1.0) if clip else out
            if guide is not None:
                out = guide(t, out + offset) - offset
            if trace is not None:
                trace(t, out + offset)
            return out

        temperature = s.temperature
        if temperature is None:
            temperature = 1.0 if self.official_condition else HEAD_RELATIVE_TEMPERATURE
        x = write_prefix(randn() * temperature, self.timesteps - 1)
        if s.method == "ddpm":
            for t in range(self.timesteps - 1, -1, -1):
                x0 = x0_hat(x, t)
                mean = self.post_coef_x0[t] * x0 + self.post_coef_xt[t] * x
                x = mean + (torch.exp(0.5 * self.post_log_var[t]) * randn() if t > 0 else 0.0)
                x = write_prefix(x, t - 1)
        else:
            steps = ddim_timesteps(self.timesteps, s.steps)
            for i, t in enumerate(steps):
                x0 = x0_hat(x, t)
                t_next = steps[i + 1] if i + 1 < len(steps) else -1
                if t_next < 0:
                    x = x0
                else:
                    a_t, a_n = self.alphas_cumprod[t], self.alphas_cumprod[t_next]
                    eps = (x - a_t.sqrt() * x0) / (1 - a_t).sqrt()
                    sigma = s.eta * ((1 - a_n) / (1 - a_t) * (1 - a_t / a_n)).sqrt()
                    x = a_n.sqrt() * x0 + (1 - a_n - sigma**2).clamp(min=0).sqrt() * eps
                    if s.eta > 0:
                        x = x + sigma * randn()
                x = write_prefix(x, t_next)
        return x + offset
