"""Stage 2 sampler speed and its accuracy cost: DDIM-k against the paper's ancestral DDPM-1000.

    python bench/bench_stage2_speed.py [--samples 8] [--no-fail]

1. Seconds per 120-frame window, one sample, for the tiny preset (the accuracy benchmark's trained run) and
   the paper preset (~11 M parameters; untrained weights, timing does not depend on them), DDIM-50 and
   DDPM-1000, on this machine's CPU threads.
2. Single-sample accuracy on the held-out mocap (first 120 frames) of DDPM-1000 and DDIM-{100, 50, 20, 10}
   with the accuracy benchmark's diffusion run (trained first if it is not cached).
3. Window stitching on whole clips: the release's (prefix of 10 clean frames written after every step),
   a noised prefix (RePaint-style), the default (the release + a 10-frame cross-fade) and independent
   windows; joint acceleration at the seams against elsewhere.
Targets (issue): DDIM-50 within 3 % of DDPM-1000's MPJPE and >= 15x faster; tiny DDIM-50 <= 2 s per window.
Exits 1 when a target is missed (``--no-fail`` to only report); skipped (exit 77) without ``../shared/mocap``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import torch
import tyro

from egoego_lib.eval.report import markdown_table
from egoego_lib.eval.stage2 import (
    BENCH_RUNS,
    CORPUS,
    CORPUS_SOURCES,
    corpus_benchmark_config,
    ensure_corpus,
    sampler_tradeoff,
    seam_report,
    window_seconds,
)
from egoego_lib.eval.targets import Target, finish, skip_unless_present
from egoego_lib.models import SamplerConfig, build_model, model_preset
from egoego_lib.motion import load_clips
from egoego_lib.paths import OUTPUTS
from egoego_lib.pipeline import Stage2Options, Stage2Predictor
from egoego_lib.train import LoadedRun, TrainConfig, cached_run, load_run
from egoego_lib.train.config import DataConfig

DDIM50, DDPM = SamplerConfig("ddim", 50), SamplerConfig("ddpm")


def paper_preset_run(normalizer_from: LoadedRun) -> LoadedRun:
    torch.manual_seed(0)
    cfg = TrainConfig(
        model=model_preset("diffusion", "paper", "head_relative"),
        data=DataConfig(representation="head_relative"),
    )
    model = build_model(cfg.model).eval()
    return LoadedRun(model, cfg, normalizer_from.normalizer, 0, Path("untrained"), {}, [])


def main(
    samples: int = 8, no_fail: bool = False, json_out: Path = OUTPUTS / "bench" / "stage2_speed.json"
) -> None:
    """Args:
    samples: Draws per clip for the accuracy comparison.
    no_fail: Exit 0 even when a target is missed.
    json_out: Where the numbers go.
    """
    if not (CORPUS / "split.json").exists():
        skip_unless_present(CORPUS_SOURCES, "the real-capture corpus (held-out CMU subjects) is not here")
    corpus = ensure_corpus()
    tiny = load_run(cached_run(corpus_benchmark_config("diffusion", corpus), BENCH_RUNS))
    paper = paper_preset_run(tiny)
    print(f"torch threads: {torch.get_num_threads()}")
    timing = {
        "tiny DDIM-50": window_seconds(tiny, DDIM50, repeats=5),
        "tiny DDPM-1000": window_seconds(tiny, DDPM, repeats=3),
        "paper DDIM-50": window_seconds(paper, DDIM50, repeats=3),
        "paper DDPM-1000": window_seconds(paper, DDPM, repeats=1),
    }
    print("\n## Seconds per 120-frame window, one sample\n")
    print(markdown_table(["preset / sampler", "seconds"], [[k, v] for k, v in timing.items()], ".3f"))

    clips = load_clips(corpus, "test")[::6]  # every 6th held-out clip: 9 clips of the three dialects
    samplers = [DDPM, *(SamplerConfig("ddim", k) for k in (100, 50, 20, 10))]
    rows = sampler_tradeoff(tiny, clips, samplers, samples=samples)
    print(
        f"\n## Accuracy vs sampler (tiny preset, held-out mocap, first 120 frames, mean of {samples} draws)\n"
    )
    cols = [
        "sampler",
        "evaluations",
        "seconds_per_window",
        "MPJPE",
        "MPJPE_oracle",
        "FS",
        "Accel",
        "T_head",
        "O_head",
    ]
    print(markdown_table(cols, [[r[c] for c in cols] for r in rows], ".3f"))

    by = {r["sampler"]: r for r in rows}
    rel = by["DDIM-50"]["MPJPE"] / by["DDPM-1000"]["MPJPE"] - 1
    speed = timing["tiny DDPM-1000"] / timing["tiny DDIM-50"]
    targets = [
        Target(  # DDIM-50 no more than 3 % worse than DDPM-1000
            rel <= 0.03,
            f"DDIM-50 MPJPE {by['DDIM-50']['MPJPE']:.1f} vs DDPM-1000 {by['DDPM-1000']['MPJPE']:.1f} mm "
            f"({100 * rel:+.1f} %; target: at most +3 %)",
        ),
        Target(speed >= 15, f"DDIM-50 is {speed:.1f}x faster than DDPM-1000 (tiny preset; target >= 15x)"),
        Target(
            timing["tiny DDIM-50"] <= 2,
            f"tiny DDIM-50: {timing['tiny DDIM-50']:.2f} s per window (target <= 2 s)",
        ),
    ]
    print(
        f"\ninfo  paper preset: DDIM-50 {timing['paper DDIM-50']:.2f} s, DDPM-1000 {timing['paper DDPM-1000']:.1f} s per window ({timing['paper DDPM-1000'] / timing['paper DDIM-50']:.1f}x)"
    )

    ddim_noised = SamplerConfig("ddim", 50, prefix="noised")
    stitch = {
        "release: prefix 10 (clean, after every step)": Stage2Options(sampler=DDIM50, blend=0),
        "release + noised prefix (RePaint-style)": Stage2Options(sampler=ddim_noised, blend=0),
        "default: prefix 10 + 10-frame cross-fade": Stage2Options(sampler=DDIM50, blend=10),
        "independent windows, 10-frame cross-fade": Stage2Options(sampler=DDIM50, overlap=0, blend=10),
        "independent windows, hard cut": Stage2Options(sampler=DDIM50, overlap=0, blend=0),
    }
    seams = {k: seam_report(Stage2Predictor(tiny, o), clips, samples=samples) for k, o in stitch.items()}
    print(f"\n## Window seams (whole held-out clips, DDIM-50, mean of {samples} draws; Accel in mm/frame²)\n")
    cols = ["Accel_at_seams", "Accel_gt_at_seams", "Accel_elsewhere", "MPJPE_whole", "clips"]
    print(markdown_table(["stitching", *cols], [[k, *[v[c] for c in cols]] for k, v in seams.items()], ".2f"))
    json_out.parent.mkdir(parents=True, exist_ok=True)
    doc = {"timing_s": timing, "tradeoff": rows, "seams": seams, "threads": torch.get_num_threads()}
    json_out.write_text(json.dumps(doc, indent=1) + "\n")
    sys.exit(finish(targets, no_fail=no_fail))


if __name__ == "__main__":
    tyro.cli(main)
