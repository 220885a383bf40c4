"""``egoego infer``: any egocentric video in, full-body motion out (EgoEgo end to end, ``gt_free`` protocol).

Stages, in order, each with its own progress bar and timing (``summary.json``):

1. ``output``: the output folder exists and is writable.
2. ``input``: the video is decoded (any ffmpeg-readable mp4/mov/...), intrinsics from ``--intrinsics`` or
   ``--fov`` (a sequence folder's camera.json also works), resampled to 30 fps if needed.
3. ``models``: GravityNet, HeadNet and the diffusion model; the tiny-profile runs by default, from the
   run cache (``outputs/runs``). A missing default run is trained first (minutes, once) and cached; the
   output says so, and that time is not part of the speed target.
4. ``flow``: dense optical flow features (HeadNet's input).
5. ``stage1``: SLAM (pycolmap), GravityNet, HeadNet, the hybrid head track
   (:func:`egoego_lib.pipeline.stage1.estimate_head`). Writes ``head.npz`` and ``head.json``.
6. ``diffusion``: N body samples from the head track (:class:`egoego_lib.pipeline.stage2.Stage2Predictor`).
   Writes ``body.npz`` and ``body_sample<i>.npz``.
7. ``scene``: ``scene.html``, a self-contained meshcat page (no server, nothing from the network): every
   sample, the head camera's path and pyramids, SLAM's sparse points in the same world.
8. ``video``: ``side_by_side.mp4``, the ego video beside sample 0's body (headless OpenGL capsules).

A failing stage raises :class:`InferError` naming it (the command: ``error: <stage>: <message>``, exit
code 2); whatever earlier stages wrote stays (``head.npz`` survives a failed diffusion), and
``summary.json`` records the failure.

**Resume.** The two costly intermediate results, the SLAM result and the flow features, are kept in
``OUT/.infer-cache/<video key>/`` (the key: the video's path, size and modification time, the frame
count, intrinsics and lens). A rerun on the same video (after a failure, an interrupt, or with other
diffusion options) reuses them instead of recomputing: ``summary.json`` says which (``resumed``).
``--no-resume`` recomputes.

**Long videos.** Beyond :data:`LONG_VIDEO_FRAMES` frames SLAM maps every second frame, and beyond
``slam_chunk`` mapped frames it maps overlapping chunks merged by similarity transforms
(:mod:`egoego_lib.slam.chunks`), so time grows linearly with the length (``bench/bench_infer.py --minutes``).
The flow, SLAM-chunk and diffusion-window loops have their own progress bars with an ETA.

A run writes into a fresh staging folder inside ``OUT`` (``.infer-staging-*``) and moves its files into
``OUT`` at the end (also after a failure); the files of an earlier run that this run did not write
(``body_sample2.npz`` of a 3-sample run, a stale ``side_by_side.mp4``) are removed, so ``OUT`` never mixes
two videos. Only the file names :func:`owned` matches are touched; anything else in ``OUT`` is left.
``summary.json`` goes last: with it, the folder is one complete run.

Files in ``OUT`` (DESIGN.md's formats):

* ``body.npz``: every sample: ``joints`` (N, T, 22, 3), ``rotations`` (N, T, 22, 3, 3) float32, z-up
  world, metres, plus ``fps``, ``method``, ``seed``, ``run``
  (:func:`egoego_lib.pipeline.infer.load_body_samples` reads it);
* ``body_sample<i>.npz``: sample i as a native motion clip (:class:`egoego_lib.motion.MotionClip`);
* with ``--export``: ``body_sample<i>.bvh`` / ``.glb`` / ``_poses.npz`` (AMASS) / ``.csv``
  (:mod:`egoego_lib.export`, as ``egoego export`` writes them);
* ``head.npz``: the head trajectory (``t``, ``p``, ``q_wxyz``, ``frame="world"``, ``scale_known``; what
  :func:`egoego_lib.pipeline.stage2.load_head_track` reads); ``head.json``: stage 1's summary and warnings;
* ``scene.html``, ``side_by_side.mp4``;
* ``summary.json``: seconds per stage, frames, samples, sizes, warnings, run folders, provenance.
"""

from __future__ import annotations

import contextlib
import json as jsonlib
import os
import re
import shutil
import sys
import tempfile
import time
import traceback
import warnings
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import torch
import tyro

from egoego_lib.atomic import atomic_write, write_json_atomic
from egoego_lib.conventions import FPS
from egoego_lib.errors import nearest_existing
from egoego_lib.export import FORMATS, ExportFormat, export_clip, export_name
from egoego_lib.models import SamplerConfig, flow_features
from egoego_lib.pipeline.guidance import MAX_STRENGTH, ContactGuidance
from egoego_lib.pipeline.infer import (
    InferModels,
    camera_track,
    load_models,
    save_body_samples,
    scene_points,
)
from egoego_lib.pipeline.stage1 import HeadEstimate, Stage1Warning, estimate_head, resample_to_fps
from egoego_lib.pipeline.stage2 import BodySamples, Stage2Options
from egoego_lib.progress import tqdm
from egoego_lib.render.body_video import BodyViewConfig, render_body_frames
from egoego_lib.render.io import VideoWriter
from egoego_lib.slam.base import SlamInputError
from egoego_lib.slam.colmap import ColmapConfig
from egoego_lib.slam.focal import focal_note
from egoego_lib.slam.inputs import SlamInput, load_input
from egoego_lib.slam.intrinsics import IntrinsicsError
from egoego_lib.train.checkpoint import CheckpointError
from egoego_lib.train.provenance import provenance
from egoego_lib.viz.meshcat_html import skeleton_animation_html

Stage = Literal["output", "input", "models", "flow", "stage1", "diffusion", "scene", "video"]
STAGES: dict[str, str] = {
    "output": "output folder",
    "input": "read video",
    "models": "models",
    "flow": "optical flow",
    "stage1": "SLAM + GravityNet + HeadNet",
    "diffusion": "diffusion",
    "scene": "scene.html",
    "video": "side_by_side.mp4",
}
"""The stages in order, with the label of their progress bar."""
LONG_VIDEO_FRAMES = 600
"""Videos longer than this (20 s at 30 fps) are long: SLAM maps every 2nd frame unless ``slam_stride`` says."""
EXPECTED_ERRORS = (SlamInputError, IntrinsicsError, CheckpointError, ValueError, OSError)
"""Errors that come from the input, the runs or the disk (their message is enough; others get a traceback)."""


class InferError(RuntimeError):
    """A stage of :func:`infer_video` failed; ``stage`` names it, the message says why."""

    def __init__(self, stage: str, message: str) -> None:
        super().__init__(f"{stage}: {message}")
        self.stage = stage
        self.message = message


@dataclass(frozen=True)
class InferOptions:
    """How ``egoego infer`` runs."""

    samples: int = 4
    """Body samples drawn by the diffusion model (all are written)."""
    seed: int = 0
    """Seed of the diffusion sampler."""
    sampler_steps: int = 50
    """DDIM steps per 120-frame window (the paper: DDPM, 1000 steps; 50 DDIM is this package's default)."""
    contact_guidance: float = ContactGuidance().strength
    """Strength of the sampler's contact guidance (:mod:`egoego_lib.pipeline.guidance`; 0 = off)."""
    strict: bool = True
    """Refuse the head track when SLAM failed and the video shows no motion (HeadNet would invent a walk);
    False: keep it, marked ``"reliable": false`` in head.json and summary.json."""
    mapper: Literal["global", "incremental"] = "global"
    """SLAM (pycolmap) mapper: global (GLOMAP) or incremental."""
    threads: int = 2
    """CPU threads for SLAM (feature extraction, matching, bundle adjustment, writing its frames) and for the
    diffusion sampler: the cores this run may use (1 on a machine shared with other heavy work)."""
    slam_stride: int = 0
    """SLAM maps every n-th frame and interpolates the rest; 0 = auto: 1 up to ``LONG_VIDEO_FRAMES`` frames,
    2 beyond (on the long-walk video stride 2 was both faster and more accurate)."""
    slam_chunk: int = 150
    """Videos longer than this many mapped frames are mapped in overlapping chunks merged by similarity
    transforms (:mod:`egoego_lib.slam.chunks`): SLAM time then grows linearly with the length."""
    slam_chunk_overlap: int = 30
    """Mapped frames shared by consecutive SLAM chunks."""
    torch_threads: int = 1
    """torch CPU threads for HeadNet and GravityNet (restored after; first-use training keeps the process's
    setting). These tiny models gain little from a second thread, and OpenMP's waiting threads slow every
    step down 10-40x when another process holds a core (measured: a batch-4 denoiser step 9 ms with 1
    thread, 400 ms with 2 on a busy 2-core machine). The diffusion sampler, a larger model run for 50 steps
    a window, takes ``threads`` (measured on an idle 2-core machine: a 20 s head track's 4 samples in 6.2 s
    with 1 thread, 4.4 s with 2, the same samples)."""
    max_points: int = 4000
    """SLAM points drawn in scene.html at most."""
    max_video_height: int = 480
    """Taller videos are scaled down for side_by_side.mp4 (the body panel is square, as tall as the video)."""
    keyframe_stride: int = 2
    """scene.html keeps every n-th frame as an animation key (smaller file; three.js interpolates)."""
    frustum_every: int = 15
    """scene.html draws the head camera's pyramid every n frames."""
    export: tuple[ExportFormat, ...] = ()
    """Also write every sample in these formats (``egoego export``'s: bvh, glb, amass, csv)."""
    resume: bool = True
    """Keep the SLAM result and flow features in ``OUT/.infer-cache`` and reuse them on a rerun."""

    def __post_init__(self) -> None:
        if self.samples < 1:
            raise ValueError(f"--samples must be >= 1, got {self.samples}")
        if self.sampler_steps < 1:
            raise ValueError(f"--steps must be >= 1, got {self.sampler_steps}")
        if not 0.0 <= self.contact_guidance <= MAX_STRENGTH:
            raise ValueError(
                f"--contact-guidance must be in [0, {MAX_STRENGTH}], got {self.contact_guidance}"
            )
        if self.torch_threads < 1:
            raise ValueError(f"torch_threads must be >= 1, got {self.torch_threads}")
        if self.threads < 1:
            raise ValueError(f"--threads must be >= 1, got {self.threads}")
        if self.slam_stride < 0:
            raise ValueError(f"slam_stride must be >= 0 (0 = auto), got {self.slam_stride}")
        if self.max_video_height < 16:
            raise ValueError(f"max_video_height must be >= 16, got {self.max_video_height}")
        if not set(self.export) <= set(FORMATS):
            raise ValueError(f"--export takes {', '.join(FORMATS)}; got {', '.join(self.export)}")


ARTIFACTS: dict[str, str] = {
    "head": "head.npz",
    "head_summary": "head.json",
    "body": "body.npz",
    "scene": "scene.html",
    "video": "side_by_side.mp4",
    "summary": "summary.json",
}
"""File names in the output folder (plus ``body_sample<i>.npz`` per sample)."""
STAGING_PREFIX = ".infer-staging-"
_SAMPLE_FILE = re.compile(r"body_sample\d+(\.npz|\.bvh|\.glb|_poses\.npz|\.csv)")


def owned(name: str) -> bool:
    """Whether a file name in ``OUT`` is one that ``egoego infer`` writes (and may replace or remove)."""
    return name in ARTIFACTS.values() or _SAMPLE_FILE.fullmatch(name) is not None


def _publish(staging: Path, out: Path, report: InferReport) -> None:
    """Move this run's files from ``staging`` into ``out`` and remove the files earlier runs left there
    that this run did not write; ``report.files`` then point into ``out``."""
    new = {p.name for p in staging.iterdir() if p.is_file() and owned(p.name)}
    (out / ARTIFACTS["summary"]).unlink(missing_ok=True)  # written last: its presence marks a whole run
    for name in sorted(new):
        os.replace(staging / name, out / name)
    for old in out.iterdir():
        if old.is_file() and owned(old.name) and old.name not in new:
            old.unlink()
    report.files = {k: out / p.name for k, p in report.files.items()}
    shutil.rmtree(staging, ignore_errors=True)


@dataclass(eq=False)
class InferReport:
    """What :func:`infer_video` did: its results, the files and the seconds per stage."""

    out: Path
    timings: dict[str, float] = field(default_factory=dict)
    """Seconds per finished stage."""
    files: dict[str, Path] = field(default_factory=dict)
    """Artifact name (:data:`ARTIFACTS`, ``sample<i>``) -> path, for the files written so far."""
    head: HeadEstimate | None = None
    body: BodySamples | None = None
    models: InferModels | None = None
    warnings: list[str] = field(default_factory=list)
    facts: dict[str, Any] = field(default_factory=dict)
    """Sizes, counts and settings recorded in summary.json."""
    error: InferError | None = None

    @property
    def seconds(self) -> float:
        """All stages."""
        return float(sum(self.timings.values()))

    @property
    def seconds_without_training(self) -> float:
        """All stages, less the models stage when it trained a default run (first use)."""
        if self.models is not None and self.models.trained:
            return self.seconds - self.timings.get("models", 0.0)
        return self.seconds

    def summary(self) -> dict[str, Any]:
        m = self.models
        return {
            "ok": self.error is None,
            "error": None
            if self.error is None
            else {"stage": self.error.stage, "message": self.error.message},
            "timings_s": {k: round(v, 3) for k, v in self.timings.items()},
            "total_s": round(self.seconds, 3),
            "total_without_first_use_training_s": round(self.seconds_without_training, 3),
            **self.facts,
            "warnings": list(self.warnings),
            "runs": None if m is None else m.runs,
            "trained_on_first_use": [] if m is None else list(m.trained),
            "files": {k: str(v) for k, v in self.files.items()},
            "provenance": provenance(int(self.facts.get("seed", 0))),
        }


class _Stages:
    """Runs the stages: a progress bar and a timer each; a failure becomes an :class:`InferError`."""

    def __init__(self, report: InferReport, progress: bool) -> None:
        self.report = report
        self.progress = progress

    @contextlib.contextmanager
    def __call__(self, stage: Stage, total: int = 1) -> Iterator[tqdm]:
        k = list(STAGES).index(stage) + 1
        bar = tqdm(
            total=total,
            desc=f"[{k}/{len(STAGES)}] {STAGES[stage]}",
            disable=not self.progress,
            leave=True,
            file=sys.stderr,
        )
        t0 = time.perf_counter()
        try:
            yield bar
            bar.update(max(0, total - bar.n))
        except InferError:
            raise
        except KeyboardInterrupt:
            # Recorded (summary.json says the run stopped here, "ok": false); the files of the stages done so
            # far are kept, and a rerun resumes from OUT/.infer-cache.
            self.report.error = InferError(stage, "interrupted")
            raise
        except Exception as e:
            err = InferError(stage, str(e) or type(e).__name__)
            self.report.error = err
            raise err from e
        finally:
            bar.close()
        self.report.timings[stage] = time.perf_counter() - t0


@contextlib.contextmanager
def _torch_threads(n: int) -> Iterator[None]:
    """torch's CPU threads set to ``n`` inside (process-wide), restored after."""
    before = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def _check_writable(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out, prefix=".write_test_"):
            pass
    except OSError as e:
        raise OSError(
            f"{out}: cannot write the outputs here ({e.strerror or e}); pass another --out"
        ) from None


OUTPUT_MARGIN_BYTES = 64 * 2**20
"""Free space kept beyond the outputs' estimate (summary, head track, body samples, the 3D page)."""


def output_bytes_needed(video: str | Path | SlamInput) -> int:
    """A generous estimate of what a run writes: the side-by-side video is a re-encoding of the input at
    most its size, so the input file's size, plus :data:`OUTPUT_MARGIN_BYTES`."""
    if isinstance(video, SlamInput):
        return OUTPUT_MARGIN_BYTES
    path = Path(video)
    if path.is_dir():
        path = path / "video.mp4"
    return (path.stat().st_size if path.is_file() else 0) + OUTPUT_MARGIN_BYTES


def _check_free_space(out: Path, video: str | Path | SlamInput) -> None:
    need = output_bytes_needed(video)
    free = shutil.disk_usage(nearest_existing(out)).free  # the folder may not exist yet: its disk does
    if free < need:
        raise OSError(
            f"{out}: {free / 2**30:.2f} GB free, and this run writes up to about {need / 2**30:.2f} GB (a "
            "re-encoding of the input video and its results); free some space or pass another --out"
        )


def even_size(width: int, height: int, max_height: int) -> tuple[int, int]:
    """The video size: scaled down to at most ``max_height`` rows, both sides even (H.264 yuv420p)."""
    s = min(1.0, max_height / height)
    w, h = max(2, round(width * s)), max(2, round(height * s))
    return w - w % 2, h - h % 2


def _label(img: np.ndarray, text: str) -> None:
    import cv2

    scale = max(0.35, img.shape[0] / 640)
    cv2.putText(
        img, text, (6, int(18 * scale / 0.5)), cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), 3, cv2.LINE_AA
    )
    cv2.putText(
        img,
        text,
        (6, int(18 * scale / 0.5)),
        cv2.FONT_HERSHEY_SIMPLEX,
        scale,
        (255, 255, 255),
        1,
        cv2.LINE_AA,
    )


def write_side_by_side(
    path: str | Path,
    ego: np.ndarray,
    body: BodySamples,
    sample: int = 0,
    max_height: int = 480,
    fps: float = FPS,
    bar: tqdm | None = None,
) -> dict[str, list[int]]:
    """The ego frames (T, H, W, 3) beside sample ``sample``'s rendered body (a square panel as tall as the
    video), as an mp4 written atomically; returns the sizes ``{"ego": [w, h], "panel": [w, h]}``."""
    import cv2

    path = Path(path)
    T, H, W = ego.shape[:3]
    if body.joints.shape[1] != T:
        raise ValueError(f"the body has {body.joints.shape[1]} frames, the video {T}")
    w, h = even_size(W, H, max_height)
    view = BodyViewConfig(width=h, height=h)
    partial = path.with_name(f".{path.stem}.partial{path.suffix}")
    try:
        with VideoWriter(partial, w + h, h, fps=fps) as writer:
            panels = render_body_frames(body.joints[sample], body.rotations[sample], view)
            for t, panel in enumerate(panels):
                left = (
                    ego[t] if (w, h) == (W, H) else cv2.resize(ego[t], (w, h), interpolation=cv2.INTER_AREA)
                )
                frame = np.concatenate([left, panel], axis=1)
                _label(frame[:, :w], "ego video")
                _label(frame[:, w:], f"body, sample {sample}")
                writer.write(frame)
                if bar is not None:
                    bar.update(1)
        os.replace(partial, path)
    finally:
        partial.unlink(missing_ok=True)
    return {"ego": [w, h], "panel": [h, h]}


def infer_video(
    video: str | Path | SlamInput,
    out: str | Path,
    intrinsics: str | None = None,
    fov: float | None = None,
    options: InferOptions | None = None,
    models: InferModels | None = None,
    lens: str | None = None,
    gravitynet: str | Path | None = None,
    headnet: str | Path | None = None,
    diffusion: str | Path | None = "default",
    slam_cache: str | Path | None = None,
    progress: bool = True,
) -> InferReport:
    """Run EgoEgo end to end on a video and write every artifact into ``out`` (module docstring).

    Args:
        video: a video file (any ffmpeg-readable format), a sequence folder, a frames folder, or a loaded
            :class:`~egoego_lib.slam.inputs.SlamInput`.
        out: the output folder (created).
        intrinsics: ``"fx,fy,cx,cy"`` in pixels; or ``fov``: vertical field of view, degrees. A raw video
            without either gets its focal length estimated (:mod:`egoego_lib.slam.focal`, with a warning).
        lens: lens distortion (``opencv:k1,k2,p1,p2[,k3]`` or ``fisheye:k1,k2,k3,k4``,
            :mod:`egoego_lib.slam.lens`): the frames are undistorted to a pinhole camera on input.
        options: :class:`InferOptions`.
        models: loaded models (else ``gravitynet`` / ``headnet`` / ``diffusion`` runs: a folder, ``"default"``
            (the shipped diffusion weights, the default for ``diffusion``) or ``"tiny"`` / None (the
            tiny-profile run, trained on first use; the default for the stage-1 models)).
        slam_cache: keep / reuse the SLAM result in this folder (one folder per video: the video itself is
            not hashed, only the SLAM settings).
        progress: show a progress bar per stage.

    Raises :class:`InferError` (``.stage`` names the failed stage) after writing what was done so far.
    Degraded results (SLAM lost frames, black frames...) do not raise: they are listed in
    ``report.warnings`` and summary.json, and issued as :class:`Stage1Warning`.
    """
    o = options or InferOptions()
    out = Path(out)
    report = InferReport(out=out, facts={"samples": o.samples, "seed": o.seed, "options": asdict(o)})
    stage = _Stages(report, progress)
    staging: Path | None = None
    try:
        with stage("output"):
            _check_free_space(out, video)
            _check_writable(out)
            for stale in out.glob(f"{STAGING_PREFIX}*"):
                shutil.rmtree(stale, ignore_errors=True)  # an interrupted run's
            staging = Path(tempfile.mkdtemp(prefix=STAGING_PREFIX, dir=out))
        runs = (gravitynet, headnet, diffusion)
        _run(video, staging, intrinsics, fov, lens, o, models, runs, slam_cache, report, stage)
    finally:
        if staging is not None and staging.is_dir():
            _publish(staging, out, report)
            report.files["summary"] = out / ARTIFACTS["summary"]
            write_json_atomic(report.files["summary"], report.summary())
    for msg in report.warnings:
        warnings.warn(msg, Stage1Warning, stacklevel=2)
    return report


def _run(
    video: str | Path | SlamInput,
    out: Path,
    intrinsics: str | None,
    fov: float | None,
    lens: str | None,
    o: InferOptions,
    models: InferModels | None,
    runs: tuple[str | Path | None, ...],
    slam_cache: str | Path | None,
    report: InferReport,
    stage: _Stages,
) -> None:
    facts = report.facts
    with stage("input"):
        inp = video if isinstance(video, SlamInput) else load_input(video, intrinsics, fov, lens=lens)
        facts["source"] = str(inp.source)
        facts["input_fps"] = inp.fps
        if inp.focal_estimate is not None:  # no intrinsics came with the video
            report.warnings.append(focal_note(inp.focal_estimate))
            facts["focal_estimate"] = inp.focal_estimate
        inp, note = resample_to_fps(inp)
        if note:
            report.warnings.append(note)
        K = inp.intrinsics
        facts.update(
            frames=inp.num_frames,
            fps=inp.fps,
            size=[K.width, K.height],
            intrinsics=K.params(),
            lens=inp.lens,
            recorded_intrinsics=None if inp.recorded_intrinsics is None else inp.recorded_intrinsics.params(),
            fov_deg=[
                float(np.degrees(2 * np.arctan(K.width / (2 * K.fx)))),
                float(np.degrees(2 * np.arctan(K.height / (2 * K.fy)))),
            ],
        )
    options2 = Stage2Options(
        sampler=SamplerConfig(method="ddim", steps=o.sampler_steps),
        contact_guidance=ContactGuidance(strength=o.contact_guidance),
    )
    with stage("models"):
        report.models = m = models or load_models(*runs, options=options2, progress=stage.progress)
    cache = resume_dir(report.out, video, inp.num_frames, K.params(), inp.lens) if o.resume else None
    if cache is not None:
        facts["resume_cache"] = str(cache)
    resumed = facts.setdefault("resumed", [])
    with stage("flow"):
        fcfg = m.stage1.head.config.features
        flow_file = None if cache is None else cache / f"flow_{_key(asdict(fcfg), K.params())}.npy"
        if flow_file is not None and flow_file.is_file():
            feats = np.load(flow_file)
            resumed.append("flow")
        else:
            feats = flow_features(inp.frames, K.K, fcfg, progress=stage.progress)
            if flow_file is not None:
                with atomic_write(flow_file, "wb") as f:
                    np.save(f, feats)
    with stage("stage1"), _torch_threads(o.torch_threads), warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        slam_dir = slam_cache if slam_cache is not None else cache
        est = estimate_head(
            inp,
            m.stage1,
            "gt_free",
            slam_config=slam_config(o, inp.num_frames),
            slam_cache_dir=slam_dir,
            features=feats,
            strict=o.strict,
            progress=stage.progress,
        )
        if est.slam_cached:
            resumed.append("slam")
        report.head = est
        facts["head_reliable"] = est.reliable
        report.warnings += [w for w in est.warnings if w not in report.warnings]
        report.warnings += [
            str(w.message)
            for w in caught
            if issubclass(w.category, UserWarning) and str(w.message) not in report.warnings
        ]
        report.files["head"] = est.track.trajectory().save(out / ARTIFACTS["head"])
        report.files["head_summary"] = write_json_atomic(
            out / ARTIFACTS["head_summary"], est.summary() | {"trajectory": str(report.files["head"])}
        )
        facts["slam"] = None if est.slam is None else est.slam.summary()
    with stage("diffusion"), _torch_threads(o.threads):
        body = m.stage2.predict(est.track.p, est.track.R, o.samples, o.seed, progress=stage.progress)
        assert body.joints.shape == (o.samples, inp.num_frames, 22, 3), body.joints.shape
        report.body = body
        report.files["body"] = save_body_samples(out / ARTIFACTS["body"], body, o.seed, m.runs["diffusion"])
        for i, clip in enumerate(body.clips(Path(str(inp.source)).stem)):
            report.files[f"sample{i}"] = clip.save(out / f"body_sample{i}.npz")
            for fmt in o.export:
                written = export_clip(clip, fmt, out / export_name(f"body_sample{i}", fmt))
                report.files[f"sample{i}_{fmt}"] = written.path
    with stage("scene"):
        points, rgb = scene_points(est, o.max_points)
        facts["scene_points"] = len(points)
        report.files["scene"] = skeleton_animation_html(
            [body.joints[i] for i in range(body.num_samples)],
            [f"sample {i}" for i in range(body.num_samples)],
            out / ARTIFACTS["scene"],
            camera_poses=camera_track(est),
            frustum_fov_deg=(facts["fov_deg"][0], facts["fov_deg"][1]),
            frustum_every=o.frustum_every,
            points=points,
            points_rgb=rgb,
            title=f"EgoEgo: {Path(str(inp.source)).name}",
            keyframe_stride=o.keyframe_stride,
        )
    with stage("video", total=inp.num_frames) as bar:
        facts["video_size"] = write_side_by_side(
            out / ARTIFACTS["video"], inp.frames, body, 0, o.max_video_height, inp.fps, bar
        )
        report.files["video"] = out / ARTIFACTS["video"]


CACHE_DIR = ".infer-cache"
"""Folder inside ``OUT`` that keeps the intermediate results a rerun resumes from."""


def _key(*parts: Any) -> str:
    import hashlib

    return hashlib.sha256(jsonlib.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()[:12]


def resume_dir(out: Path, video: str | Path | SlamInput, num_frames: int, *camera: Any) -> Path | None:
    """``OUT/.infer-cache/<key>`` for a video file or folder (None for an in-memory input): the key is the
    resolved path, the size and modification time of the video file, the frame count and ``camera`` (the
    intrinsics and lens: other intrinsics are another SLAM problem)."""
    if isinstance(video, SlamInput):
        return None
    path = Path(video).resolve()
    probe = path / "video.mp4" if path.is_dir() and (path / "video.mp4").is_file() else path
    try:
        st = probe.stat()
    except OSError:
        return None
    key = _key(str(path), st.st_size, st.st_mtime_ns, num_frames, *camera)
    return Path(out) / CACHE_DIR / f"{path.name}-{key}"


def slam_config(o: InferOptions, num_frames: int) -> ColmapConfig:
    """The SLAM settings ``infer`` uses for a video of ``num_frames`` frames (stride and chunks)."""
    long = num_frames > LONG_VIDEO_FRAMES
    return ColmapConfig(
        mapper=o.mapper,
        num_threads=o.threads,
        stride=o.slam_stride or (2 if long else 1),
        chunk_frames=o.slam_chunk,
        chunk_overlap=o.slam_chunk_overlap,
        global_ba_ratio=1.5 if long else 1.1,  # 60 s long walk: mapping 35 -> 27 s, the same ATE
    )


# --- the command ----------------------------------------------------------------------------------------
def infer_command(
    video: Annotated[Path, tyro.conf.Positional, tyro.conf.arg(metavar="VIDEO")],
    out: Path,
    samples: int = 4,
    intrinsics: str | None = None,
    fov: float | None = None,
    lens: str | None = None,
    seed: int = 0,
    steps: int = 50,
    contact_guidance: float = ContactGuidance().strength,
    gravitynet: Path | None = None,
    headnet: Path | None = None,
    diffusion: str = "default",
    mapper: Literal["global", "incremental"] = "global",
    threads: int = 2,
    slam_stride: int = 0,
    slam_cache: Path | None = None,
    export: tuple[ExportFormat, ...] = (),
    strict: bool = True,
    resume: bool = True,
    progress: bool = True,
) -> int:
    """Full-body motion from any egocentric video (EgoEgo end to end: SLAM, GravityNet, HeadNet, diffusion).

    Example: `egoego infer walk.mp4 --out outputs/infer/walk --fov 90 --samples 4`.

    Camera: a video needs its intrinsics, --intrinsics fx,fy,cx,cy (pixels) or --fov DEG (vertical field of
    view, principal point at the centre). The head track uses the gt_free protocol (first head pose level,
    facing -y, at HeadNet's height prior; as `egoego head`).

    Writes into OUT: body.npz (every sample: joints (N, T, 22, 3), rotations (N, T, 22, 3, 3), fps);
    body_sample<i>.npz (each sample as a native motion clip); head.npz (the head trajectory, what
    `egoego_lib.pipeline.stage2.load_head_track` reads) and head.json (stage 1's scale, gravity, warnings);
    scene.html (a self-contained 3D viewer: the samples, the head camera's path, SLAM's points; opens from
    disk, no server); side_by_side.mp4 (the video beside sample 0's body); summary.json (seconds per stage,
    sizes, warnings, run folders, git state).

    Models: the shipped stage-2 diffusion weights (weights/stage2_diffusion) and the tiny-profile stage-1
    runs by default, cached in outputs/runs. A missing one is trained first
    (minutes, once): the output says so, and that time is not part of the speed target (<= 60 s for 150
    frames at 224 x 224 on 2 cores; bench/bench_infer.py).

    Errors: `error: <stage>: <message>` and exit code 2; the files of the stages before it are kept.
    Python: `egoego_lib.infer.infer_video` does the same and returns an `InferReport`.

    Args:
        video: A video file (.mp4, .mov, ...), or a sequence folder / frames folder as `egoego head` reads.
        out: Output folder.
        samples: Body samples to draw (all are written; the video shows sample 0).
        intrinsics: Camera intrinsics "fx,fy,cx,cy" in pixels.
        fov: Vertical field of view in degrees, principal point at the centre (instead of --intrinsics).
            Without either (and no camera.json), the focal length is estimated by SLAM self-calibration on
            the first seconds (a warning; the estimate is in the summary).
        lens: Lens distortion, "opencv:k1,k2,p1,p2[,k3]" or "fisheye:k1,k2,k3,k4" (OpenCV's models, with
            --intrinsics of the distorted video): frames are undistorted to a pinhole camera on input, and
            the ego video in side_by_side.mp4 is the undistorted one.
        seed: Diffusion sampler seed.
        steps: DDIM steps per 120-frame window.
        contact_guidance: Strength of contact guidance (0 = off; at most 0.5): the diffusion sampler keeps
            resting feet still while it denoises (head-relative models; not in the release).
        gravitynet: GravityNet run folder (default: the tiny-profile run).
        headnet: HeadNet run folder (default: the tiny-profile run).
        diffusion: Diffusion run: "default" (the shipped weights, weights/stage2_diffusion), "tiny" (the
            tiny-profile run) or a run folder.
        mapper: SLAM (pycolmap) mapper: global (GLOMAP) or incremental.
        threads: CPU threads for SLAM and the diffusion sampler (1 on a machine shared with other heavy work).
        slam_stride: SLAM maps every n-th frame (the rest interpolated); 0 = auto: 1, or 2 for videos over
            20 s. Videos over 150 mapped frames are mapped in overlapping chunks (time linear in length).
        slam_cache: Keep / reuse the SLAM result in this folder (one folder per video; default: OUT/.infer-cache).
        export: Also write every sample as body_sample<i>.bvh / .glb / _poses.npz (amass) / .csv (`egoego export`).
        strict: Refuse (exit 2) when SLAM fails and the video shows no motion (a static camera, a tiny or a
            2-frame video), where HeadNet alone would invent a walk; --no-strict keeps that track, marked
            "reliable": false in head.json and summary.json.
        resume: Reuse the SLAM result and flow features a previous run on the same video left in
            OUT/.infer-cache (--no-resume recomputes them).
        progress: Show progress bars.
    """
    try:
        options = InferOptions(
            samples=samples,
            seed=seed,
            sampler_steps=steps,
            contact_guidance=contact_guidance,
            mapper=mapper,
            threads=threads,
            slam_stride=slam_stride,
            export=export,
            strict=strict,
            resume=resume,
        )
    except ValueError as e:
        print(f"error: options: {e}", file=sys.stderr)
        return 2
    if not Path(video).exists():
        print(f"error: input: {video}: no such file or folder: check the path of the video", file=sys.stderr)
        return 2
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            report = infer_video(
                video,
                out,
                intrinsics,
                fov,
                options,
                lens=lens,
                gravitynet=gravitynet,
                headnet=headnet,
                diffusion=diffusion,
                slam_cache=slam_cache,
                progress=progress,
            )
        except InferError as e:
            cause = e.__cause__
            if cause is not None and not isinstance(cause, EXPECTED_ERRORS):
                traceback.print_exception(cause, file=sys.stderr)
            print(f"error: {e.stage}: {e.message}", file=sys.stderr)
            done = _files_of_this_run(Path(out))
            if done:
                print(f"kept in {out}: {', '.join(done)}", file=sys.stderr)
            return 2
    for w in caught:
        if issubclass(w.category, Stage1Warning):
            print(f"warning: {w.message}", file=sys.stderr)
    print(_digest(report))
    return 0


def _files_of_this_run(out: Path) -> list[str]:
    """The files the run that just ended wrote (its summary.json lists them; nothing older)."""
    try:
        files = jsonlib.loads((out / ARTIFACTS["summary"]).read_text())["files"]
    except (OSError, ValueError, KeyError, TypeError):
        return []
    return sorted(Path(p).name for p in files.values() if (out / Path(p).name).is_file())


def _digest(report: InferReport) -> str:
    """What the command prints: seconds per stage, where the files are, first-use training."""
    lines = [f"{'stage':<34} seconds"]
    for k, v in report.timings.items():
        lines.append(f"  {STAGES[k]:<32} {v:7.2f}")
    lines.append(f"  {'total':<32} {report.seconds:7.2f}")
    m = report.models
    if m is not None and m.trained:
        lines.append(
            f"  (models: trained {', '.join(m.trained)} on first use, now cached in outputs/runs; without it "
            f"{report.seconds_without_training:.2f} s)"
        )
    else:
        lines.append("  (models: loaded from their run folders, no training)")
    f = report.facts
    lines.append(
        f"{f.get('frames')} frames, {f.get('samples')} samples, {f.get('scene_points', 0)} SLAM points in "
        f"scene.html; files in {report.out}:"
    )
    lines += [f"  {p.name}" for k, p in report.files.items() if not k.startswith("sample")]
    lines.append(f"  body_sample0..{f.get('samples', 1) - 1}.npz (one native clip per sample)")
    for fmt in f.get("options", {}).get("export", ()):
        lines.append(f"  body_sample0..{f.get('samples', 1) - 1}: {export_name('', fmt)} ({fmt} export)")
    if report.warnings:
        lines.append(f"{len(report.warnings)} warnings (above, and in summary.json)")
    return "\n".join(lines)


__all__ = [
    "ARTIFACTS",
    "STAGES",
    "InferError",
    "InferOptions",
    "InferReport",
    "infer_command",
    "infer_video",
    "write_side_by_side",
]
