"""Examples and sources of the two studies.

Study 2 (full body from head pose): examples are held-out mocap windows (``heldout_examples``); the
sources are EgoEgo's diffusion model, AvatarPoser and Kinpoly-Head, each given the ground-truth
head, and the ground truth (``study2_sources``).

Study 1 (full body from ego video): examples are ARES test sequences with their ego video
(``ares_examples``); the sources are EgoEgo from video (stage 1 + stage 2), the video baselines
PoseReg and Kinpoly-OF, and the ground truth (``study1_sources``). The video methods come from the
end-to-end pipeline; pass them as ``video_methods={"egoego": f, "posereg": g, "kinpoly_of": h}``
with ``f(example) -> MotionClip`` (``example.video`` is the ego video, ``example.sequence`` its
ARES folder, ``example.frames`` the part shown); ``study1_video_methods`` gives the library's three.
Without them ``study1_sources`` refuses with the list of what is missing, or, with ``stand_ins=True``,
fills the gaps with stage-2 models run on the ground-truth head, each marked as a stand-in in the key
and the analysis.
"""

from __future__ import annotations

import warnings
import zlib
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Literal

import numpy as np

from egoego_lib.eval.pipeline import PipelineModels
from egoego_lib.models import SamplerConfig
from egoego_lib.motion.clip import MotionClip
from egoego_lib.motion.registry import Split, load_clips
from egoego_lib.paths import resolve
from egoego_lib.pipeline.stage2 import Stage2Options, Stage2Predictor, head_of
from egoego_lib.study.design import EGOEGO, GROUND_TRUTH, SOURCE_LABELS, Example, Source, StudyError
from egoego_lib.train.checkpoint import load_run
from egoego_lib.train.command import RUNS, cached_run
from egoego_lib.train.config import Profile, default_config

STUDY2_METHODS: dict[str, tuple[str, str]] = {
    EGOEGO: ("EgoEgo", "diffusion"),
    "avatarposer": ("AvatarPoser", "avatarposer"),
    "kinpoly_head": ("Kinpoly-Head", "kinpoly_head"),
}
"""Study 2 source name -> (label, stage-2 model kind)."""
STUDY1_METHODS: dict[str, tuple[str, str]] = {
    EGOEGO: ("EgoEgo", "diffusion"),
    "posereg": ("PoseReg", "avatarposer"),
    "kinpoly_of": ("Kinpoly-OF", "kinpoly_head"),
}
"""Study 1 source name -> (label, the stage-2 model kind its stand-in uses)."""


def _windows(num_frames: int, length: int, minimum: int) -> list[tuple[int, int]]:
    spans = [(s, s + length) for s in range(0, num_frames - length + 1, length)]
    tail = spans[-1][1] if spans else 0
    if num_frames - tail >= minimum:
        spans.append((tail, num_frames))
    return spans


def _pick(candidates: list, count: int, seed: int) -> list:
    if len(candidates) <= count:
        return candidates
    keep = np.sort(np.random.default_rng(seed).choice(len(candidates), size=count, replace=False))
    return [candidates[i] for i in keep]


def heldout_examples(
    data: str | Path = "data_tiny",
    split: Split = "test",
    count: int = 10,
    seconds: float = 4.0,
    min_seconds: float = 1.0,
    seed: int = 0,
) -> list[Example]:
    """Study-2 examples: consecutive ``seconds``-long windows of the clips of ``data``'s ``split`` (a
    shorter tail is kept if it lasts ``min_seconds``), ``count`` of them chosen at random (seeded) if
    there are more. Use clips the models were not trained on."""
    clips = load_clips(resolve(data), split)
    candidates = []
    for clip in clips:
        length, minimum = round(seconds * clip.fps), round(min_seconds * clip.fps)
        candidates += [(clip, a, b) for a, b in _windows(clip.num_frames, length, minimum)]
    if not candidates:
        raise StudyError(f"{data} ({split}): no clip lasts {min_seconds} s; lower min_seconds or add clips")
    chosen = _pick(candidates, count, seed)
    return [
        Example(
            example_id=f"e{k + 1:02d}", clip=clip.slice(a, b), origin=f"{clip.name}[{a}:{b}]", frames=(a, b)
        )
        for k, (clip, a, b) in enumerate(chosen)
    ]


def ares_examples(
    dataset: str | Path,
    split: str = "test",
    count: int = 10,
    seconds: float = 4.0,
    min_seconds: float = 1.0,
    seed: int = 0,
) -> list[Example]:
    """Study-1 examples: windows of the ARES sequences of a dataset folder (``manifest.jsonl``; the
    ``test`` split holds the unseen scenes), each with its ego video and sequence folder."""
    from egoego_lib.synth.dataset import load_manifest

    root = resolve(dataset)
    try:
        entries = [e for e in load_manifest(root) if e.get("split") == split]
    except FileNotFoundError as e:
        raise StudyError(
            f"{root}: no ARES dataset ({e}); make one with `egoego synth` or notebooks/10_ares_synthesis"
        ) from e
    candidates = []
    for entry in sorted(entries, key=lambda e: e["id"]):
        folder = root / entry["path"]
        clip = MotionClip.load(folder / entry["files"]["motion"])
        length, minimum = round(seconds * clip.fps), round(min_seconds * clip.fps)
        candidates += [(entry, folder, clip, a, b) for a, b in _windows(clip.num_frames, length, minimum)]
    if not candidates:
        raise StudyError(f"{root}: no {split} sequence lasts {min_seconds} s")
    chosen = _pick(candidates, count, seed)
    return [
        Example(
            example_id=f"e{k + 1:02d}",
            clip=clip.slice(a, b),
            origin=f"{entry['id']}[{a}:{b}]",
            video=folder / entry["files"]["video"],
            frames=(a, b),
            sequence=folder,
        )
        for k, (entry, folder, clip, a, b) in enumerate(chosen)
    ]


def ground_truth_source() -> Source:
    return Source(GROUND_TRUTH, SOURCE_LABELS[GROUND_TRUTH], lambda ex: ex.clip, "the captured motion itself")


def _seed_for(seed: int, key: str) -> int:
    """A seed per example (or sequence) that does not depend on the order they are drawn in."""
    return (seed * 1_000_003 + zlib.crc32(key.encode())) % 2**31


def stage2_source(
    name: str,
    label: str,
    run: str | Path,
    options: Stage2Options | None = None,
    seed: int = 0,
    stand_in: str | None = None,
) -> Source:
    """A stage-2 model given the example's ground-truth head; one sample per example (never the best of
    several: picking by the ground truth would flatter the model in front of the raters)."""
    run_dir = resolve(run)
    predictor = Stage2Predictor(load_run(run_dir), options or Stage2Options())

    def motion(example: Example) -> MotionClip:
        body = predictor.predict(
            *head_of(example.clip), num_samples=1, seed=_seed_for(seed, example.example_id)
        )
        return body.clip(0, name=f"{name} for {example.origin}")

    sampler = predictor.options.sampler
    how = f"{predictor.method} run {run_dir.name}, GT head -> body"
    if predictor.stochastic:
        how += f", 1 sample ({sampler.method.upper()}-{sampler.steps or 1000}), seed {seed}"
    return Source(name, label, motion, how, stand_in)


def _run_dirs(
    kinds: Sequence[str], profile: Profile, run_dirs: Mapping[str, str | Path] | None, run_root: str | Path
) -> dict[str, Path]:
    out = {}
    for kind in kinds:
        if run_dirs and kind in run_dirs:
            out[kind] = resolve(run_dirs[kind])
        elif profile == "full":
            raise StudyError(
                f"the full profile does not train here: give the trained {kind} run "
                f"(run_dirs={{'{kind}': DIR}} / --runs {kind}=DIR)"
            )
        else:
            out[kind] = cached_run(default_config(kind, profile), run_root)  # type: ignore[arg-type]
    return out


def study2_sources(
    profile: Profile = "tiny",
    run_dirs: Mapping[str, str | Path] | None = None,
    run_root: str | Path = RUNS,
    sampler: SamplerConfig | None = None,
    seed: int = 0,
) -> list[Source]:
    """EgoEgo, AvatarPoser, Kinpoly-Head (from the ground-truth head) and the ground truth. Runs come from
    ``run_dirs`` (model kind -> run folder) or, on the tiny profile, the run cache (trained if missing,
    about 2 minutes on 2 cores for all three; notebooks/50_diffusion fills the same cache)."""
    runs = _run_dirs([kind for _, kind in STUDY2_METHODS.values()], profile, run_dirs, run_root)
    options = Stage2Options(sampler=sampler or SamplerConfig("ddim", 50))
    sources = [stage2_source(n, lab, runs[kind], options, seed) for n, (lab, kind) in STUDY2_METHODS.items()]
    return [*sources, ground_truth_source()]


VideoMethod = Callable[[Example], MotionClip]


def video_source(name: str, method: VideoMethod, description: str = "") -> Source:
    """A study-1 source from a video method (example -> MotionClip, reading ``example.video``)."""
    label = STUDY1_METHODS[name][0] if name in STUDY1_METHODS else name
    return Source(name, label, method, description or f"{label} from the ego video")


def missing_video_methods(video_methods: Mapping[str, VideoMethod] | None) -> list[str]:
    """Study-1 methods (of :data:`STUDY1_METHODS`) without an implementation."""
    return [n for n in STUDY1_METHODS if not (video_methods and n in video_methods)]


def study1_video_methods(
    models: PipelineModels | None = None,
    protocol: Literal["official", "gt_free"] = "official",
    sampler: SamplerConfig | None = None,
    seed: int = 0,
) -> dict[str, VideoMethod]:
    """The three study-1 methods from the ego video of an ARES example: EgoEgo (stage 1 + stage 2, one
    sample), PoseReg and Kinpoly-OF (``egoego_lib.pipeline.video_baselines``), with the trained runs of
    ``models`` (None: the tiny-profile runs, trained on first use). Each runs once per sequence (SLAM and
    flow features come from the shared cache) and returns the example's frames.

    ``protocol``: ``official`` (default, as the paper's study, made with the release: the ground-truth
    first head pose and heading; the baselines start from the ground-truth first frame) or ``gt_free``.
    Either way the raters judge plausibility, which does not depend on where the body starts."""
    from egoego_lib.pipeline.stage1 import estimate_head
    from egoego_lib.pipeline.video_baselines import StartPose, VideoBaselinePredictor
    from egoego_lib.synth.cache import slam_cache_dir
    from egoego_lib.train.head_data import sequence_features

    m = models or PipelineModels.load()
    stage2 = Stage2Predictor(m.diffusion, Stage2Options(sampler=sampler or SamplerConfig("ddim", 50)))
    baselines = {
        "posereg": VideoBaselinePredictor(m.posereg),
        "kinpoly_of": VideoBaselinePredictor(m.kinpoly_of),
    }
    cache: dict[Path, dict[str, MotionClip]] = {}

    def whole_sequence(example: Example) -> dict[str, MotionClip]:
        if example.sequence is None:
            raise StudyError(
                f"{example.example_id}: study 1 needs ARES examples (with their sequence folder)"
            )
        folder = Path(example.sequence)
        if folder not in cache:
            dataset, seq_id = folder.parent.parent, folder.name
            features = sequence_features(dataset, seq_id, m.stage1.head.config.features)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # degraded-track notes: in the estimate
                est = estimate_head(
                    folder,
                    m.stage1,
                    protocol,
                    slam_cache_dir=slam_cache_dir(dataset, seq_id),
                    features=features,
                )
            out = {EGOEGO: stage2.predict(est.track.p, est.track.R, 1, _seed_for(seed, seq_id)).clip(0)}
            gt = MotionClip.load(folder / "motion.npz")
            official = protocol == "official"
            start = StartPose.from_motion(gt.joints, gt.rotations) if official else StartPose.canonical()
            for name, vb in baselines.items():
                out[name] = vb.predict(sequence_features(dataset, seq_id, vb.features), start).clip(0)
            cache[folder] = out
        return cache[folder]

    def method(name: str) -> VideoMethod:
        def motion(example: Example) -> MotionClip:
            a, b = example.frames
            return whole_sequence(example)[name].slice(a, b)

        return motion

    return {name: method(name) for name in STUDY1_METHODS}


def study1_sources(
    video_methods: Mapping[str, VideoMethod] | None = None,
    stand_ins: bool = False,
    profile: Profile = "tiny",
    run_dirs: Mapping[str, str | Path] | None = None,
    run_root: str | Path = RUNS,
    sampler: SamplerConfig | None = None,
    seed: int = 0,
) -> list[Source]:
    """EgoEgo from video, PoseReg, Kinpoly-OF and the ground truth, in that order.

    Methods missing from ``video_methods`` are an error, unless ``stand_ins``: then EgoEgo, PoseReg and
    Kinpoly-OF are replaced by the stage-2 diffusion, AvatarPoser and Kinpoly-Head models run on the
    ground-truth head (no video), and each such source says so in its ``stand_in`` field."""
    missing = missing_video_methods(video_methods)
    if missing and not stand_ins:
        names = ", ".join(f"{n} ({STUDY1_METHODS[n][0]})" for n in missing)
        raise StudyError(
            f"study 1 needs a video -> body method for: {names}. study1_video_methods() gives all three "
            "(stage 1 + stage 2, and the video baselines); or pass your own as video_methods={name: example "
            "-> MotionClip}; or stand_ins=True (CLI: --stand-ins): stage-2 models on the ground-truth head, "
            "labelled as stand-ins in the key."
        )
    sources = [
        video_source(n, video_methods[n]) for n in STUDY1_METHODS if video_methods and n in video_methods
    ]
    if missing:
        kinds = sorted({STUDY1_METHODS[n][1] for n in missing})
        runs = _run_dirs(kinds, profile, run_dirs, run_root)
        options = Stage2Options(sampler=sampler or SamplerConfig("ddim", 50))
        for n in missing:
            label, kind = STUDY1_METHODS[n]
            note = f"stand-in for {label} from video: the stage-2 {kind} model on the ground-truth head (no video)"
            sources.append(stage2_source(n, label, runs[kind], options, seed, stand_in=note))
    order = list(STUDY1_METHODS)
    sources.sort(key=lambda s: order.index(s.name))
    return [*sources, ground_truth_source()]
