"""Stage 2 on real captures none of the models trains on: EgoEgo's diffusion model against AvatarPoser-head
and Kinpoly-Head, all trained alike (same data, augmentation, representation, loss options and steps) by the
one training loop, evaluated from the ground-truth head (the paper's Table 3 protocol).

    python bench/bench_stage2_accuracy.py [--samples 10] [--no-fail]

Data: ``../shared/mocap`` + ``../shared/mocap_plus`` imported into ``outputs/mocap_train`` (once) with CMU
subjects 05, 06 and 08 held out whole (49 clips, 4.5 min, in the DAZ, Reallusion CC and DeepMimic
dialects); training = data_tiny's train split + the corpus's train split minus its Reallusion CC folder
(weights trained on it may not be shipped). Training runs are cached under outputs/bench/stage2/.

Printed: per model its parameters, steps and training seconds; Table 3 on the first 120 frames of each
test clip and on whole clips (single sample = the mean over the draws of each draw's metrics; best of N =
the oracle pick against the ground truth), for the head-relative default and the release's
representation, and the diffusion model after one DDIM step (its answer from the head alone at the
noisiest step, which is what sets its MPJPE); Kinpoly-Head from the ground-truth first pose (its own
evaluation, the ``official`` protocol) and from its learned start (``gt_free``); the diffusion model
without its sampler's contact guidance, and every model with the guidance's correction applied once to its
finished body instead ("settled after": what the guidance would be without the denoising steps after it,
and what the same correction does for a baseline); MPJPE by corpus folder (skeleton dialect); the drift
check on a 60 s walk; and the targets:

- single sample, new default: MPJPE <= 0.9x the best baseline, FS <= 0.5x the best baseline,
  T_head <= 30 mm and O_head <= 0.05 from the GT head;
- no drift: on a 60 s walk the per-frame error of the last 10 s within 10 % of the first 10 s.

Exits 1 when a target is missed (``--no-fail`` to explore); skipped (exit 77) without ``../shared/mocap``. About 1 h on 2 CPU cores the first time.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch
import tyro

from egoego_lib.eval.metrics import evaluate_motion
from egoego_lib.eval.report import markdown_table
from egoego_lib.eval.stage2 import (
    BENCH_RUNS,
    CORPUS,
    CORPUS_SOURCES,
    TEST_SUBJECTS,
    Stage2EvalConfig,
    corpus_benchmark_config,
    ensure_corpus,
    evaluate_stage2,
)
from egoego_lib.eval.targets import Target, finish, skip_unless_present
from egoego_lib.models import SamplerConfig, build_model, num_parameters
from egoego_lib.motion import ImportOptions, import_file
from egoego_lib.paths import OUTPUTS
from egoego_lib.pipeline import Stage2Options, Stage2Predictor
from egoego_lib.pipeline.guidance import ContactGuidance
from egoego_lib.pipeline.stage2 import head_of
from egoego_lib.train import cached_run, load_run

METRICS = ("O_head", "T_head", "MPJPE", "PA-MPJPE", "Accel", "FS")
KINDS = ("diffusion", "avatarposer", "kinpoly_head")


def train_all(representation: str, steps: int) -> dict[str, Path]:
    runs = {}
    for kind in KINDS if representation != "official" else ("diffusion",):
        cfg = corpus_benchmark_config(kind, CORPUS, representation, steps)  # type: ignore[arg-type]
        t = time.perf_counter()
        runs[kind] = cached_run(cfg, BENCH_RUNS)
        print(f"{kind} [{representation}]: {runs[kind]} ({time.perf_counter() - t:.0f} s)", flush=True)
    return runs


def model_facts(run: Path) -> dict:
    r = load_run(run)
    hist = r.history
    return {
        "parameters": num_parameters(build_model(r.config.model)),
        "steps": r.step,
        "train_seconds": round(float(hist[-1]["seconds"]) if hist else float("nan"), 1),
        "batch": r.config.batch_size,
        "windows": None,
    }


def drift_check(run: Path, options: Stage2Options, seconds: float = 60.0) -> dict:
    """Per-frame MPJPE in the first and last 10 s of a 60 s walk (the DeepMimic walk looped)."""
    import pybullet_data

    src = Path(pybullet_data.getDataPath()) / "data" / "motions" / "humanoid3d_walk.txt"
    clip, _ = import_file(src, ImportOptions(loop_to_seconds=seconds))
    pred = Stage2Predictor(load_run(run), options)
    s = pred.predict(*head_of(clip), 1, seed=0)
    j, g = s.joints[0], clip.joints.astype(np.float64)
    err = np.linalg.norm((j - j[:, :1]) - (g - g[:, :1]), axis=-1).mean(-1) * 1000
    n = int(10 * clip.fps)
    return {
        "seconds": round(clip.seconds, 1),
        "MPJPE_first10s": float(err[:n].mean()),
        "MPJPE_last10s": float(err[-n:].mean()),
        "T_head_max_mm": float(np.linalg.norm(j[:, 15] - g[:, 15], axis=-1).max() * 1000),
        "whole": evaluate_motion(j, s.rotations[0], g, clip.rotations.astype(np.float64)),
    }


def head_error_over_time(
    runs: dict[str, Path], options: Stage2Options, clips: list
) -> dict[str, list[float]]:
    """Mean head position error (mm) per frame index over whole test clips, per run."""
    out = {}
    for name, run in runs.items():
        pred = Stage2Predictor(load_run(run), options)
        sums: dict[int, list[float]] = {}
        for k, c in enumerate(clips):
            s = pred.predict(*head_of(c), 1, seed=k)
            e = np.linalg.norm(s.joints[0, :, 15] - c.joints[:, 15], axis=-1) * 1000
            for t, v in enumerate(e):
                sums.setdefault(t, []).append(float(v))
        out[name] = [float(np.mean(sums[t])) for t in sorted(sums)]
    return out


def folder_means(per_clip: dict, methods: tuple[str, ...]) -> dict[str, dict[str, dict[str, float]]]:
    """Per method and corpus folder (the clip name before its first ``-``): mean MPJPE and FS, clips."""
    out: dict[str, dict[str, dict[str, float]]] = {}
    for m in methods:
        groups: dict[str, list[dict[str, float]]] = {}
        for clip, metrics in per_clip[m].items():
            groups.setdefault(clip.split("-", 1)[0], []).append(metrics)
        out[m] = {
            f: {
                "MPJPE": float(np.mean([r["MPJPE"] for r in rs])),
                "FS": float(np.mean([r["FS"] for r in rs])),
                "clips": len(rs),
            }
            for f, rs in sorted(groups.items())
        }
    return out


def rows(results: dict, keys: list[str], facts: dict) -> list[list]:
    out = []
    for k in keys:
        if k not in results:
            continue
        base = k.split(" ")[0]
        f = facts.get(base, {})
        out.append([k, *[results[k][m] for m in METRICS], f.get("parameters", ""), f.get("steps", "")])
    return out


def verdicts(res: dict, drift: dict, suffix: str = "") -> list[Target]:
    d = res["diffusion" + suffix]
    base = {k: res[k + suffix] for k in ("avatarposer", "kinpoly_head")}
    best_mpjpe = min(v["MPJPE"] for v in base.values())
    best_fs = min(v["FS"] for v in base.values())
    checks = [
        Target(
            d["MPJPE"] <= 0.9 * best_mpjpe,
            f"MPJPE{suffix} {d['MPJPE']:.1f} <= 0.9 x best baseline {best_mpjpe:.1f} = {0.9 * best_mpjpe:.1f}",
        ),
        Target(
            d["FS"] <= 0.5 * best_fs,
            f"FS{suffix} {d['FS']:.2f} <= 0.5 x best baseline {best_fs:.2f} = {0.5 * best_fs:.2f}",
        ),
        Target(d["T_head"] <= 30.0, f"T_head{suffix} {d['T_head']:.1f} mm <= 30 mm"),
        Target(d["O_head"] <= 0.05, f"O_head{suffix} {d['O_head']:.3f} <= 0.05"),
    ]
    if not suffix:
        a, b = drift["MPJPE_first10s"], drift["MPJPE_last10s"]
        checks.append(
            Target(b <= 1.1 * a, f"60 s walk: last 10 s MPJPE {b:.1f} within 10 % of the first 10 s {a:.1f}")
        )
    return checks


def main(
    samples: int = 10,
    steps: int = 50,
    temperature: float | None = None,
    contact_guidance: float = ContactGuidance().strength,
    train_steps: int | None = None,
    official: bool = True,
    no_fail: bool = False,
    json_out: Path = OUTPUTS / "bench" / "stage2_accuracy.json",
) -> None:
    """Args:
    samples: Draws per clip for the diffusion model (best of N picks among them; the paper: 200).
    steps: DDIM steps per window.
    temperature: Scale of the diffusion sampler's initial noise (default: the pipeline's, 0.3 for the
        head-relative model, 1 for the release's); rows with 0 (the deterministic DDIM mode) and 1 (a true
        sample of the model) are always added.
    contact_guidance: Strength of the diffusion sampler's contact guidance (0 = off); rows without it and
        with its correction applied after the fact to every model's body ("settled after") are always added.
    train_steps: Optimiser steps of every model (default: the benchmark's, all alike).
    official: Also train and evaluate the diffusion model in the release's representation.
    no_fail: Exit 0 even when a target is missed.
    json_out: Where the metrics JSON goes.
    """
    from egoego_lib.eval.stage2 import BENCH_STEPS

    torch.set_num_threads(max(1, torch.get_num_threads()))
    t0 = time.perf_counter()
    if not (CORPUS / "split.json").exists():
        skip_unless_present(CORPUS_SOURCES, "the real-capture corpus (held-out CMU subjects) is not here")
    corpus = ensure_corpus()
    n_steps = train_steps or BENCH_STEPS
    runs = train_all("head_relative", n_steps)
    official_runs = train_all("official", n_steps) if official else {}
    guide = ContactGuidance(strength=contact_guidance)
    opts = Stage2Options(
        sampler=SamplerConfig(method="ddim", steps=steps, temperature=temperature), contact_guidance=guide
    )
    cfg = Stage2EvalConfig(samples=samples, options=opts)
    results = evaluate_stage2(corpus, list(runs.values()), cfg, split="test")
    learned = evaluate_stage2(
        corpus, [runs["kinpoly_head"]], replace(cfg, kinpoly_start="learned"), split="test"
    )
    for k, v in learned.items():
        if not k.startswith("_"):
            results[k.replace("kinpoly_head", "kinpoly_head (learned start)")] = v
    if official_runs:
        off = evaluate_stage2(corpus, [official_runs["diffusion"]], cfg, split="test")
        results.update({k: v for k, v in off.items() if not k.startswith("_")})
    for t, n, ddim_steps, label in (
        (0.0, 1, steps, "diffusion (DDIM mode, T=0)"),
        (1.0, samples, steps, "diffusion (T=1)"),
        (0.0, 1, 1, "diffusion (one DDIM step)"),
    ):
        sampler = replace(opts.sampler, temperature=t, steps=ddim_steps)
        alt = replace(cfg, samples=n, options=replace(opts, sampler=sampler))
        for k, v in evaluate_stage2(corpus, [runs["diffusion"]], alt, split="test").items():
            if not k.startswith("_"):
                results[k.replace("diffusion", label)] = v
    variants = (
        # (label, runs, options): single-sample rows of the foot-contact post-processing and guidance
        ("no foot lock", list(runs.values()), replace(opts, foot_lock="off")),
        (
            "no contact guidance",
            [runs["diffusion"]],
            replace(opts, contact_guidance=replace(guide, strength=0)),
        ),
        # the guidance's correction applied once to the finished body of every model, no denoising after it
        ("settled after", list(runs.values()), replace(opts, contact_guidance=replace(guide, mode="after"))),
    )
    for label, variant_runs, variant in variants:
        n = samples if label == "no contact guidance" else 1
        alt = replace(cfg, samples=n, options=variant)
        for k, v in evaluate_stage2(corpus, variant_runs, alt, split="test").items():
            if not k.startswith("_") and "oracle" not in k:
                name, _, rest = k.partition(" [")
                results[f"{name} ({label})" + (f" [{rest}" if rest else "")] = v
    by_folder = folder_means(results["_per_clip"], ("diffusion", "avatarposer", "kinpoly_head"))
    facts = {k: model_facts(v) for k, v in runs.items()}
    drift = drift_check(runs["diffusion"], opts)
    drift_official = drift_check(official_runs["diffusion"], opts) if official_runs else None
    test_clips = [c for c in _test_clips(corpus)]
    over_time = head_error_over_time(
        {
            "head_relative": runs["diffusion"],
            **({"official": official_runs["diffusion"]} if official_runs else {}),
        },
        opts,
        test_clips,
    )
    results["_bench"] = {
        "models": facts,
        "official_models": {k: model_facts(v) for k, v in official_runs.items()},
        "drift_60s_walk": drift,
        "drift_60s_walk_official": drift_official,
        "head_error_over_time_mm": over_time,
        "test_subjects": list(TEST_SUBJECTS),
        "mpjpe_by_folder_first120": by_folder,
        "sampler": {
            "method": "ddim",
            "steps": steps,
            "temperature": temperature,
            "samples": samples,
            "contact_guidance": contact_guidance,
        },
        "seconds": round(time.perf_counter() - t0, 1),
    }
    json_out.parent.mkdir(parents=True, exist_ok=True)
    json_out.write_text(json.dumps(results, indent=1, allow_nan=False, default=float) + "\n")

    head = ["method", *METRICS, "parameters", "steps"]
    oracle = f"diffusion best-of-{samples} (oracle)"
    for title, suffix in (
        ("first 120 frames of each clip (the paper's protocol)", ""),
        ("whole clips", " [whole]"),
    ):
        keys = [
            "diffusion",
            oracle,
            "diffusion (DDIM mode, T=0)",
            "diffusion (T=1)",
            "diffusion (one DDIM step)",
            "avatarposer",
            "kinpoly_head",
            "kinpoly_head (learned start)",
            "diffusion (no foot lock)",
            "avatarposer (no foot lock)",
            "kinpoly_head (no foot lock)",
            "diffusion (no contact guidance)",
            "diffusion (settled after)",
            "avatarposer (settled after)",
            "kinpoly_head (settled after)",
            "diffusion (official repr.)",
            "diffusion (official repr.) best-of-{samples} (oracle)".replace("{samples}", str(samples)),
        ]
        print(f"\n## Table 3 on held-out CMU subjects {', '.join(TEST_SUBJECTS)}: {title}\n")
        print(markdown_table(head, rows(results, [k + suffix for k in keys], facts)))
    print("\n## MPJPE by corpus folder (first 120 frames, single sample, mm)\n")
    folders = sorted(next(iter(by_folder.values())))
    print(
        markdown_table(
            ["method", *(f"{f} ({by_folder['diffusion'][f]['clips']})" for f in folders)],
            [[m, *(round(v[f]["MPJPE"], 1) for f in folders)] for m, v in by_folder.items()],
        )
    )
    print(
        f"\nDDIM-{steps}, temperature {temperature}, N = {samples}; every model {n_steps} steps at batch "
        f"{facts['diffusion']['batch']}; parameters: "
        + ", ".join(f"{k} {v['parameters']:,}" for k, v in facts.items())
    )
    print(
        f"60 s walk (head-relative): MPJPE first 10 s {drift['MPJPE_first10s']:.1f} mm, last 10 s "
        f"{drift['MPJPE_last10s']:.1f} mm, max head error {drift['T_head_max_mm']:.2f} mm"
        + (
            f"; official representation: {drift_official['MPJPE_first10s']:.1f} -> {drift_official['MPJPE_last10s']:.1f} mm, "
            f"max head error {drift_official['T_head_max_mm']:.0f} mm"
            if drift_official
            else ""
        )
    )
    for suffix in ("", " [whole]"):
        settled = {k: results[f"{k} (settled after){suffix}"]["FS"] for k in ("avatarposer", "kinpoly_head")}
        best = min(settled.values())
        print(
            f"FS{suffix} against baselines given the same correction after the fact (not a target): diffusion "
            f"{results['diffusion' + suffix]['FS']:.2f} vs best settled baseline {best:.2f} "
            f"(ratio {results['diffusion' + suffix]['FS'] / best:.2f}); diffusion settled after instead of "
            f"guided: {results['diffusion (settled after)' + suffix]['FS']:.2f}"
        )
    checks = verdicts(results, drift) + verdicts(results, drift, " [whole]")
    print(f"\ntotal {time.perf_counter() - t0:.0f} s; metrics JSON: {json_out}")
    sys.exit(finish(checks, no_fail=no_fail))


def _test_clips(corpus: Path) -> list:
    from egoego_lib.motion import load_clips

    return load_clips(corpus, "test")


if __name__ == "__main__":
    tyro.cli(main)
