"""Stage-2 evaluation protocol (official eval_stage2.py; ``reference/EGOEGO_OFFICIAL.md`` section 8): the
ground-truth head of every clip -> body samples -> the EgoEgo metrics per sequence, then averaged over
sequences.

Protocols
    ``first120``: only the first 120 frames of each clip (official ``max_steps = 120``; paper-comparable).
    ``whole``: the whole clip through the sliding-window sampler (windows of 120 frames, each starting
    from the previous one's last 10 frames, then a 10-frame cross-fade; ``Stage2Options``).

Numbers per method
    ``<method>``: single-sample numbers, the mean over the N draws of each draw's metrics (the expected
    metric of one sample; the release draws one). ``<method> best-of-N (oracle)``: per clip the draw with
    the lowest MPJPE **against the ground truth** (the paper's Table 3 uses N = 200): an oracle, not a
    method. Deterministic baselines draw once. ``APD`` (mm) = diversity of the N draws.

Metrics JSON (DESIGN.md): ``{"<method>": {"O_head", "T_head", "MPJPE", "Accel", "FS", ...}, "_meta": {...},
"_per_clip": {...}}``; whole-clip entries carry the suffix `` [whole]``.
"""

from __future__ import annotations

import json as jsonlib
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Literal

import numpy as np
import tyro

from egoego_lib.atomic import dumps_strict
from egoego_lib.conventions import HEAD
from egoego_lib.eval.fingerprint import fingerprint
from egoego_lib.eval.metrics import PAPER_METRICS, apd, evaluate_motion
from egoego_lib.eval.paper_numbers import PAPER
from egoego_lib.eval.report import markdown_table
from egoego_lib.models import ModelKind, SamplerConfig, model_preset
from egoego_lib.motion.clip import MotionClip
from egoego_lib.motion.importer import ImportOptions, import_sources
from egoego_lib.motion.registry import clip_paths
from egoego_lib.paths import OUTPUTS, REPO_ROOT, resolve
from egoego_lib.pipeline.guidance import ContactGuidance
from egoego_lib.pipeline.stage2 import Stage2Options, Stage2Predictor, head_of, window_starts
from egoego_lib.progress import tqdm
from egoego_lib.train.checkpoint import LoadedRun, load_run
from egoego_lib.train.config import STAGE2_VELOCITY_WEIGHT, TrainConfig, default_config
from egoego_lib.train.provenance import git_state

EvalProtocol = Literal["first120", "whole"]
PAPER_NAMES = {"diffusion": "EgoEgo", "avatarposer": "AvatarPoser", "kinpoly_head": "Kinpoly-Head"}
"""Our method keys -> the names in the paper's tables."""
MIN_FRAMES = 4
"""evaluate_motion needs 4 frames (Jitter); shorter clips are skipped and listed in _meta."""


# --- the held-out benchmark on the real-capture corpus ----------------------------------------------------
SHARED = REPO_ROOT.parent / "shared"
CORPUS_SOURCES: tuple[Path, ...] = (SHARED / "mocap", SHARED / "mocap_plus")
"""The development corpus (read-only, never copied into the repository): ../shared/mocap (CMU 131, 60,
DeepMimic) and ../shared/mocap_plus (139 CMU takes of 16 subjects in four dialects)."""
CORPUS = OUTPUTS / "mocap_train"
"""The corpus as native clips (git-ignored): ``egoego import ../shared/mocap ../shared/mocap_plus --out
outputs/mocap_train --test-subjects 05 06 08``."""
TEST_SUBJECTS: tuple[str, ...] = ("05", "06", "08")
"""CMU subjects held out of every stage-2 model's training, whole: 05 (walk, modern dance / ballet), 06
(walk, basketball dribbling with turns), 08 (walks at several speeds, strides): 49 clips, 4.5 minutes,
in all three skeleton dialects that carry them (DAZ, Reallusion CC, DeepMimic)."""
NOT_SHIPPABLE_FOLDERS: tuple[str, ...] = ("cmu_iclone_cc",)
"""Corpus folders whose README forbids committing weights trained on them: no benchmark model trains on
them (the benchmark's diffusion model is the shipped default), but their held-out subjects are test clips."""
BENCH_STEPS = 6000
"""Optimiser steps of every benchmark model (all alike)."""
BENCH_BATCH = 16
BENCH_RUNS = OUTPUTS / "bench" / "stage2"
"""Cache of the benchmark's training runs (keyed by config and data)."""


def ensure_corpus(out: Path = CORPUS, sources: Sequence[Path] = CORPUS_SOURCES) -> Path:
    """The corpus as native clips with its subject split, imported once into outputs/."""
    if not (out / "split.json").exists():
        missing = [str(s) for s in sources if not s.exists()]
        if missing:
            raise FileNotFoundError(f"{missing}: the real-capture corpus is not here; the benchmark needs it")
        import_sources(list(sources), out, ImportOptions(), progress=False, test_subjects=TEST_SUBJECTS)
    return out


def corpus_train_exclude(corpus: Path) -> tuple[str, ...]:
    """Training-split clips of the folders weights may not be trained on (:data:`NOT_SHIPPABLE_FOLDERS`)."""
    split = jsonlib.loads((corpus / "split.json").read_text())
    return tuple(sorted(n for n in split["train"] if n.split("-", 1)[0] in NOT_SHIPPABLE_FOLDERS))


def corpus_benchmark_config(
    kind: ModelKind,
    corpus: str | Path = CORPUS,
    representation: Literal["official", "head_relative"] = "head_relative",
    steps: int = BENCH_STEPS,
    velocity_weight: float | None = None,
) -> TrainConfig:
    """A benchmark model: the tiny architecture and optimiser of the profile, trained longer on data_tiny's
    train split + the corpus's train split (minus the unshippable folders), windows every 30 frames, with
    the profiles' augmentation (mirror, speeds 0.8 and 1.25, yaw). Every stage-2 model alike. Windows every
    10 frames instead (3x the windows, same steps) were measured and not kept: held-out MPJPE, first 120
    frames, diffusion 133.6 mm against 133.9, AvatarPoser-head 129.4 against 121.9."""
    base = default_config(kind, "tiny")
    data = replace(
        base.data,
        sources=("data_tiny:train", f"{corpus}:train"),
        exclude=corpus_train_exclude(Path(corpus)),
        representation=representation,
    )
    if velocity_weight is None:  # the release's loss with the release's representation
        velocity_weight = 0.0 if representation == "official" else STAGE2_VELOCITY_WEIGHT
    v = velocity_weight
    return replace(
        base,
        model=model_preset(kind, "tiny", representation, v),
        data=data,
        steps=steps,
        batch_size=BENCH_BATCH,
        checkpoint_every=500,
        profile="custom",
    )


@dataclass(frozen=True)
class Stage2EvalConfig:
    """What an evaluation runs."""

    samples: int = 1
    """Draws per clip for stochastic models (best-of-N uses all of them)."""
    protocols: tuple[EvalProtocol, ...] = ("first120", "whole")
    """Which protocols to run (see module docstring)."""
    first_frames: int = 120
    """Frames of the ``first120`` protocol (official max_steps 120)."""
    options: Stage2Options = field(default_factory=Stage2Options)
    """Sampler, windows and joint decoding of the stage-2 pipeline (default DDIM-50)."""
    seed: int = 0
    """Seed of the draws (clip k uses seed + k)."""
    kinpoly_start: Literal["gt", "learned"] = "gt"
    """Where Kinpoly-Head's rollout starts: the ground-truth first pose (Kinpoly's own evaluation; the
    ``official`` protocol) or its learned initial pose (``gt_free``)."""


def method_name(run: LoadedRun, taken: set[str]) -> str:
    """The run's model kind, marked `` (official repr.)`` for a run in the release's representation."""
    name = run.config.kind
    if getattr(run.config.data, "representation", "official") == "official":
        name += " (official repr.)"
    if name in taken:
        name = f"{name} ({run.path.parent.name})"
    return name


def oracle_name(method: str, n: int) -> str:
    return f"{method} best-of-{n} (oracle)"


def _mean(rows: Sequence[dict[str, float]]) -> dict[str, float]:
    return {k: float(np.mean([r[k] for r in rows])) for k in rows[0]}


def evaluate_predictor(
    predictor: Stage2Predictor,
    clips: Sequence[MotionClip],
    config: Stage2EvalConfig,
    protocol: EvalProtocol,
    progress: bool = True,
) -> tuple[dict[str, float], dict[str, float] | None, dict[str, dict[str, float]]]:
    """(single-sample means, best-of-N oracle means or None, per-clip single-sample metrics)."""
    n = config.samples if predictor.stochastic else 1
    single, best, per_clip = [], [], {}
    bar = tqdm(clips, desc=f"{predictor.method} [{protocol}]", leave=False, disable=not progress)
    for k, clip in enumerate(bar):
        gt = clip.slice(0, min(clip.num_frames, config.first_frames)) if protocol == "first120" else clip
        p, R = head_of(gt)
        first = None
        if predictor.method == "kinpoly_head" and config.kinpoly_start == "gt":
            first = (gt.joints[0].astype(np.float64), gt.rotations[0].astype(np.float64))
        s = predictor.predict(p, R, n, seed=config.seed + k, first_pose=first)
        rows = [evaluate_motion(s.joints[i], s.rotations[i], gt.joints, gt.rotations) for i in range(n)]
        mean = _mean(rows)
        if n >= 2:
            mean["APD"] = apd(s.joints)
        single.append(mean)
        best.append(min(rows, key=lambda r: r["MPJPE"]))
        per_clip[clip.name] = mean
    return _mean(single), (_mean(best) if n >= 2 else None), per_clip


def evaluate_stage2(
    motions: str | Path,
    runs: Sequence[str | Path | LoadedRun],
    config: Stage2EvalConfig = Stage2EvalConfig(),
    split: Literal["train", "test", "all"] = "all",
    clips: Sequence[str] | None = None,
    progress: bool = True,
) -> dict:
    """Evaluate each run on the clips of ``motions`` (a folder of native npz); returns the metrics JSON."""
    paths = clip_paths(motions, split)
    if clips is not None:
        chosen = set(clips)
        unknown = sorted(chosen - {p.stem for p in paths})
        if unknown:
            raise ValueError(f"{motions}: no clips named {unknown}")
        paths = [p for p in paths if p.stem in chosen]
    all_clips = [MotionClip.load(p) for p in paths]
    usable = [c for c in all_clips if c.num_frames >= MIN_FRAMES]
    skipped = [c.name for c in all_clips if c.num_frames < MIN_FRAMES]
    if not usable:
        raise ValueError(f"{motions}: no clip has the {MIN_FRAMES} frames the metrics need")
    out: dict = {}
    per_clip: dict = {}
    run_meta = {}
    taken: set[str] = set()
    t0 = time.perf_counter()
    for r in tqdm(runs, desc="runs", disable=not progress):
        loaded = r if isinstance(r, LoadedRun) else load_run(r)
        name = method_name(loaded, taken)
        taken.add(name)
        predictor = Stage2Predictor(loaded, config.options)
        run_meta[name] = {
            "run": str(loaded.path),
            "step": loaded.step,
            "config": loaded.config.fingerprint(),
            "profile": loaded.config.profile,
            "training_data": list(loaded.config.data.sources),
            "held_out": list(loaded.config.data.exclude),
        }
        for protocol in config.protocols:
            suffix = "" if protocol == "first120" else " [whole]"
            single, best, pc = evaluate_predictor(predictor, usable, config, protocol, progress)
            out[name + suffix] = single
            if best is not None:
                out[oracle_name(name, config.samples) + suffix] = best
            per_clip[name + suffix] = pc
    profiles = sorted({m["profile"] for m in run_meta.values()})
    out["_meta"] = {
        "profile": profiles[0] if len(profiles) == 1 else profiles,
        "data": str(motions),
        "split": split,
        "clips": [c.name for c in usable],
        "skipped_short_clips": skipped,
        **git_state(),
        "seed": config.seed,
        "samples": config.samples,
        "sampler": {
            "method": config.options.sampler.method,
            "steps": config.options.sampler.steps if config.options.sampler.method == "ddim" else "all",
            "eta": config.options.sampler.eta,
        },
        "protocol": {
            "first120": f"GT head -> body on the first {config.first_frames} frames of each clip (paper Table 3)",
            "whole": (
                f"whole clips, sliding windows of {config.options.window} frames, prefix {config.options.overlap}"
                f" + cross-fade {config.options.blend} frames"
            ),
            "run": list(config.protocols),
            "single_sample": "mean over the N draws of each draw's metrics, then mean over clips",
            "kinpoly_start": config.kinpoly_start,
            "oracle": "per clip the draw with the lowest MPJPE against the ground truth (paper: best of 200)",
        },
        "runs": run_meta,
        "seconds": round(time.perf_counter() - t0, 2),
        "fingerprint": fingerprint(
            config,
            [m["run"] for m in run_meta.values()],
            {
                "kind": "clips",
                "path": str(resolve(motions)),
                "split": split,
                "clips": None if clips is None else sorted(clips),
            },
        ),
    }
    out["_per_clip"] = per_clip
    return out


def table3_rows(results: dict, whole: bool = False) -> list[list]:
    """Rows ``[label, O_head, T_head, MPJPE, Accel, FS]``: each measured entry (single sample, oracle) of a
    method, then the paper's row of that method (the paper's EgoEgo row is a best-of-200 oracle)."""
    groups: dict[str, list[str]] = {}
    for key in results:
        if key.startswith("_") or key.endswith(" [whole]") != whole:
            continue
        groups.setdefault(key.split(" ")[0], []).append(key)
    rows = []
    for base, keys in groups.items():
        rows += [[f"{k} (measured)", *[results[k][m] for m in PAPER_METRICS]] for k in keys]
        name = PAPER_NAMES.get(base)
        if name in PAPER["table3"]:
            label = f"{name} (paper{', best of 200, oracle' if base == 'diffusion' else ''})"
            rows.append([label, *[PAPER["table3"][name][m] for m in PAPER_METRICS]])
    return rows


def table3_markdown(results: dict, whole: bool = False) -> str:
    """Table 3 as measured beside the paper's numbers (Markdown)."""
    return markdown_table(["method", *PAPER_METRICS], table3_rows(results, whole))


def evaluate_stage2_command(
    motions: Path,
    run: list[str],
    json: Path,
    samples: int = 1,
    split: Literal["train", "test", "all"] = "all",
    clips: list[str] | None = None,
    protocol: list[Literal["first120", "whole"]] | None = None,
    sampler: Literal["ddpm", "ddim"] = "ddim",
    steps: int = 50,
    contact_guidance: float = ContactGuidance().strength,
    seed: int = 0,
    progress: bool = True,
) -> int:
    """Evaluate stage-2 runs from the ground-truth head of every clip in MOTIONS (native npz): all metrics,
    single-sample and best-of-N (oracle), written as the metrics JSON; prints Table 3 beside the paper.

    Args:
        motions: Folder of native clips to evaluate on.
        run: One or more runs: folders (or checkpoint files) from `egoego train`, "default" (the shipped
            diffusion weights) or "tiny" (the tiny-profile diffusion run).
        json: Output metrics JSON.
        samples: Draws per clip for the diffusion model (best-of-N uses them; the paper: 200).
        split: Use this split of MOTIONS/split.json (default: every clip).
        clips: Evaluate only these clip names.
        protocol: first120 (paper Table 3) and/or whole (sliding windows); default both.
        sampler: ddpm (all 1000 steps, the paper) or ddim.
        steps: DDIM steps.
        contact_guidance: Strength of contact guidance (0 = off; at most 0.5): the diffusion sampler keeps
            resting feet still while it denoises (head-relative models; not in the release).
        seed: Seed of the draws.
        progress: Show progress bars.
    """
    cfg = Stage2EvalConfig(
        samples=samples,
        protocols=tuple(protocol) if protocol else ("first120", "whole"),
        options=Stage2Options(
            sampler=SamplerConfig(method=sampler, steps=steps),
            contact_guidance=ContactGuidance(strength=contact_guidance),
        ),
        seed=seed,
    )
    from egoego_lib.pipeline.registry import resolve_run

    runs = [resolve_run(r, "diffusion", progress)[0] for r in run]
    results = evaluate_stage2(motions, runs, cfg, split, clips, progress)
    json.parent.mkdir(parents=True, exist_ok=True)
    json.write_text(dumps_strict(results, indent=1) + "\n")
    print(table3_markdown(results))
    return 0


if __name__ == "__main__":
    raise SystemExit(tyro.cli(evaluate_stage2_command))


# --- sampler speed / accuracy ---------------------------------------------------------------------------
def head_error_over_time(
    run: LoadedRun,
    clip: MotionClip,
    options: Stage2Options | None = None,
    samples: int = 1,
    seed: int = 0,
) -> np.ndarray:
    """Per-frame distance (mm) between the predicted head joint and the ground-truth head it was given,
    over the whole clip (sliding windows), averaged over ``samples`` draws: shape ``(T,)``."""
    p, R = head_of(clip)
    body = Stage2Predictor(run, options or Stage2Options()).predict(p, R, samples, seed=seed)
    err = np.linalg.norm(body.joints[:, :, HEAD] - p[None], axis=-1).mean(0) * 1000.0
    assert err.shape == (clip.num_frames,)
    return err


def sampler_label(sampler: SamplerConfig, timesteps: int = 1000) -> str:
    return f"DDPM-{timesteps}" if sampler.method == "ddpm" else f"DDIM-{sampler.steps}"


def window_seconds(run: LoadedRun, sampler: SamplerConfig, repeats: int = 3, window: int = 120) -> float:
    """Wall time to turn one ``window``-frame head track into one body sample (decode included): the best of
    ``repeats`` runs, as ``timeit`` reports, since other load on the machine only ever adds time."""
    predictor = Stage2Predictor(run, Stage2Options(sampler=sampler))
    t = np.arange(window) / 30.0
    p = np.stack([0.5 * t, np.zeros(window), np.full(window, 1.5)], -1)
    R = np.broadcast_to(np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]]), (window, 3, 3))
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        predictor.predict(p, R, 1)
        times.append(time.perf_counter() - t0)
    return float(np.min(times))


def sampler_tradeoff(
    run: LoadedRun,
    clips: Sequence[MotionClip],
    samplers: Sequence[SamplerConfig],
    samples: int = 4,
    seed: int = 0,
    repeats: int = 3,
) -> list[dict]:
    """Per sampler: single-sample metrics on the first 120 frames of ``clips`` (mean over ``samples`` draws)
    and the seconds per 120-frame window (one sample)."""
    rows = []
    timesteps = run.config.model.diffusion.timesteps  # type: ignore[union-attr]
    for s in samplers:
        predictor = Stage2Predictor(run, Stage2Options(sampler=s))
        single, best, _ = evaluate_predictor(
            predictor, clips, Stage2EvalConfig(samples=samples, seed=seed), "first120"
        )
        rows.append(
            {
                "sampler": sampler_label(s, timesteps),
                "evaluations": timesteps if s.method == "ddpm" else s.steps,
                "seconds_per_window": window_seconds(run, s, repeats),
                **{m: single[m] for m in PAPER_METRICS},
                "MPJPE_oracle": best["MPJPE"] if best else single["MPJPE"],
            }
        )
    return rows


def best_of_n_curve(
    predictor: Stage2Predictor, clips: Sequence[MotionClip], n: int, seed: int = 0, first_frames: int = 120
) -> np.ndarray:
    """What best of N buys: ``(len(clips), n)``, per clip the MPJPE (mm, first ``first_frames`` frames, the
    official preprocessing) of the best of its first 1, 2, ..., ``n`` draws, as Table 3's oracle picks it.
    The mean over clips at column 0 is the single-sample number of one draw; a curve that keeps falling
    means the draws differ in ways the ground truth can tell apart."""
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    out = np.zeros((len(clips), n))
    for k, clip in enumerate(clips):
        gt = clip.slice(0, min(clip.num_frames, first_frames))
        body = predictor.predict(*head_of(gt), n, seed=seed + k)
        errors = [
            evaluate_motion(body.joints[i], body.rotations[i], gt.joints, gt.rotations)["MPJPE"]
            for i in range(n)
        ]
        out[k] = np.minimum.accumulate(errors)
    return out


# --- window seams -----------------------------------------------------------------------------------------
def seam_frames(num_frames: int, options: Stage2Options) -> list[int]:
    """Where consecutive windows meet: for every window after the first, the first frame after its prefix
    (where its own output begins) and, with ``blend``, the first frame after the cross-fade."""
    starts = window_starts(num_frames, options.window, options.overlap + options.blend)[1:]
    ends = {0, options.blend} if options.blend else {0}
    return sorted(f for s in starts for b in ends if (f := s + options.overlap + b) < num_frames)


def seam_report(
    predictor: Stage2Predictor, clips: Sequence[MotionClip], samples: int = 4, seed: int = 0
) -> dict:
    """How visible the window seams are on whole clips: mean joint acceleration (mm/frame²) over the two
    second differences that straddle each seam, against the same frames of the ground truth and against
    the prediction's mean elsewhere; plus the whole-clip MPJPE. Clips shorter than two windows are skipped."""
    at_seam, gt_seam, elsewhere, mpjpes = [], [], [], []
    for k, clip in enumerate(clips):
        seams = seam_frames(clip.num_frames, predictor.options)
        if not seams:
            continue
        s = predictor.predict(*head_of(clip), samples, seed=seed + k)
        acc = (
            np.linalg.norm(s.joints[:, :-2] - 2 * s.joints[:, 1:-1] + s.joints[:, 2:], axis=-1).mean(-1)
            * 1000
        )
        g = clip.joints.astype(np.float64)
        acc_gt = np.linalg.norm(g[:-2] - 2 * g[1:-1] + g[2:], axis=-1).mean(-1) * 1000
        idx = sorted({i for f in seams for i in (f - 2, f - 1) if 0 <= i < acc.shape[1]})
        mask = np.ones(acc.shape[1], bool)
        mask[idx] = False
        at_seam.append(acc[:, idx].mean())
        gt_seam.append(acc_gt[idx].mean())
        elsewhere.append(acc[:, mask].mean())
        mpjpes.append(
            np.mean(
                [
                    evaluate_motion(s.joints[i], s.rotations[i], clip.joints, clip.rotations)["MPJPE"]
                    for i in range(samples)
                ]
            )
        )
    if not at_seam:
        raise ValueError("no clip is longer than one window: no seams to measure")
    return {
        "Accel_at_seams": float(np.mean(at_seam)),
        "Accel_gt_at_seams": float(np.mean(gt_seam)),
        "Accel_elsewhere": float(np.mean(elsewhere)),
        "MPJPE_whole": float(np.mean(mpjpes)),
        "clips": len(at_seam),
    }
