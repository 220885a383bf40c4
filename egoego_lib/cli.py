"""``egoego`` command line: thin wrappers over library functions (tyro builds the CLI from signatures)."""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Literal

import tyro

from egoego_lib.atomic import dumps_strict
from egoego_lib.errors import EXIT_USER_ERROR, UserError, check_writable_dir, describe_os_error
from egoego_lib.eval.pipeline import evaluate_pipeline_command
from egoego_lib.eval.stage1 import evaluate_stage1_command
from egoego_lib.eval.stage2 import evaluate_stage2_command
from egoego_lib.export import export_command
from egoego_lib.infer import infer_command
from egoego_lib.motion.importer import (
    UNSPECIFIED_LICENCE,
    ImportOptions,
    import_sources,
    read_index,
    summarize_index,
)
from egoego_lib.pipeline.infer import body_command
from egoego_lib.pipeline.stage1 import head_command
from egoego_lib.slam.command import slam_command
from egoego_lib.study.command import (
    study_analyze_command,
    study_build_command,
    study_serve_command,
    study_simulate_command,
)
from egoego_lib.synth.generator import synth_command
from egoego_lib.synth.long_walk import long_walk_command
from egoego_lib.train.command import train_command


def import_cmd(
    sources: Annotated[list[Path], tyro.conf.Positional],
    out: Path,
    licence: str = UNSPECIFIED_LICENCE,
    smplx_models: Path | None = None,
    fps: float = 30.0,
    joint_map: Path | None = None,
    strict_qa: bool = False,
    test_subjects: list[str] | None = None,
    split: Literal["egoego"] | None = None,
) -> int:
    """Import motion capture (BVH of any rig, CMU ASF/AMC, DeepMimic JSON, AMASS npz, native npz; files or
    folders) as native clips on the canonical SMPL-22 body.

    Args:
        sources: Files or folders (searched recursively), any mix of formats.
        out: Output folder: one .npz per clip plus index.jsonl.
        licence: Licence recorded for every imported clip.
        smplx_models: Optional SMPL-H model folder (AMASS: scale the root by the subject's leg length).
        fps: Output frame rate.
        joint_map: YAML file 'source joint: smpl joint' for a BVH/ASF skeleton that is not recognised
            (the error for an unknown skeleton prints the map it needs).
        strict_qa: Fail clips whose QA is implausible instead of importing them with a warning.
        test_subjects: CMU subjects to hold out: also write OUT/split.json (train = every other clip).
        split: Also write OUT/split.json by AMASS dataset folder: egoego (the release's HuMoR-based split:
            train CMU, KIT, ACCAD, ...; test MPI_HDM05, SFU, MPI_mosh, Transitions_mocap, HumanEva). Give the
            AMASS root folder, so that each clip's first folder is its dataset.
    """
    if split and test_subjects:
        raise UserError("--split and --test-subjects both write split.json", "give one of them")
    missing = [str(p) for p in sources if not p.exists()]
    if missing:
        raise UserError(
            f"not found: {', '.join(missing)}", "check the paths of the files or folders to import"
        )
    existed = out.exists()
    check_writable_dir(out)
    options = ImportOptions(
        fps=fps, licence=licence, smplx_models=smplx_models, joint_map=joint_map, strict_qa=strict_qa
    )
    report = import_sources(sources, out, options, test_subjects=tuple(test_subjects or ()), split=split)
    if not report.imported and not existed and out.is_dir() and not any(out.iterdir()):
        out.rmdir()  # made by this call for nothing
    if not report.imported and report.failed:
        for _path, why in report.failed:
            print(f"FAILED: {why}", file=sys.stderr)
        raise UserError(
            f"nothing imported: all {len(report.failed)} files failed (above)",
            "fix or leave out those files; nothing was written",
        )
    if not report.imported and not report.skipped:
        raise UserError(
            f"no motion files in {', '.join(map(str, sources))}", "give BVH, ASF/AMC, JSON or npz files"
        )
    for _path, why in report.skipped:
        print(f"skipped: {why}", file=sys.stderr)
    for _path, why in report.failed:
        print(f"FAILED: {why}", file=sys.stderr)
    for row in report.warned:
        print(
            f"QA warning: {row['name']} ({row['source']}): {'; '.join(row['qa_warnings'])}", file=sys.stderr
        )
    summary = summarize_index(
        [r for r in read_index(out / "index.jsonl") if r["name"] in {i["name"] for i in report.imported}]
    )
    folders: dict[str, int] = {}
    for r in report.imported:
        folders[r.get("folder", "")] = folders.get(r.get("folder", ""), 0) + 1
    print(
        dumps_strict(
            {
                "imported": len(report.imported),
                "failed": len(report.failed),
                "skipped": len(report.skipped),
                "qa_warnings": len(report.warned),
                "by_folder": folders,
                "qa": summary,
            },
            indent=2,
        )
    )
    return 0 if report.ok else 1


def reproduce_cmd(profile: Literal["tiny", "full"] = "tiny", only: list[str] | None = None) -> int:
    """Run every notebook in order with papermill (parameters from configs/<profile>/); executed notebooks
    and summary.<profile>.{md,json} (status, minutes, images, key figures, provenance per notebook) under
    outputs/notebooks/, the five tables under outputs/tables/, each notebook's figures (PNG, PDF) in its
    out_dir, and a browsable offline report in outputs/report/index.html. Stops at the first failing
    notebook and names it and its cell; a notebook missing a figure it declares is reported failed.

    Args:
        profile: tiny (minutes on 2 CPU cores) or full (your datasets, paper-size models).
        only: Run only notebooks whose name starts with one of these prefixes (e.g. 00 10).
    """
    from egoego_lib.workbook import run_notebooks

    runs = run_notebooks(profile, only)
    for r in runs:
        print(f"{r.status:6s} {r.seconds:7.1f} s  {r.notebook}  {r.error}")
    return 0 if runs and all(r.status == "ok" for r in runs) else 1


def rehearse_cmd(only: list[str] | None = None, skip_prepare: bool = False) -> int:
    """Rehearse the full profile end to end on this machine (configs/rehearsal/, about 15 minutes on 2 CPU
    cores): data_tiny written as an AMASS download and imported with --split egoego, the ARES dataset made by
    sharded egoego synth runs, every model trained with the paper preset under torchrun (a few steps), then
    every notebook with profile full. Everything goes under outputs/rehearsal/; the wall time of each step
    and notebook is in outputs/rehearsal/rehearsal.md.

    Args:
        only: Run only the notebooks whose name starts with one of these prefixes (after the preparation).
        skip_prepare: Reuse the data and runs of an earlier rehearsal (notebooks only).
    """
    from egoego_lib.workbook.rehearsal import rehearse

    try:
        r = rehearse(only=only or (), skip_prepare=skip_prepare)
    except RuntimeError as e:  # a step failed; its output is above and the record is written
        print(f"error: rehearsal failed: {e}", file=sys.stderr)
        return 1
    print(f"rehearsal: {sum(s.seconds for s in r.record if not s.step.startswith(' ')) / 60:.1f} minutes")
    return 0


def report_cmd(profile: Literal["tiny", "full"] = "tiny", out: Path | None = None) -> int:
    """Rebuild the offline HTML report (outputs/report/index.html) from the last `egoego reproduce` run's
    outputs/notebooks/summary.<profile>.json, without running any notebook.

    Args:
        profile: whose summary to read.
        out: report folder (default outputs/report).
    """
    from egoego_lib.paths import OUTPUTS
    from egoego_lib.workbook.report import report_from_summary

    summary = OUTPUTS / "notebooks" / f"summary.{profile}.json"
    if not summary.exists():
        raise UserError(f"{summary}: not found", f"run `egoego reproduce --profile {profile}` first")
    print(report_from_summary(summary, out))
    return 0


COMMANDS: dict[str, Callable[..., object]] = {
    "import": import_cmd,
    "synth": synth_command,
    "long-walk": long_walk_command,
    "slam": slam_command,
    "head": head_command,
    "body": body_command,
    "infer": infer_command,
    "export": export_command,
    "train": train_command,
    "reproduce": reproduce_cmd,
    "rehearse": rehearse_cmd,
    "report": report_cmd,
}
GROUPS: dict[str, dict[str, Callable[..., object]]] = {
    "evaluate": {
        "stage1": evaluate_stage1_command,
        "stage2": evaluate_stage2_command,
        "pipeline": evaluate_pipeline_command,
    },
    "study": {
        "build": study_build_command,
        "analyze": study_analyze_command,
        "serve": study_serve_command,
        "simulate": study_simulate_command,
    },
}
"""Two-word commands (``egoego evaluate stage2 ...``)."""


def _group_help(name: str) -> Callable[[], int]:
    def show() -> int:
        print(f"usage: egoego {name} {{{','.join(GROUPS[name])}}} ...", file=sys.stderr)
        return 2

    show.__doc__ = f"{name.capitalize()}: {', '.join(GROUPS[name])} (see `egoego {name} --help`)."
    return show


def _user_errors() -> tuple[type[BaseException], ...]:
    """The exception types that mean bad input (files, options, runs), not a bug: reported as one
    ``error: ...`` line and exit code 2, never a traceback."""
    from egoego_lib.export.common import ExportError
    from egoego_lib.motion.clip import ClipError
    from egoego_lib.scene.base import SceneError
    from egoego_lib.slam.base import BackendUnavailable, SlamInputError
    from egoego_lib.slam.intrinsics import IntrinsicsError
    from egoego_lib.slam.trajectory import TrajectoryError
    from egoego_lib.study.design import StudyError
    from egoego_lib.synth.dataset import SynthInputError
    from egoego_lib.train.checkpoint import CheckpointError

    return (
        UserError,
        ClipError,
        SceneError,
        SlamInputError,
        BackendUnavailable,
        IntrinsicsError,
        TrajectoryError,
        StudyError,
        SynthInputError,
        CheckpointError,
        ExportError,
    )


def error_line(e: BaseException) -> str:
    """The one line a command prints for a user error: ``error: <what>: <fix>``."""
    text = describe_os_error(e) if isinstance(e, OSError) else str(e) or type(e).__name__
    return "error: " + " ".join(text.split("\n")[0].split())


def main(argv: list[str] | None = None) -> None:
    """Run one command; a user error (:func:`_user_errors`, a file-system error) prints one
    ``error: <what>: <fix>`` line and exits 2."""
    args = sys.argv[1:] if argv is None else list(argv)
    try:
        if args and args[0] in GROUPS:
            rc = tyro.extras.subcommand_cli_from_dict(
                GROUPS[args[0]], args=args[1:], prog=f"egoego {args[0]}"
            )
        else:
            commands = {**COMMANDS, **{g: _group_help(g) for g in GROUPS}}
            rc = tyro.extras.subcommand_cli_from_dict(commands, args=args, prog="egoego")
    except (OSError, *_user_errors()) as e:
        print(error_line(e), file=sys.stderr)
        rc = EXIT_USER_ERROR
    except KeyboardInterrupt:
        print("error: interrupted: rerun the same command to resume where it can", file=sys.stderr)
        rc = 130
    raise SystemExit(rc if isinstance(rc, int) else 0)


if __name__ == "__main__":
    main()
