"""Stage 2, Table 3 on held-out real mocap: EgoEgo's diffusion model vs the AvatarPoser-head and Kinpoly-Head
baselines, each trained by the same loop on data_tiny's train split + the development mocap
(``../shared/mocap``) minus a named held-out part, and evaluated on that part from the ground-truth head.

    python bench/bench_stage2_accuracy.py [--samples 200] [--sampler ddim --steps 50]

Training runs are cached under outputs/bench/stage2/ (keyed by config and data), so a rerun only evaluates.
Prints Table 3 (first 120 frames, the paper's protocol; then whole clips), single-sample and best-of-N
(an oracle), with the paper's numbers beside, and whether the diffusion model beats both baselines on
MPJPE and FS. Takes ~20-30 min on 2 CPU cores the first time.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Literal

import tyro

from egoego_lib.eval.stage2 import (
    BENCH_RUNS,
    MOCAP_HELD_OUT,
    Stage2EvalConfig,
    ensure_dev_mocap,
    evaluate_stage2,
    mocap_benchmark_config,
    oracle_name,
    table3_markdown,
)
from egoego_lib.models import SamplerConfig
from egoego_lib.paths import OUTPUTS
from egoego_lib.pipeline import Stage2Options
from egoego_lib.train import cached_run


def verdict(results: dict, suffix: str = "") -> list[str]:
    """PASS/MISS lines: does the diffusion model (single sample; best-of-N oracle) beat both baselines?"""
    oracle = next(k for k in results if k.startswith("diffusion best-of") and k.endswith("(oracle)" + suffix))
    lines = []
    for label, key in (("single sample", "diffusion" + suffix), ("best-of-N oracle", oracle)):
        for m in ("MPJPE", "FS"):
            d = results[key][m]
            ap, kp = results["avatarposer" + suffix][m], results["kinpoly_head" + suffix][m]
            ok = d < ap and d < kp
            lines.append(
                f"{'PASS' if ok else 'MISS'}  diffusion {label} {m} {d:.1f} vs avatarposer {ap:.1f}, kinpoly_head {kp:.1f}"
            )
    return lines


def main(
    samples: int = 200,
    sampler: Literal["ddpm", "ddim"] = "ddim",
    steps: int = 50,
    json_out: Path = OUTPUTS / "bench" / "stage2_accuracy.json",
) -> None:
    """Args:
    samples: Draws per clip for the diffusion model (the paper's oracle uses 200).
    sampler: ddpm (1000 steps, the paper) or ddim.
    steps: DDIM steps.
    json_out: Where the metrics JSON goes.
    """
    t0 = time.perf_counter()
    mocap = ensure_dev_mocap()
    runs = []
    for kind in ("diffusion", "avatarposer", "kinpoly_head"):
        cfg = mocap_benchmark_config(kind, mocap)
        t = time.perf_counter()
        runs.append(cached_run(cfg, BENCH_RUNS))
        print(f"{kind}: run {runs[-1]} ({time.perf_counter() - t:.0f} s)", flush=True)
    cfg = Stage2EvalConfig(samples=samples, options=Stage2Options(sampler=SamplerConfig(sampler, steps)))
    results = evaluate_stage2(mocap, runs, cfg, clips=MOCAP_HELD_OUT)
    json_out.parent.mkdir(parents=True, exist_ok=True)
    json_out.write_text(json.dumps(results, indent=1) + "\n")
    print(
        f"\nheld out: {', '.join(MOCAP_HELD_OUT)}; sampler {sampler}{'' if sampler == 'ddpm' else f'-{steps}'}; N = {samples}"
    )
    print(f"training data: data_tiny:train + {mocap} minus the held-out clips\n")
    print("## Table 3, first 120 frames per clip (the paper's protocol)\n")
    print(table3_markdown(results))
    print("\n" + "\n".join(verdict(results)))
    print(
        f"\n## Whole clips (windows of 120: prefix {cfg.options.overlap} + cross-fade {cfg.options.blend})\n"
    )
    print(table3_markdown(results, whole=True))
    print("\n" + "\n".join(verdict(results, " [whole]")))
    print(
        f"\nAPD (diversity, mm): {results['diffusion'].get('APD', float('nan')):.1f}; oracle key: {oracle_name('diffusion', samples)}"
    )
    print(f"total {time.perf_counter() - t0:.0f} s; metrics JSON: {json_out}")


if __name__ == "__main__":
    tyro.cli(main)
