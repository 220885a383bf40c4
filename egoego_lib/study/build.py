"""Building a study folder: every source's motion for every example rendered, the questions planned,
the questionnaire page and the key written.

Layout of a study folder::

    rater/index.html      the questionnaire (give this folder to raters, or serve it)
    rater/clips/*.mp4     one video per (example, source), opaque names
    rater/videos/*.mp4    study 1: the ego video of each example, cut to its frames
    key.json              the question key (researcher only: never put it in rater/)
    responses/            answers saved by the loopback server (``egoego study serve``)
    README.md             how to run the study and analyze it
"""

from __future__ import annotations

import hashlib
import json
import shutil
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from egoego_lib.eval.metrics import accel, foot_skating, mpjpe
from egoego_lib.motion.clip import MotionClip
from egoego_lib.progress import tqdm
from egoego_lib.study.design import (
    ATTENTION_SOURCE,
    GROUND_TRUTH,
    PROMPTS,
    Example,
    Source,
    StudyError,
    StudyKey,
    StudyNumber,
    check_motion,
    corrupt_motion,
    plan_questions,
)
from egoego_lib.study.page import write_page
from egoego_lib.study.render import (
    RenderStyle,
    SkeletonRenderer,
    fit_camera,
    floor_extent,
    render_clip,
    trim_video,
)

RATER_DIR, KEY_FILE, RESPONSES_DIR = "rater", "key.json", "responses"


@dataclass(frozen=True)
class StudyConfig:
    """A study's design and presentation (the examples and sources are passed separately)."""

    study: StudyNumber = 2
    """1: from ego video ("more plausible?"); 2: from head pose ("more natural and realistic?")."""
    attention_checks: int = 4
    """Questions with the ground truth against a visibly corrupted copy (expected answer in the key)."""
    min_watch_seconds: float = 3.0
    """The answer buttons are enabled this long after a question appears."""
    seed: int = 0
    """Seeds left/right sides, question order, attention examples and clip names."""
    style: RenderStyle = field(default_factory=RenderStyle)
    """How every clip is drawn (one style and one camera per example for all sources)."""
    title: str = ""
    """Page title ("" = a neutral default; never name the methods)."""

    def __post_init__(self) -> None:
        if self.study not in (1, 2):
            raise StudyError(f"study must be 1 (from video) or 2 (from head pose), got {self.study!r}")
        if self.attention_checks < 0 or self.min_watch_seconds < 0:
            raise StudyError("attention_checks and min_watch_seconds must be >= 0")

    @property
    def page_title(self) -> str:
        return self.title or "Which motion looks better? A short study"


@dataclass(frozen=True)
class BuiltStudy:
    out: Path
    key: StudyKey
    seconds: float
    """Wall time of the build."""

    @property
    def page(self) -> Path:
        return self.out / RATER_DIR / "index.html"

    @property
    def key_path(self) -> Path:
        return self.out / KEY_FILE


def _token(salt: str, *parts: str) -> str:
    return hashlib.sha256(":".join([salt, *parts]).encode()).hexdigest()[:12]


def clip_metrics(clip: MotionClip, gt: MotionClip) -> dict[str, float | None]:
    """MPJPE against the ground truth (mm), Accel (mm/frame^2) and FS (mm): for the researcher (how the
    preferences relate to the metrics) and for metric-driven simulated raters."""
    j, g = clip.joints.astype(np.float64), gt.joints.astype(np.float64)
    return {
        "MPJPE": mpjpe(j, g),
        "Accel": accel(j) if len(j) >= 3 else None,
        "FS": foot_skating(j) if len(j) >= 2 else None,
    }


def _prepare_out(out: Path) -> None:
    """A fresh study folder, or a rebuild of one that has no collected responses yet."""
    responses = out / RESPONSES_DIR
    if responses.is_dir() and any(responses.glob("*.csv")):
        raise StudyError(
            f"{out}: responses were already collected for the study built here ({responses}); "
            "build into a new folder (a rebuild changes the key the responses refer to)"
        )
    if out.exists() and any(out.iterdir()) and not (out / KEY_FILE).is_file():
        raise StudyError(f"{out}: exists and is not a study folder; choose an empty or new folder")
    shutil.rmtree(out / RATER_DIR, ignore_errors=True)
    (out / RATER_DIR / "clips").mkdir(parents=True)
    responses.mkdir(exist_ok=True)


def build_study(
    out: str | Path,
    examples: Sequence[Example],
    sources: Sequence[Source],
    config: StudyConfig = StudyConfig(),
    progress: bool = True,
) -> BuiltStudy:
    """Render every source's motion for every example, plan the questions and write the study folder.

    ``sources`` are compared in every unordered pair; list EgoEgo first (the analysis reports each
    pair's preference for its first source). The ground truth must be one of them when attention
    checks are asked for (the corrupted copy is made from each example's ground truth).
    """
    t0 = time.perf_counter()
    out = Path(out)
    names = [s.name for s in sources]
    if len(set(names)) != len(names) or len(names) < 2:
        raise StudyError(f"need at least two sources with distinct names, got {names}")
    if ATTENTION_SOURCE in names:
        raise StudyError(f"{ATTENTION_SOURCE!r} is reserved for attention checks")
    if config.attention_checks and GROUND_TRUTH not in names:
        raise StudyError(f"attention checks compare against the ground truth: add a {GROUND_TRUTH!r} source")
    if not examples:
        raise StudyError("no examples")
    if config.study == 1 and any(ex.video is None for ex in examples):
        raise StudyError("study 1 shows the ego video: every example needs one (use ares_examples)")
    ids = [ex.example_id for ex in examples]
    if len(set(ids)) != len(ids):
        raise StudyError(f"example ids must be unique, got {ids}")
    identity = {
        "study": config.study,
        "seed": config.seed,
        "sources": [s.info() for s in sources],
        "examples": [ex.origin for ex in examples],
        "attention_checks": config.attention_checks,
    }
    digest = hashlib.sha256(json.dumps(identity, sort_keys=True).encode()).hexdigest()
    study_id, salt = f"study{config.study}-{digest[:10]}", digest[10:30]
    rng = np.random.default_rng(config.seed)
    attention = [ids[i % len(ids)] for i in rng.permutation(max(len(ids), config.attention_checks))][
        : config.attention_checks
    ]
    _prepare_out(out)
    rater = out / RATER_DIR
    style = config.style

    def clip_name(example_id: str, source: str) -> str:
        return f"clips/{_token(salt, example_id, source)}.mp4"

    videos: dict[str, str] = {}
    example_info = []
    for k, ex in enumerate(
        tqdm(examples, desc="rendering study clips", unit="example", disable=not progress)
    ):
        motions = {s.name: check_motion(s, ex, s.motion(ex)) for s in sources}
        if ex.example_id in attention:
            motions[ATTENTION_SOURCE] = corrupt_motion(ex.clip, seed=config.seed * 1000 + k)
        ordered = [ex.clip, *motions.values()]  # the ground truth first: it sets the viewing side
        camera = fit_camera(ordered, style)
        renderer = SkeletonRenderer(camera, style, floor_extent(ordered))
        for name, clip in motions.items():
            render_clip(renderer, clip, rater / clip_name(ex.example_id, name))
        if ex.video is not None:
            videos[ex.example_id] = f"videos/{_token(salt, ex.example_id, 'ego')}.mp4"
            a, b = ex.frames if ex.frames[1] > ex.frames[0] else (0, ex.num_frames)
            trim_video(ex.video, rater / videos[ex.example_id], a, b, style.stride, style.crf)
        example_info.append(
            {
                "example_id": ex.example_id,
                "origin": ex.origin,
                "frames": ex.num_frames,
                "seconds": ex.clip.seconds,
                "video": str(ex.video) if ex.video else None,
                "camera": camera.to_json(),
                "metrics": {n: clip_metrics(c, ex.clip) for n, c in motions.items()},
            }
        )
    questions = plan_questions(ids, names, attention, clip_name, rng, videos if config.study == 1 else None)
    from egoego_lib.train.provenance import git_state  # (imports torch: only when a study is built)

    key = StudyKey(
        study_id=study_id,
        study=config.study,
        prompt=PROMPTS[config.study],
        sources=[s.info() for s in sources],
        examples=example_info,
        questions=questions,
        config=asdict(config),
        provenance={**git_state(), "created": time.strftime("%Y-%m-%dT%H:%M:%S%z")},
    )
    key.save(out / KEY_FILE)
    write_page(rater / "index.html", key, config.page_title, config.min_watch_seconds)
    (out / "README.md").write_text(_readme(key, out))
    return BuiltStudy(out=out, key=key, seconds=time.perf_counter() - t0)


def _readme(key: StudyKey, out: Path) -> str:
    stand_ins = key.stand_ins
    lines = [
        f"# Human perceptual study {key.study_id} (EgoEgo paper Sec. 4.6, study {key.study})",
        "",
        f"{len(key.examples)} examples, sources {', '.join(key.source_names)}; "
        f"{sum(not q.attention for q in key.questions)} pairwise questions and "
        f'{sum(q.attention for q in key.questions)} attention checks. Prompt: "{key.prompt}"',
        "",
    ]
    if stand_ins:
        lines += [
            "**Stand-ins** (not the paper's methods):",
            *[f"- {n}: {w}" for n, w in stand_ins.items()],
            "",
        ]
    lines += [
        "## Running it",
        "",
        f"- Give raters the folder `{RATER_DIR}/` (never `{KEY_FILE}`); they open `{RATER_DIR}/index.html` in a",
        "  browser (works offline, from disk), answer, and send back the downloaded CSV.",
        f"- Or serve it on this machine: `egoego study serve {out}` (127.0.0.1 only); answers are then also",
        f"  saved under `{RESPONSES_DIR}/`.",
        f"- Analyze: `egoego study analyze {RESPONSES_DIR}/*.csv --key {out / KEY_FILE} --json analysis.json`.",
        "",
    ]
    return "\n".join(lines)
