"""GPU readiness: the paper-size stage-2 model on the accelerator a session has, in a few minutes.

    python bench/bench_gpu.py                 # on a CUDA GPU (skipped, exit 77, without one)
    python bench/bench_gpu.py --device cpu --preset tiny --steps 3 --no-ddpm   # a smoke run of this script

Measures, for the diffusion model of the chosen preset (``paper``: the release's ~11 M-parameter denoiser)
in the default head-relative representation and in the release's (``official``):

1. optimiser steps per second at batch 64 (forward, loss, backward, Adam), in fp32 and with bf16
   autocast, after a warm-up; the projected time to the paper's 800k steps at that rate;
2. seconds per 120-frame window, one sample: DDIM-50 and the paper's DDPM-1000;
3. that a seed gives the same sample on this device as on the CPU (random draws are made on the CPU;
   the largest difference in joint positions, mm).

Targets (exit 1 when missed, ``--no-fail`` to only report): the same sample as the CPU within 1 mm, and
DDIM-50 at least 5x faster than DDPM-1000.

The weights are untrained: speed does not depend on them. The figures and the device's name go to
``outputs/bench/gpu.json`` and are printed as Markdown (the README's artifact map quotes them).
"""

from __future__ import annotations

import json
import platform
import sys
import time
from pathlib import Path
from typing import Literal

import numpy as np
import torch
import tyro

from egoego_lib.body import MinMaxNormalizer
from egoego_lib.body.head_relative import COND_DIMS, ZScoreNormalizer
from egoego_lib.conventions import POS_DIMS, POSE_DIMS, WINDOW
from egoego_lib.eval.report import markdown_table
from egoego_lib.eval.targets import SKIPPED, Target, finish
from egoego_lib.models import HeadDiffusion, SamplerConfig, build_model, model_preset
from egoego_lib.models.common import StepRandom
from egoego_lib.paths import OUTPUTS
from egoego_lib.pipeline import Stage2Options, Stage2Predictor
from egoego_lib.train import LoadedRun, TrainConfig
from egoego_lib.train.config import DataConfig

PAPER_STEPS = 800_000
"""The paper's stage-2 training length (optimiser steps)."""

Representation = Literal["head_relative", "official"]


def untrained_run(
    preset: Literal["paper", "tiny"], representation: Representation, seed: int = 0
) -> LoadedRun:
    """A diffusion run of ``preset`` with untrained weights and an identity-like normalizer."""
    torch.manual_seed(seed)
    cfg = TrainConfig(
        model=model_preset("diffusion", preset, representation),
        data=DataConfig(representation=representation),
    )
    model = build_model(cfg.model).eval()
    if representation == "official":
        normalizer = MinMaxNormalizer(np.full(POS_DIMS, -2.0), np.full(POS_DIMS, 2.0))
    else:
        normalizer = ZScoreNormalizer(
            np.zeros(POSE_DIMS), np.full(POSE_DIMS, 0.3), np.zeros(COND_DIMS), np.ones(COND_DIMS)
        )
    return LoadedRun(model, cfg, normalizer, 0, Path("untrained"), {}, [])


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def train_steps_per_second(
    run: LoadedRun, device: torch.device, batch: int, steps: int, bf16: bool, warmup: int = 3
) -> float:
    """Optimiser steps per second of ``run``'s model at ``batch`` windows of 120 frames."""
    model = run.model
    assert isinstance(model, HeadDiffusion)
    model.train().to(device)
    opt = torch.optim.Adam(model.parameters(), lr=1e-4)
    cond_dims = model.config.denoiser.cond_dims
    gen = torch.Generator().manual_seed(0)
    x0 = torch.randn((batch, WINDOW, POSE_DIMS), generator=gen).to(device)
    cond = torch.randn((batch, WINDOW, cond_dims), generator=gen).to(device)
    valid = torch.ones((batch, WINDOW), dtype=torch.bool, device=device)

    def step(k: int) -> None:
        with torch.autocast(device.type, dtype=torch.bfloat16, enabled=bf16):
            terms = model.loss_terms(
                x0, valid, StepRandom(0, k, batch), None if model.official_condition else cond
            )
        loss = terms.float().mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()

    for k in range(warmup):
        step(k)
    _sync(device)
    t0 = time.perf_counter()
    for k in range(steps):
        step(warmup + k)
    _sync(device)
    model.eval()
    return steps / (time.perf_counter() - t0)


def _head_track(T: int = WINDOW) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(T) / 30.0
    p = np.stack([0.5 * t, np.zeros(T), np.full(T, 1.5)], -1)
    R = np.broadcast_to(np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]]), (T, 3, 3)).copy()
    return p, R


def window_seconds_on(run: LoadedRun, sampler: SamplerConfig, device: str, repeats: int) -> float:
    """Best-of-``repeats`` wall time of one 120-frame window, one sample, decode included."""
    predictor = Stage2Predictor(run, Stage2Options(sampler=sampler, device=device))  # type: ignore[arg-type]
    p, R = _head_track()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        predictor.predict(p, R, 1, seed=0)
        _sync(predictor.device)
        times.append(time.perf_counter() - t0)
    run.model.to("cpu")
    return float(min(times))


def cpu_agreement_mm(run: LoadedRun, device: str) -> float:
    """Largest joint-position difference (mm) between the same seed's DDIM-20 sample here and on the CPU."""
    p, R = _head_track()
    sampler = SamplerConfig("ddim", 20)
    here = Stage2Predictor(run, Stage2Options(sampler=sampler, device=device)).predict(p, R, 1, seed=3)  # type: ignore[arg-type]
    cpu = Stage2Predictor(run, Stage2Options(sampler=sampler, device="cpu")).predict(p, R, 1, seed=3)
    return float(np.abs(here.joints - cpu.joints).max() * 1000.0)


def device_name(device: torch.device) -> str:
    if device.type == "cuda":
        return torch.cuda.get_device_name(device)
    return f"CPU ({platform.processor() or platform.machine()}, {torch.get_num_threads()} threads)"


def main(
    device: Literal["cuda", "cpu"] = "cuda",
    preset: Literal["paper", "tiny"] = "paper",
    batch: int = 64,
    steps: int = 30,
    ddpm: bool = True,
    repeats: int = 3,
    no_fail: bool = False,
    json_out: Path = OUTPUTS / "bench" / "gpu.json",
) -> int:
    """Args:
    device: cuda (the point of this script) or cpu (to check the script itself).
    preset: paper (the release's sizes) or tiny.
    batch: Windows per optimiser step (the release: 32 with 2 accumulation steps, effectively 64).
    steps: Timed optimiser steps per configuration (after 3 warm-up steps).
    ddpm: Also time DDPM-1000 (1000 denoiser calls; slow on a CPU).
    repeats: Timed repeats per sampler (the best is kept).
    no_fail: Exit 0 even when a target is missed.
    json_out: Where the figures go.
    """
    if device == "cuda" and not torch.cuda.is_available():
        print("bench_gpu: no CUDA GPU here; skipped (run it where one is lent, or --device cpu to test it)")
        return SKIPPED
    dev = torch.device(device)
    name = device_name(dev)
    print(f"device: {name}; torch {torch.__version__}; preset {preset}; batch {batch}")
    figures: dict = {"device": name, "torch": torch.__version__, "preset": preset, "batch": batch, "rows": []}
    for representation in ("head_relative", "official"):
        run = untrained_run(preset, representation)
        row: dict = {
            "representation": representation,
            "parameters": sum(p.numel() for p in run.model.parameters()),
        }
        for bf16 in (False, True):
            sps = train_steps_per_second(run, dev, batch, steps, bf16)
            key = "bf16" if bf16 else "fp32"
            row[f"steps_per_s_{key}"] = sps
            row[f"hours_to_800k_{key}"] = PAPER_STEPS / sps / 3600
        run.model.to("cpu")
        row["ddim50_s_per_window"] = window_seconds_on(run, SamplerConfig("ddim", 50), device, repeats)
        if ddpm:
            row["ddpm1000_s_per_window"] = window_seconds_on(
                run, SamplerConfig("ddpm"), device, max(1, repeats - 2)
            )
        row["cpu_agreement_mm"] = cpu_agreement_mm(run, device)
        figures["rows"].append(row)
        print(f"{representation}: done", flush=True)
    cols = [
        "representation",
        "parameters",
        "steps_per_s_fp32",
        "steps_per_s_bf16",
        "hours_to_800k_fp32",
        "hours_to_800k_bf16",
        "ddim50_s_per_window",
        *(["ddpm1000_s_per_window"] if ddpm else []),
        "cpu_agreement_mm",
    ]
    print(f"\n## Stage 2 on {name} (untrained {preset} preset, batch {batch})\n")
    print(markdown_table(cols, [[r[c] for c in cols] for r in figures["rows"]], ".3g"))
    json_out.parent.mkdir(parents=True, exist_ok=True)
    json_out.write_text(json.dumps(figures, indent=1) + "\n")
    print(f"\nwritten {json_out}")
    targets = [
        Target(
            r["cpu_agreement_mm"] <= 1.0,
            f"{r['representation']}: a seed gives the CPU's sample here "
            f"({r['cpu_agreement_mm']:.3g} mm <= 1 mm)",
        )
        for r in figures["rows"]
    ]
    if ddpm:
        targets += [
            Target(
                r["ddpm1000_s_per_window"] / r["ddim50_s_per_window"] >= 5,
                f"{r['representation']}: DDIM-50 >= 5x faster than DDPM-1000 "
                f"({r['ddpm1000_s_per_window'] / r['ddim50_s_per_window']:.1f}x)",
            )
            for r in figures["rows"]
        ]
    return finish(targets, no_fail=no_fail)


if __name__ == "__main__":
    sys.exit(tyro.cli(main))
