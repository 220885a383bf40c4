"""``egoego study build | analyze | serve | simulate``: thin commands over the study library, and the
profile defaults they share with notebooks/70_human_study."""

from __future__ import annotations

import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

import tyro

from egoego_lib.atomic import dumps_strict, write_json_atomic
from egoego_lib.errors import check_writable_file
from egoego_lib.paths import resolve
from egoego_lib.study.analysis import AnalysisOptions, analyze, summary_markdown
from egoego_lib.study.build import KEY_FILE, BuiltStudy, StudyConfig, build_study
from egoego_lib.study.design import StudyError, StudyKey, StudyNumber
from egoego_lib.study.render import RenderStyle
from egoego_lib.train.command import RUNS

VIDEO_RUN_KINDS: tuple[str, ...] = ("gravitynet", "headnet", "diffusion", "posereg", "kinpoly_of")
"""Runs of study 1's video methods, in ``PipelineModels.load``'s order."""
RUN_KINDS: tuple[str, ...] = ("avatarposer", "kinpoly_head", *VIDEO_RUN_KINDS)
"""Every run ``--runs KIND=DIR`` may name."""

Profile = Literal["tiny", "full"]


@dataclass(frozen=True)
class ProfileDefaults:
    """Where a profile's examples come from and how big its study is."""

    data: str | None
    """Study 2: folder of native clips; study 1: ARES dataset folder (None: must be given)."""
    examples: int
    seconds: float
    min_seconds: float
    attention_checks: int
    style: RenderStyle


def profile_defaults(study: StudyNumber, profile: Profile) -> ProfileDefaults:
    """``tiny``: data_tiny's 4 held-out clips (study 2) or ARES-tiny (study 1: the dataset of notebooks 10
    to 60, from the shared cache, built if missing) cut into 2 s examples (6 of them for study 2: all there are), 2 attention checks, 320x240 clips.
    ``full``: the paper's 10 examples of 4 s, 4 attention checks, 384x288 clips, your data."""
    if profile == "full":
        return ProfileDefaults(None, 10, 4.0, 2.0, 4, RenderStyle())
    data = "data_tiny" if study == 2 else None  # study 1: ARES-tiny, resolved by build_default_study
    return ProfileDefaults(data, 10, 2.0, 1.0, 2, RenderStyle(width=320, height=240))


def build_default_study(
    out: str | Path,
    study: StudyNumber = 2,
    profile: Profile = "tiny",
    data: str | Path | None = None,
    split: str = "test",
    examples: int | None = None,
    seconds: float | None = None,
    attention_checks: int | None = None,
    min_watch_seconds: float = 3.0,
    seed: int = 0,
    stand_ins: bool = False,
    run_dirs: Mapping[str, str | Path] | None = None,
    run_root: str | Path = RUNS,
    progress: bool = True,
) -> BuiltStudy:
    """The study of the paper's design with this library's models: examples of the profile's data, the
    study's sources (see :mod:`egoego_lib.study.sources`), rendered and written to ``out``."""
    from egoego_lib.eval.pipeline import PipelineModels
    from egoego_lib.study.sources import (
        ares_examples,
        heldout_examples,
        study1_sources,
        study1_video_methods,
        study2_sources,
    )

    d = profile_defaults(study, profile)
    data = data if data is not None else d.data
    r = dict(run_dirs or {})
    for kind, folder in r.items():
        if not resolve(folder).is_dir():
            raise StudyError(f"--runs {kind}={folder}: no such run folder")
    if data is None and study == 1 and profile == "tiny":
        from egoego_lib.train.config import STAGE1_EVAL

        data = STAGE1_EVAL.ensure(progress=progress)  # ARES-tiny (the shared cache of notebooks 10-60)
    if data is None:
        raise StudyError(
            f"the {profile} profile needs --data (study 2: native clips with a split; study 1: an ARES dataset)"
        )
    if not resolve(data).exists():  # before any run is loaded (or trained on first use)
        raise StudyError(
            f"--data {data}: no such file or folder; give the clips (study 2) or the ARES dataset (study 1)"
        )
    count, secs = examples or d.examples, seconds or d.seconds
    if study == 2:
        sources = study2_sources(profile, run_dirs, run_root, seed=seed)
        chosen = heldout_examples(data, split, count, secs, min(d.min_seconds, secs), seed)  # type: ignore[arg-type]
    else:
        video = None
        if not stand_ins:
            if profile == "full" and not all(k in (run_dirs or {}) for k in VIDEO_RUN_KINDS):
                raise StudyError(f"study 1, full profile: give --runs for {', '.join(VIDEO_RUN_KINDS)}")
            video = study1_video_methods(PipelineModels.load(*(r.get(k) for k in VIDEO_RUN_KINDS)), seed=seed)
        sources = study1_sources(video, stand_ins, profile, run_dirs, run_root, seed=seed)
        chosen = ares_examples(data, split, count, secs, min(d.min_seconds, secs), seed)
    config = StudyConfig(
        study=study,
        attention_checks=d.attention_checks if attention_checks is None else attention_checks,
        min_watch_seconds=min_watch_seconds,
        seed=seed,
        style=d.style,
    )
    return build_study(resolve(out), chosen, sources, config, progress=progress)


def _parse_runs(runs: list[str] | None) -> dict[str, str]:
    out = {}
    for item in runs or []:
        kind, sep, folder = item.partition("=")
        if not sep or kind not in RUN_KINDS:
            raise StudyError(f"--runs {item!r}: use KIND=DIR with KIND one of {', '.join(RUN_KINDS)}")
        out[kind] = folder
    return out


def study_build_command(
    out: Path,
    study: Literal[1, 2] = 2,
    profile: Profile = "tiny",
    data: Path | None = None,
    split: str = "test",
    examples: int | None = None,
    seconds: float | None = None,
    attention_checks: int | None = None,
    min_watch_seconds: float = 3.0,
    seed: int = 0,
    stand_ins: bool = False,
    runs: list[str] | None = None,
    run_root: Path = RUNS,
) -> int:
    """Build a human perceptual study (paper Sec. 4.6): the rater page, the clips and the question key.

    Args:
        out: Study folder: rater/index.html + rater/clips (give rater/ to raters), key.json, responses/.
        study: 1: from ego video ("which is more plausible?"); 2: from head pose ("more natural and realistic?").
        profile: tiny (data_tiny / the tiny ARES set, 2 s examples, cached tiny models) or full (your data and runs).
        data: Study 2: folder of native clips with split.json; study 1: an ARES dataset folder.
        split: Which split the examples come from (held out from training).
        examples: Number of examples (paper 10; fewer if the data has fewer).
        seconds: Length of each example.
        attention_checks: Ground truth vs corrupted ground truth questions (expected answer in the key).
        min_watch_seconds: The answer buttons are enabled this long after a question appears.
        seed: Seed of the sides, the question order, the attention examples and the EgoEgo samples.
        stand_ins: Study 1 only: instead of the video methods (EgoEgo from video, PoseReg, Kinpoly-OF), stage-2
            models on the ground-truth head, labelled as stand-ins in the key (quick; no SLAM).
        runs: Trained runs as KIND=DIR (study 2: diffusion, avatarposer, kinpoly_head; study 1: gravitynet,
            headnet, diffusion, posereg, kinpoly_of); tiny default: the run cache (trained on first use).
        run_root: The run cache of the tiny profile.
    """
    try:
        built = build_default_study(
            out,
            study,
            profile,
            data,
            split,
            examples,
            seconds,
            attention_checks,
            min_watch_seconds,
            seed,
            stand_ins,
            _parse_runs(runs),
            run_root,
        )
    except StudyError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    key = built.key
    summary = {
        "study_id": key.study_id,
        "page": str(built.page),
        "key": str(built.key_path),
        "examples": len(key.examples),
        "questions": sum(not q.attention for q in key.questions),
        "attention_checks": sum(q.attention for q in key.questions),
        "stand_ins": key.stand_ins,
        "seconds": round(built.seconds, 1),
    }
    print(dumps_strict(summary, indent=1))
    return 0


def find_key(responses: list[Path]) -> Path:
    """The key.json beside the response files or one folder up (a study folder's responses/)."""
    for r in responses:
        for folder in (r.parent, r.parent.parent):
            if (folder / KEY_FILE).is_file():
                return folder / KEY_FILE
    raise StudyError(f"no {KEY_FILE} next to the responses or one folder up; pass --key STUDY_DIR/{KEY_FILE}")


def study_analyze_command(
    responses: Annotated[list[Path], tyro.conf.Positional],
    json: Path,
    key: Path | None = None,
    markdown: Path | None = None,
    chart: Path | None = None,
    max_attention_failures: int = 0,
    min_attention_answered: int = 1,
    bootstrap: int = 1000,
    seed: int = 0,
    strict: bool = False,
) -> int:
    """Analyze response CSVs: preferences per pair (Wilson CI, exact binomial p), Bradley-Terry strengths,
    Fleiss' kappa, attention screening, and the paper's numbers beside ours. Bad rows are listed by line.

    Args:
        responses: Response CSV files (rater_id,study,question_id,example_id,source_left,source_right,choice).
        json: Where to write the full result (JSON).
        key: The study's key.json (default: next to the responses or one folder up).
        markdown: Also write the printed summary here.
        chart: Also write the human-study chart (ours beside the paper's layout) as PNG or PDF.
        max_attention_failures: Drop raters who failed more attention checks than this.
        min_attention_answered: Drop raters who answered fewer attention checks than this.
        bootstrap: Bootstrap resamples for the intervals (0 = none).
        seed: Seed of the bootstrap.
        strict: Exit with status 1 if any row had a problem (default: report and leave it out).
    """
    if not responses:
        print("error: give one or more response CSV files", file=sys.stderr)
        return 2
    try:
        study_key = StudyKey.load(key or find_key(responses))
    except StudyError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    missing = [str(p) for p in responses if not p.is_file()]
    if missing:
        print(f"error: response files not found: {', '.join(missing)}", file=sys.stderr)
        return 2
    for path, option in ((json, "--json"), (markdown, "--markdown"), (chart, "--chart")):
        if path is not None:
            check_writable_file(path, option)
    options = AnalysisOptions(max_attention_failures, min_attention_answered, bootstrap, seed=seed)
    result = analyze(responses, study_key, options)
    for issue in result["issues"]:
        print(f"{issue['file']}:{issue['line']}: {issue['kind']}: {issue['message']}", file=sys.stderr)
    counts = result["counts"]
    if not counts["judgments"]:
        print(
            f"error: no judgments to analyze ({counts['rows_read']} rows read, {counts['rows_counted']} counted, "
            f"{counts['raters_kept']} of {counts['raters']} raters kept): fix the rows listed above or collect "
            f"answers first; nothing written",
            file=sys.stderr,
        )
        return 2
    write_json_atomic(json, result)
    text = summary_markdown(result)
    print(text)
    if markdown:
        markdown.write_text(text)
    if chart:
        from egoego_lib.study.charts import results_figure

        results_figure({study_key.study: result}).savefig(chart, dpi=120)
    if strict and result["issues"]:
        print(
            f"error: {len(result['issues'])} problems in the responses (above): fix them, or run without --strict",
            file=sys.stderr,
        )
        return 1
    return 0


def study_serve_command(
    study_dir: Annotated[Path, tyro.conf.Positional], port: int = 8000, host: str = "127.0.0.1"
) -> int:
    """Serve a study folder to raters on this machine (loopback only) and save their answers in responses/.

    Args:
        study_dir: A folder written by `egoego study build`.
        port: TCP port (0 = any free one).
        host: A loopback address (127.0.0.1 or ::1); others are refused.
    """
    from egoego_lib.study.server import StudyServer

    try:
        server = StudyServer(study_dir, host, port)
    except (StudyError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"serving {study_dir} at {server.url} (answers are saved in {server.responses}); Ctrl-C stops")
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()
    return 0


def study_simulate_command(
    study_dir: Annotated[Path, tyro.conf.Positional],
    out: Path,
    raters: int = 20,
    seed: int = 0,
    lapse: float = 0.04,
    inattentive: float = 0.1,
) -> int:
    """Write the answers of a SIMULATED rater panel (rater ids sim-..) for a built study, to exercise the
    analysis; latent qualities reproduce the paper's reported preferences (egoego_lib.study.simulate).

    Args:
        study_dir: A folder written by `egoego study build`.
        out: The response CSV to write.
        raters: Simulated raters (the paper: 20 per question).
        seed: Seed of the simulation.
        lapse: Probability that an attentive simulated rater answers at random.
        inattentive: Share of simulated raters who answer everything at random.
    """
    from egoego_lib.study.simulate import RaterModel, paper_qualities, simulate_panel, write_responses_csv

    key = StudyKey.load(study_dir / KEY_FILE)
    qualities = paper_qualities(key.study)
    model = RaterModel(
        {s: qualities.get(s, 0.0) for s in key.source_names}, lapse=lapse, inattentive=inattentive
    )
    panel = simulate_panel(key, model, raters, seed)
    write_responses_csv(panel.rows, out)
    print(dumps_strict({"written": str(out), **panel.describe(), "expected_shares": panel.truth}, indent=1))
    return 0
