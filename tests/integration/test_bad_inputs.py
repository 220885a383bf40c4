"""Issue 15's catalogue of bad inputs and faults, kept runnable: one case per row.

Every case runs a command the way a user would (``egoego_lib.cli.main``, in process: the CLI path is what
matters, and one interpreter keeps the whole file to seconds), then checks the exit code, the one
``error: <what>: <fix>`` line (never a traceback) and that nothing half-written or stale is left. Models
are never trained here: the commands fail before they need them, or a stand-in (`_no_models`) shows that
they got that far. ``python -m tests.integration.test_bad_inputs`` prints the catalogue as a table
(case, exit code, message, files left as they should be) for the issue note.
"""

from __future__ import annotations

import contextlib
import io
import json
import re
import shutil
import sys
import traceback
import urllib.error
import urllib.request
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from egoego_lib.cli import main
from egoego_lib.motion.clip import MotionClip
from egoego_lib.paths import DATA_TINY
from egoego_lib.pipeline.stage2 import save_head_track
from egoego_lib.render.io import write_video
from tests.factories import canonical_bvh_text, random_local_rotations


@dataclass
class Outcome:
    rc: int | str
    """Exit code, or ``"traceback"`` when an exception escaped the command."""
    err: str
    out: str

    @property
    def message(self) -> str:
        """The line that says what went wrong: a file's ``FAILED:`` line, else the ``error:`` line."""
        lines = self.err.splitlines()
        for prefix in ("FAILED:", "error:", "Traceback", "warning:", "Resumed"):
            hit = next((ln for ln in lines if ln.startswith(prefix)), None)
            if hit is not None:
                return hit if prefix != "Traceback" else lines[-1]
        return (lines or self.out.splitlines() or [""])[-1]


def run(*argv: str | Path) -> Outcome:
    """``egoego ARGV`` in this process: exit code, stderr, stdout."""
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        try:
            main([str(a) for a in argv])
            rc: int | str = 0
        except SystemExit as e:
            rc = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
        except Exception:
            rc = "traceback"
            err.write(traceback.format_exc())
    return Outcome(rc, err.getvalue(), out.getvalue())


Check = Callable[[], None]
CASES: dict[str, tuple[str, Callable[[Path, pytest.MonkeyPatch], tuple[Outcome, Check]]]] = {}
EXPECT: dict[str, tuple[int | str, str]] = {}
"""Case -> (exit code, regex the stderr must match)."""


def case(row: str, rc: int | str, message: str):
    def register(fn):
        CASES[fn.__name__] = (row, fn)
        EXPECT[fn.__name__] = (rc, message)
        return fn

    return register


def nothing() -> None:
    return None


def files(folder: Path) -> set[str]:
    return {p.name for p in folder.iterdir() if p.is_file()} if folder.is_dir() else set()


# --- inputs ---------------------------------------------------------------------------------------
def bvh_lines(tmp: Path) -> list[str]:
    T = 24
    root = np.stack([np.linspace(0, 1.0, T), np.full(T, 0.95), np.zeros(T)], -1)
    return canonical_bvh_text("cmu_3dsmax", random_local_rotations(T, seed=3), root).splitlines()


def motion_rows(lines: list[str]) -> list[int]:
    start = next(i for i, ln in enumerate(lines) if ln.startswith("Frame Time:")) + 1
    return list(range(start, len(lines)))


def write_lines(path: Path, lines: list[str]) -> Path:
    path.write_text("\n".join(lines) + "\n")
    return path


def textured_video(path: Path, frames: int = 20, size: int = 64, static: bool = False) -> Path:
    rng = np.random.default_rng(0)
    tex = (rng.random((size, size + 2 * frames, 3)) * 255).astype(np.uint8)
    shift = 0 if static else 2
    write_video(path, np.stack([tex[:, shift * t : shift * t + size] for t in range(frames)]))
    return path


def short_clip(folder: Path, frames: int = 10) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    clip = MotionClip.load(DATA_TINY / "clips" / "humanoid3d_walk.npz").slice(0, frames)
    return clip.save(folder / "short.npz")


def study(tmp: Path) -> tuple[Path, object]:
    from tests.unit.test_study_design import toy_key

    key = toy_key()
    folder = tmp / "study"
    (folder / "rater").mkdir(parents=True)
    (folder / "rater" / "index.html").write_text("<html></html>")
    (folder / "responses").mkdir()
    key.save(folder / "key.json")
    return folder, key


def response_lines(key, n: int = 5, study_number: int = 2) -> list[str]:
    from egoego_lib.study.design import CSV_COLUMNS

    qs = [q for q in key.questions if not q.attention][:n]
    rows = [",".join(CSV_COLUMNS)]
    rows += [
        f"r1,{study_number},{q.question_id},{q.example_id},{q.source_left},{q.source_right},left" for q in qs
    ]
    return rows


STUDY_OPTS = ("--min-attention-answered", "0", "--bootstrap", "0")


def _no_models(*args, **kwargs):
    """Stand-in stage-1 models: enough for the flow features; anything further means the command went on."""
    from egoego_lib.models.headnet import HeadNetConfig

    return SimpleNamespace(head=SimpleNamespace(config=HeadNetConfig()))


def _slam_fails(*args, **kwargs):
    from egoego_lib.slam.base import SlamError

    raise SlamError("no initial image pair found (as pycolmap reports for a video without parallax)")


def _too_late(*args, **kwargs):
    raise AssertionError("the command went on to the expensive part before checking its --out")


# --- 1. BVH MOTION lines ---------------------------------------------------------------------------
@case("1 BVH", 2, r"shifted\.bvh: line \d+: frame 5 has \d+ values, expected \d+")
def bvh_shifted_values(tmp, mp):
    """A line 3 values short and a later one 3 long: as one stream of numbers they cancel out."""
    lines = bvh_lines(tmp)
    rows = motion_rows(lines)
    moved = lines[rows[5]].split()
    lines[rows[5]] = " ".join(moved[:-3])
    lines[rows[9]] += " " + " ".join(moved[-3:])
    out = tmp / "clips"
    result = run("import", write_lines(tmp / "shifted.bvh", lines), "--out", out)

    def check():
        assert not out.exists(), f"{out} left behind: {files(out)}"

    return result, check


@case("1 BVH", 1, r"bad\.bvh: line \d+: frame 7 has \d+ values")
def bvh_short_line_in_the_middle(tmp, mp):
    lines = bvh_lines(tmp)
    good = write_lines(tmp / "good.bvh", lines)
    k = motion_rows(lines)[7]
    lines[k] = " ".join(lines[k].split()[:-3])
    out = tmp / "clips"
    result = run("import", good, write_lines(tmp / "bad.bvh", lines), "--out", out)

    def check():
        assert files(out) == {"good.npz", "index.jsonl"}
        assert [json.loads(r)["name"] for r in (out / "index.jsonl").read_text().splitlines()] == ["good"]

    return result, check


@case("1 BVH", 2, r"long\.bvh: line \d+: frame 7 has \d+ values, expected")
def bvh_long_line_in_the_middle(tmp, mp):
    lines = bvh_lines(tmp)
    k = motion_rows(lines)[7]
    lines[k] += " 0 0"
    result = run("import", write_lines(tmp / "long.bvh", lines), "--out", tmp / "clips")
    return result, lambda: None if not (tmp / "clips").exists() else pytest.fail("output folder left")


# --- 2. infer into a reused --out ------------------------------------------------------------------
def _fake_run(fail_at: str | None = None):
    """``egoego_lib.infer._run`` without models: writes each stage's files as the real one names them."""

    def fake(video, out, intrinsics, fov, lens, o, models, runs, slam_cache, report, stage):
        with stage("stage1"):
            np.savez(out / "head.npz", p=np.zeros((4, 3)))
            report.files["head"] = out / "head.npz"
            (out / "head.json").write_text("{}")
            report.files["head_summary"] = out / "head.json"
        with stage("diffusion"):
            if fail_at == "diffusion":
                raise ValueError("the head track has 4 frames, the model needs 8 (simulated)")
            np.savez(out / "body.npz", joints=np.zeros((o.samples, 4, 22, 3)))
            report.files["body"] = out / "body.npz"
            for i in range(o.samples):
                np.savez(out / f"body_sample{i}.npz", joints=np.zeros((4, 22, 3)))
                report.files[f"sample{i}"] = out / f"body_sample{i}.npz"

    return fake


def _after_a_three_sample_run(tmp, mp):
    """``(out, infer module)`` after a good 3-sample ``infer`` of a.mp4 into ``out`` (stand-in models);
    b.mp4 is there for the next run."""
    from egoego_lib import infer as infer_mod

    out = tmp / "out"
    (tmp / "a.mp4").write_bytes(b"")  # never decoded: the stand-in _run writes the files
    (tmp / "b.mp4").write_bytes(b"")
    mp.setattr(infer_mod, "_run", _fake_run())
    first = run("infer", tmp / "a.mp4", "--out", out, "--samples", "3", "--no-progress")
    assert first.rc == 0 and "body_sample2.npz" in files(out), first.err
    return out, infer_mod


@case("2 infer --out reuse", 0, r"body_sample0\.\.0\.npz")
def infer_reused_out_keeps_only_this_run(tmp, mp):
    out, _ = _after_a_three_sample_run(tmp, mp)
    result = run("infer", tmp / "b.mp4", "--out", out, "--samples", "1", "--no-progress")
    result.err += result.out

    def check():
        assert files(out) == {"head.npz", "head.json", "body.npz", "body_sample0.npz", "summary.json"}
        summary = json.loads((out / "summary.json").read_text())
        assert sorted(Path(p).name for p in summary["files"].values()) == sorted(files(out))
        assert not [p for p in out.iterdir() if p.name.startswith(".")], "staging folder left"

    return result, check


@case("2 infer --out reuse", 2, r"error: diffusion: .*simulated")
def infer_failed_run_lists_only_its_files(tmp, mp):
    out, infer_mod = _after_a_three_sample_run(tmp, mp)
    mp.setattr(infer_mod, "_run", _fake_run(fail_at="diffusion"))
    result = run("infer", tmp / "b.mp4", "--out", out, "--samples", "1", "--no-progress")

    def check():
        assert f"kept in {out}: head.json, head.npz, summary.json" in result.err.splitlines()
        assert files(out) == {"head.npz", "head.json", "summary.json"}
        assert json.loads((out / "summary.json").read_text())["error"]["stage"] == "diffusion"

    return result, check


# --- 3. user errors that raised tracebacks ---------------------------------------------------------
@case("3 tracebacks", 2, r"^error: --out \S+: is a file, not a folder: ")
def import_out_is_a_file(tmp, mp):
    bvh = write_lines(tmp / "good.bvh", bvh_lines(tmp))
    (tmp / "taken").write_text("mine")
    result = run("import", bvh, "--out", tmp / "taken")
    return result, lambda: None if (tmp / "taken").read_text() == "mine" else pytest.fail("file overwritten")


@case("3 tracebacks", 2, r"^error: --out /sys/egoego-test: cannot write here .*: choose another folder")
def import_out_unwritable(tmp, mp):
    result = run("import", write_lines(tmp / "good.bvh", bvh_lines(tmp)), "--out", "/sys/egoego-test")
    return result, nothing


@case("3 tracebacks", 2, r"^error: --out \S+t\.npz: cannot write here .*: choose another path")
def slam_out_unwritable_fails_before_slam(tmp, mp):
    from egoego_lib.slam import command as slam_mod

    (tmp / "file").write_text("")
    mp.setattr(slam_mod, "run_slam", _too_late)
    result = run("slam", textured_video(tmp / "v.mp4"), "--out", tmp / "file" / "t.npz", "--fov", "70")
    return result, nothing


@case("3 tracebacks", 2, r"^error: --out \S+h\.npz: cannot write here .*: choose another path")
def head_out_unwritable_fails_before_slam(tmp, mp):
    from egoego_lib.pipeline import stage1 as stage1_mod

    (tmp / "file").write_text("")
    mp.setattr(stage1_mod, "default_models", _too_late)
    mp.setattr(stage1_mod, "run_slam", _too_late)
    result = run("head", textured_video(tmp / "v.mp4"), "--out", tmp / "file" / "h.npz", "--fov", "70")
    return result, nothing


@case("3 tracebacks", 2, r"^error: \S+short\.npz: motion too short .* pass --skip-short")
def synth_clip_too_short(tmp, mp):
    motions = short_clip(tmp / "motions").parent
    result = run("synth", "--motions", motions, "--out", tmp / "ds", "--scenes", "1", "--no-progress")
    return result, lambda: None if not (tmp / "ds").exists() else pytest.fail(f"left {files(tmp / 'ds')}")


@case("3 tracebacks", 2, r"^error: \S+nowhere: motions folder not found")
def synth_missing_motions(tmp, mp):
    result = run("synth", "--motions", tmp / "nowhere", "--out", tmp / "ds", "--no-progress")
    return result, lambda: None if not (tmp / "ds").exists() else pytest.fail("output folder left")


def _long_motions(tmp: Path) -> Path:
    folder = tmp / "motions"
    folder.mkdir()
    shutil.copy(DATA_TINY / "clips" / "humanoid3d_walk.npz", folder / "walk.npz")
    return folder


@case("3 tracebacks", 2, r"^error: no scenes: give --scenes")
def synth_zero_scenes(tmp, mp):
    result = run(
        "synth", "--motions", _long_motions(tmp), "--out", tmp / "ds", "--scenes", "0", "--no-progress"
    )
    return result, lambda: None if not (tmp / "ds").exists() else pytest.fail("output folder left")


@case("3 tracebacks", 2, r"^error: \S+dataset\.json: this folder was generated with a different format")
def synth_changed_config(tmp, mp):
    (tmp / "ds").mkdir()
    (tmp / "ds" / "dataset.json").write_text('{"format": "an older one"}\n')
    result = run(
        "synth", "--motions", _long_motions(tmp), "--out", tmp / "ds", "--scenes", "1", "--no-progress"
    )

    def check():
        assert files(tmp / "ds") == {"dataset.json"} and not (tmp / "ds" / "sequences").exists()
        assert json.loads((tmp / "ds" / "dataset.json").read_text()) == {"format": "an older one"}

    return result, check


@case("3 tracebacks", 2, r"^error: --out \S+: is a file, not a folder")
def synth_out_is_a_file(tmp, mp):
    (tmp / "ds").write_text("mine")
    result = run(
        "synth", "--motions", _long_motions(tmp), "--out", tmp / "ds", "--scenes", "1", "--no-progress"
    )
    return result, lambda: None if (tmp / "ds").read_text() == "mine" else pytest.fail("file overwritten")


# data_tiny's clips and a small pool: the profile's real-SLAM tracks would synthesize and map ARES-tiny first
DATA_TINY_TRAIN = f"{Path(__file__).resolve().parents[2] / 'data_tiny'}:train"
GRAVITY = ("train", "gravitynet", "--data", DATA_TINY_TRAIN, "--pool", "64", "--batch-size", "2")


@pytest.fixture(scope="module")
def one_step_run(tmp_path_factory) -> Path:
    """A GravityNet run of one step (the cheapest model to train through the CLI)."""
    out = tmp_path_factory.mktemp("train") / "run"
    result = run(*GRAVITY, "--out", out, "--steps", "1", "--no-progress")
    assert result.rc == 0, result.err
    return out


def _copy_run(tmp: Path) -> Path:
    out = tmp / "run"
    shutil.copytree(RUN_SOURCE["path"], out)
    return out


RUN_SOURCE: dict[str, Path] = {}


@case("3 tracebacks", 2, r"^error: \S+last\.pt: (unreadable checkpoint|not an egoego_lib checkpoint)")
def train_corrupt_checkpoint(tmp, mp):
    out = _copy_run(tmp)
    (out / "last.pt").write_bytes(b"\x00garbage" * 10)
    result = run(*GRAVITY, "--out", out, "--steps", "2", "--no-progress")
    return result, lambda: None if (out / "last.pt").read_bytes() == b"\x00garbage" * 10 else pytest.fail()


@case("3 tracebacks", 2, r"^error: \S+last\.pt: belongs to a run with a different config \(fields \['lr'\]\)")
def train_different_config(tmp, mp):
    out = _copy_run(tmp)
    before = (out / "last.pt").read_bytes()
    result = run(*GRAVITY, "--out", out, "--steps", "2", "--lr", "0.5")
    return (
        result,
        lambda: None if (out / "last.pt").read_bytes() == before else pytest.fail("checkpoint changed"),
    )


@case("3 tracebacks", 2, r"^error: \S+key\.json: unreadable study key")
def study_unreadable_key(tmp, mp):
    folder, key = study(tmp)
    (folder / "key.json").write_bytes(b"\xff\xfe not json")
    csv = write_lines(folder / "responses" / "a.csv", response_lines(key))
    result = run("study", "analyze", csv, "--json", tmp / "r.json", *STUDY_OPTS)
    return result, lambda: None if not (tmp / "r.json").exists() else pytest.fail("result written")


@case("3 tracebacks", 2, r"^error: --json \S+r\.json: cannot write here")
def study_json_under_a_file(tmp, mp):
    folder, key = study(tmp)
    csv = write_lines(folder / "responses" / "a.csv", response_lines(key))
    (tmp / "file").write_text("")
    result = run("study", "analyze", csv, "--json", tmp / "file" / "r.json", *STUDY_OPTS)
    return result, nothing


# --- 4. no motion: no invented walk ---------------------------------------------------------------
def _videos(tmp: Path) -> dict[str, Path]:
    rng = np.random.default_rng(1)
    return {
        "static": textured_video(tmp / "static.mp4", frames=30, static=True),
        "tiny16": write_video(tmp / "tiny16.mp4", (rng.random((30, 16, 16, 3)) * 255).astype(np.uint8)),
        "two_frames": textured_video(tmp / "two.mp4", frames=2),
    }


def _head_no_motion(video: str, reason: str):
    @case("4 no motion", 2, rf"^error: \S+: no head track: SLAM failed .* {reason}.*--no-strict")
    def fn(tmp, mp):
        from egoego_lib.pipeline import stage1 as stage1_mod

        mp.setattr(stage1_mod, "default_models", _no_models)
        mp.setattr(stage1_mod, "run_slam", _slam_fails)
        out = tmp / "h.npz"
        result = run("head", _videos(tmp)[video], "--out", out, "--fov", "70")
        return result, lambda: None if not out.exists() else pytest.fail("head track written")

    fn.__name__ = f"head_{video}"
    CASES[fn.__name__] = CASES.pop("fn")
    EXPECT[fn.__name__] = EXPECT.pop("fn")


def _infer_no_motion(video: str, reason: str):
    @case("4 no motion", 2, rf"^error: stage1: \S+: no head track: SLAM failed .* {reason}.*--no-strict")
    def fn(tmp, mp):
        from egoego_lib import infer as infer_mod
        from egoego_lib.pipeline import stage1 as stage1_mod

        mp.setattr(
            infer_mod,
            "load_models",
            lambda *a, **k: SimpleNamespace(stage1=_no_models(), runs={}, trained=()),
        )
        mp.setattr(stage1_mod, "run_slam", _slam_fails)
        out = tmp / "out"
        result = run("infer", _videos(tmp)[video], "--out", out, "--fov", "70", "--no-progress")

        def check():
            assert files(out) == {"summary.json"}, files(out)
            assert json.loads((out / "summary.json").read_text())["ok"] is False

        return result, check

    fn.__name__ = f"infer_{video}"
    CASES[fn.__name__] = CASES.pop("fn")
    EXPECT[fn.__name__] = EXPECT.pop("fn")


for _video, _reason in (
    ("static", "consecutive frames barely change"),
    ("tiny16", "16x16 frames are too small"),
    ("two_frames", "only 2 frames"),
):
    _head_no_motion(_video, _reason)
    _infer_no_motion(_video, _reason)


def test_a_moving_video_is_not_refused(tmp_path):
    """The refusal is about the video, not SLAM alone: a panning video keeps its HeadNet-only track."""
    from egoego_lib.pipeline.stage1 import no_motion_reason
    from egoego_lib.render.io import read_video

    assert no_motion_reason(read_video(textured_video(tmp_path / "pan.mp4", frames=12))) is None
    assert no_motion_reason(read_video(textured_video(tmp_path / "still.mp4", frames=12, static=True)))


# --- 5. strict JSON ---------------------------------------------------------------------------------
@case("5 JSON", 0, r"^strict$")
def json_nan_is_null(tmp, mp):
    """head.json's scale is NaN when SLAM failed: every record writer must write null instead."""
    from egoego_lib.atomic import write_json_atomic

    path = write_json_atomic(tmp / "head.json", {"scale_m_per_unit": float("nan"), "up": np.array([np.inf])})

    def strict(text: str) -> str:
        try:
            json.loads(text, parse_constant=lambda c: (_ for _ in ()).throw(ValueError(f"bare {c}")))
        except ValueError as e:
            return f"invalid JSON ({e})"
        return "strict"

    result = Outcome(0, strict(path.read_text()), "")

    def check():
        assert json.loads(path.read_text()) == {"scale_m_per_unit": None, "up": [None]}

    return result, check


# --- 6. wording -----------------------------------------------------------------------------------
BANNER = ("ffmpeg version", "lost power", "configuration:", "allow_pickle", "sampler_steps", "skip_short")


@case("6 wording", 2, r"^error: input: \S+empty\.mp4: empty file \(0 bytes\), not a video: ")
def infer_empty_mp4(tmp, mp):
    (tmp / "empty.mp4").write_bytes(b"")
    return run("infer", tmp / "empty.mp4", "--out", tmp / "out", "--fov", "70", "--no-progress"), nothing


@case(
    "6 wording", 2, r"^error: input: \S+text\.mp4: not a readable video \(ffmpeg: .*Invalid data.*\): check"
)
def infer_text_mp4(tmp, mp):
    (tmp / "text.mp4").write_text("this is not a video\n")
    return run("infer", tmp / "text.mp4", "--out", tmp / "out", "--fov", "70", "--no-progress"), nothing


@case("6 wording", 2, r"junk\.npz: unreadable npz: not a NumPy \.npz archive .*pickled data is never loaded")
def import_garbage_npz(tmp, mp):
    (tmp / "junk.npz").write_bytes(b"\x80\x04 definitely not a zip" * 4)
    result = run("import", tmp / "junk.npz", "--out", tmp / "clips")
    return result, lambda: None if not (tmp / "clips").exists() else pytest.fail("output folder left")


@case("6 wording", 2, r"^error: options: --steps must be >= 1, got 0")
def infer_steps_zero(tmp, mp):
    return run("infer", tmp / "v.mp4", "--out", tmp / "out", "--steps", "0"), nothing


@case("6 wording", 2, r"^error: options: --contact-guidance must be in \[0, 0\.5\], got 0\.9")
def infer_contact_guidance_too_strong(tmp, mp):
    return run("infer", tmp / "v.mp4", "--out", tmp / "out", "--contact-guidance", "0.9"), nothing


@case("6 wording", 2, r"^error: contact guidance strength must be in \[0, 0\.5\], got -1\.0")
def body_contact_guidance_negative(tmp, mp):
    track = save_head_track(tmp / "head.npz", np.zeros((5, 3)), np.broadcast_to(np.eye(3), (5, 3, 3)))

    def no_body() -> None:
        assert not (tmp / "b.npz").exists(), "a body was written"

    return run("body", track, "--out", tmp / "b.npz", "--contact-guidance", "-1", "--no-progress"), no_body


@case("6 wording", 2, r"^error: options: --threads must be >= 1, got 0")
def infer_threads_zero(tmp, mp):
    return run("infer", tmp / "v.mp4", "--out", tmp / "out", "--threads", "0"), nothing


# --- 7. study analyze ------------------------------------------------------------------------------
@case("7 study analyze", 0, r"a\.csv:4: malformed: not UTF-8 text")
def study_bad_byte_keeps_the_other_rows(tmp, mp):
    folder, key = study(tmp)
    lines = response_lines(key)
    path = folder / "responses" / "a.csv"
    path.write_bytes(
        "\n".join(lines).encode().replace(lines[3].encode(), lines[3].encode() + b"\xff") + b"\n"
    )
    result = run("study", "analyze", path, "--json", tmp / "r.json", *STUDY_OPTS)

    def check():
        counts = json.loads((tmp / "r.json").read_text())["counts"]
        assert (counts["rows_read"], counts["rows_counted"]) == (len(lines) - 1, len(lines) - 2)

    return result, check


@case("7 study analyze", 0, r"a\.csv:1: extra_columns: columns notes are not used")
def study_extra_column_keeps_the_rows(tmp, mp):
    folder, key = study(tmp)
    lines = response_lines(key)
    lines = [lines[0] + ",notes"] + [ln + ",ok" for ln in lines[1:]]
    path = write_lines(folder / "responses" / "a.csv", lines)
    result = run("study", "analyze", path, "--json", tmp / "r.json", *STUDY_OPTS)

    def check():
        assert json.loads((tmp / "r.json").read_text())["counts"]["rows_counted"] == len(lines) - 1

    return result, check


@case("7 study analyze", 2, r"^error: no judgments to analyze \(5 rows read, 0 counted")
def study_zero_judgments(tmp, mp):
    folder, key = study(tmp)
    path = write_lines(folder / "responses" / "a.csv", response_lines(key, study_number=1))
    result = run("study", "analyze", path, "--json", tmp / "r.json", *STUDY_OPTS)
    return result, lambda: None if not (tmp / "r.json").exists() else pytest.fail("result written")


@case("7 study analyze", 2, r"^error: no judgments to analyze \(0 rows read")
def study_header_only_strict(tmp, mp):
    folder, key = study(tmp)
    path = write_lines(folder / "responses" / "a.csv", response_lines(key)[:1])
    result = run("study", "analyze", path, "--json", tmp / "r.json", "--strict", *STUDY_OPTS)
    return result, lambda: None if not (tmp / "r.json").exists() else pytest.fail("result written")


# --- 8. smaller --------------------------------------------------------------------------------------
@case("8 smaller", 0, r"^Resumed from step 1 of 2 \(\S+last\.pt\)$")
def train_resume_says_so(tmp, mp):
    out = _copy_run(tmp)
    result = run(*GRAVITY, "--out", out, "--steps", "2", "--no-progress")
    return result, lambda: None if json.loads(result.out)["step"] == 2 else pytest.fail(result.out)


@case(
    "8 smaller", 2, r"^error: principal point cx=5000, cy=5000 is outside the 64x64 image: pass --intrinsics"
)
def principal_point_outside_the_image(tmp, mp):
    from egoego_lib.slam import command as slam_mod

    mp.setattr(slam_mod, "run_slam", _slam_fails)
    video = textured_video(tmp / "v.mp4")
    result = run("slam", video, "--out", tmp / "t.npz", "--intrinsics", "60,60,5000,5000")
    return result, lambda: None if not (tmp / "t.npz").exists() else pytest.fail("trajectory written")


@case(
    "8 smaller",
    2,
    r"^error: \S+motions: nothing to synthesize: all 1 motions were rejected \(motion_too_short",
)
def synth_skip_short_rejects_everything(tmp, mp):
    motions = short_clip(tmp / "motions").parent
    result = run("synth", "--motions", motions, "--out", tmp / "ds", "--skip-short", "--no-progress")
    return result, lambda: None if not (tmp / "ds").exists() else pytest.fail(f"left {files(tmp / 'ds')}")


@case("8 smaller", 2, r"^error: nothing imported: all 2 files failed \(above\): ")
def import_where_every_file_fails(tmp, mp):
    (tmp / "a.bvh").write_text("HIERARCHY\nROOT\n")
    (tmp / "b.bvh").write_text("not a bvh\n")
    result = run("import", tmp / "a.bvh", tmp / "b.bvh", "--out", tmp / "clips")
    return (
        result,
        lambda: None if not (tmp / "clips").exists() else pytest.fail(f"left {files(tmp / 'clips')}"),
    )


@case("8 smaller", 0, r"^checkpoints at steps \[1, 2, 3\] \(by time\), \[3\] \(by steps only\)$")
def checkpoints_by_time(tmp, mp):
    """A tiny run's step interval is 250: a kill in its first minutes must not lose everything."""
    from dataclasses import replace

    from egoego_lib.train import loop
    from tests.unit.test_train import micro_train_config, small_data

    saved: list[int] = []
    original = loop._save
    mp.setattr(
        loop,
        "_save",
        lambda run_dir, model, ema, opt, done, *a: (
            saved.append(done),
            original(run_dir, model, ema, opt, done, *a),
        ),
    )
    cfg = replace(micro_train_config(small_data(tmp / "clips"), steps=3), checkpoint_every=100)
    try:
        loop.train(cfg, tmp / "by_time", progress=False, checkpoint_seconds=0.0)
        by_time = list(saved)
        saved.clear()
        loop.train(cfg, tmp / "by_steps", progress=False, checkpoint_seconds=None)
        msg = f"checkpoints at steps {by_time} (by time), {saved} (by steps only)"
        result = Outcome(0, msg, "")
    except TypeError as e:
        result = Outcome("traceback", f"TypeError: {e}", "")
    return result, nothing


@case("8 smaller", 0, r"^Host evil\.example: 421, Host 127\.0\.0\.1: 200, Host localhost: 200$")
def study_server_checks_the_host_header(tmp, mp):
    from egoego_lib.study.server import StudyServer

    folder, _ = study(tmp)
    codes = []
    with StudyServer(folder) as server:
        port = server.server_address[1]
        for host in ("evil.example", "127.0.0.1", "localhost"):
            req = urllib.request.Request(f"{server.origin}/api/status", headers={"Host": f"{host}:{port}"})
            try:
                with urllib.request.urlopen(req, timeout=10) as r:
                    codes.append(f"Host {host}: {r.status}")
            except urllib.error.HTTPError as e:
                codes.append(f"Host {host}: {e.code}")
    return Outcome(0, ", ".join(codes), ""), nothing


# --- 9. video streams SLAM cannot take as they are (issue 14) --------------------------------------------
def _ffmpeg(*args: str | Path) -> None:
    import subprocess

    import imageio_ffmpeg

    subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-loglevel", "error", "-y", *map(str, args)], check=True)


def _testsrc(path: Path, size: str, seconds: float = 1.0, vf: str | None = None) -> Path:
    extra = ["-vf", vf, "-fps_mode", "vfr"] if vf else []
    _ffmpeg(
        "-f",
        "lavfi",
        "-i",
        f"testsrc=size={size}:rate=30",
        "-t",
        seconds,
        *extra,
        "-pix_fmt",
        "yuv420p",
        path,
    )
    return path


@case(
    "9 video streams",
    2,
    r"^error: input: \S+ab\.mp4: the resolution changes at frame \d+ \(128x96 -> 160x120\)",
)
def infer_resolution_changes_mid_stream(tmp, mp):
    a, b = _testsrc(tmp / "a.ts", "128x96"), _testsrc(tmp / "b.ts", "160x120")
    _ffmpeg("-i", f"concat:{a}|{b}", "-c", "copy", tmp / "ab.mp4")
    result = run("infer", tmp / "ab.mp4", "--out", tmp / "out", "--fov", "70", "--no-progress")
    return (
        result,
        lambda: None if files(tmp / "out") <= {"summary.json"} else pytest.fail(str(files(tmp / "out"))),
    )


@case("9 video streams", 2, r"^error: input: \S+vfr\.mp4: variable frame timing: frame 15 comes 300 ms after")
def infer_variable_frame_timing(tmp, mp):
    _testsrc(tmp / "vfr.mp4", "128x96", 2.0, "setpts='(N+if(gte(N,15),8,0))/30/TB'")
    result = run("infer", tmp / "vfr.mp4", "--out", tmp / "out", "--fov", "70", "--no-progress")
    return (
        result,
        lambda: None if files(tmp / "out") <= {"summary.json"} else pytest.fail(str(files(tmp / "out"))),
    )


@case(
    "9 video streams", 2, r"^error: output: \S+out: 0\.00 GB free, and this run writes up to about 0\.06 GB"
)
def infer_without_the_disk_space_it_needs(tmp, mp):
    import egoego_lib.infer as infer_mod

    video = _testsrc(tmp / "ok.mp4", "128x96")
    mp.setattr(infer_mod.shutil, "disk_usage", lambda p: SimpleNamespace(total=2**30, used=2**30, free=2**20))
    result = run("infer", video, "--out", tmp / "out", "--fov", "70", "--no-progress")
    return result, lambda: None if not (tmp / "out").exists() else pytest.fail("output folder created")


# --- the test ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", list(CASES))
def test_bad_input(name, tmp_path, monkeypatch, request):
    if name.startswith("train_"):
        RUN_SOURCE["path"] = request.getfixturevalue("one_step_run")
    _, fn = CASES[name]
    result, check = fn(tmp_path, monkeypatch)
    rc, pattern = EXPECT[name]
    assert "Traceback" not in result.err, result.err
    assert result.rc == rc, f"exit {result.rc}, expected {rc}:\n{result.err}"
    assert re.search(pattern, result.err, re.MULTILINE), f"{pattern!r} not in:\n{result.err}"
    errors = [ln for ln in result.err.splitlines() if ln.startswith("error:")]
    assert len(errors) == (1 if rc == 2 else 0), errors
    assert not any(b in result.err for b in BANNER), result.err
    check()


def catalogue() -> str:
    """The table for the issue note: case, exit code, first message line, files left as they should be."""
    import tempfile

    rows = ["| row | case | exit | message | files |", "|---|---|---|---|---|"]
    with tempfile.TemporaryDirectory() as d:
        mp = pytest.MonkeyPatch()
        RUN_SOURCE["path"] = Path(d) / "train" / "run"
        run(*GRAVITY, "--out", RUN_SOURCE["path"], "--steps", "1", "--no-progress")
        for name, (row, fn) in CASES.items():
            tmp = Path(d) / name
            tmp.mkdir()
            try:
                result, check = fn(tmp, mp)
                try:
                    check()
                    left = "ok"
                except BaseException as e:  # a table, not a test: record and go on
                    left = f"NOT OK: {str(e).splitlines()[0][:80] if str(e) else type(e).__name__}"
            except BaseException as e:
                result, left = Outcome("traceback", f"{type(e).__name__}: {e}", ""), "?"
            finally:
                mp.undo()
            msg = result.message.replace("|", "\\|").replace(str(tmp), "TMP")[:200]
            rows.append(f"| {row} | {name} | {result.rc} | `{msg}` | {left} |")
    return "\n".join(rows)


if __name__ == "__main__":
    sys.stdout.write(catalogue() + "\n")


# --- every command, a missing input --------------------------------------------------------------
WALK = {
    "import": ["import", "{nope}/clip.bvh", "--out", "{tmp}/o"],
    "synth": ["synth", "--motions", "{nope}", "--out", "{tmp}/o", "--no-progress"],
    "slam": ["slam", "{nope}/v.mp4", "--out", "{tmp}/t.npz", "--fov", "70"],
    "head": ["head", "{nope}/v.mp4", "--out", "{tmp}/h.npz", "--fov", "70"],
    "body": ["body", "{nope}/head.npz", "--out", "{tmp}/b.npz", "--no-progress"],
    "infer": ["infer", "{nope}/v.mp4", "--out", "{tmp}/o", "--fov", "70", "--no-progress"],
    "export": ["export", "{nope}/clip.npz", "--to", "bvh", "--out", "{tmp}/c.bvh"],
    "train": ["train", "gravitynet", "--out", "{tmp}/run", "--data", "{nope}", "--no-progress"],
    "reproduce": ["reproduce", "--only", "{nope}"],
    "evaluate-stage1": [
        "evaluate",
        "stage1",
        "--dataset",
        "{nope}",
        "--out",
        "{tmp}/m.json",
        "--no-progress",
    ],
    "evaluate-stage2": [
        "evaluate",
        "stage2",
        "--motions",
        "{nope}",
        "--run",
        "default",
        "--json",
        "{tmp}/m.json",
    ],
    "evaluate-pipeline": [
        "evaluate",
        "pipeline",
        "--dataset",
        "{nope}",
        "--json",
        "{tmp}/m.json",
        "--no-progress",
    ],
    "study-build": ["study", "build", "--out", "{tmp}/s", "--data", "{nope}"],
    "study-analyze": [
        "study",
        "analyze",
        "{nope}/a.csv",
        "--json",
        "{tmp}/r.json",
        "--key",
        "{nope}/key.json",
    ],
    "study-serve": ["study", "serve", "{nope}", "--port", "0"],
    "study-simulate": ["study", "simulate", "{nope}", "--out", "{tmp}/r.csv"],
}
"""One bad argument per command: an input that does not exist (named ``nope``, so the message can be
checked for it)."""


@pytest.mark.parametrize("command", list(WALK))
def test_every_command_names_a_missing_input_in_one_error_line(command, tmp_path, monkeypatch):
    from egoego_lib.train import command as train_command
    from egoego_lib.train import loop

    monkeypatch.setattr(train_command, "cached_run", _too_late)  # no model is trained for a missing input
    monkeypatch.setattr(loop, "train", _too_late)
    nope = tmp_path / "nope"
    result = run(*(a.format(nope=nope, tmp=tmp_path) for a in WALK[command]))
    assert "Traceback" not in result.err, result.err
    assert result.rc == 2, f"exit {result.rc}:\n{result.err}"
    errors = [ln for ln in result.err.splitlines() if ln.startswith("error:")]
    assert len(errors) == 1 and "nope" in errors[0], result.err
    assert not [p for p in tmp_path.iterdir() if p.name != "nope"], "something was written"
