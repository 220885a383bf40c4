"""Benchmarks are gates: a missed target gives exit status 1 (``--no-fail`` only reports), missing inputs
give the skipped status, and every ``bench/*.py`` goes through the one helper."""

from __future__ import annotations

import ast
import io
import subprocess
import sys
from pathlib import Path

import pytest

from egoego_lib.eval.targets import SKIPPED, Target, finish, skip_unless_present
from egoego_lib.paths import REPO_ROOT

BENCHES = sorted((REPO_ROOT / "bench").glob("bench_*.py"))


def test_all_met_exits_zero():
    out = io.StringIO()
    assert finish([Target(True, "a"), Target(True, "b")], out=out) == 0
    assert "MET   a" in out.getvalue() and "MISS" not in out.getvalue()


def test_a_miss_exits_one_unless_no_fail():
    targets = [Target(True, "fast enough"), Target(False, "ATE 3.1 % <= 2 %")]
    out = io.StringIO()
    assert finish(targets, out=out) == 1
    assert "MISS  ATE 3.1 % <= 2 %" in out.getvalue()
    assert "1 of 2 targets missed" in out.getvalue()
    out = io.StringIO()
    assert finish(targets, no_fail=True, out=out) == 0
    assert "MISS  ATE" in out.getvalue() and "--no-fail" in out.getvalue()


def test_no_targets_is_an_error():
    with pytest.raises(ValueError, match="without targets"):
        finish([])


def test_missing_inputs_skip(tmp_path: Path):
    out = io.StringIO()
    skip_unless_present([tmp_path], "here", out=out)  # present: returns
    with pytest.raises(SystemExit) as e:
        skip_unless_present([tmp_path / "mocap"], "the corpus is not here", out=out)
    assert e.value.code == SKIPPED
    assert "mocap" in out.getvalue() and "the corpus is not here" in out.getvalue()


@pytest.mark.parametrize("path", BENCHES, ids=lambda p: p.name)
def test_every_bench_ends_in_finish_and_has_no_fail(path: Path):
    tree = ast.parse(path.read_text())
    called = {n.func.id for n in ast.walk(tree) if isinstance(n, ast.Call) and isinstance(n.func, ast.Name)}
    assert "finish" in called, f"{path.name}: report the targets with egoego_lib.eval.targets.finish"
    text = path.read_text()
    assert "no_fail" in text, f"{path.name}: needs a --no-fail option"


def test_a_bench_exits_one_on_a_miss(tmp_path: Path):
    """A real benchmark process, driven to a miss: the shell sees status 1, and 0 with --no-fail."""
    script = tmp_path / "bench_fake.py"
    script.write_text(
        "import sys\nfrom egoego_lib.eval.targets import Target, finish\n"
        "sys.exit(finish([Target(False, 'x <= 1')], no_fail='--no-fail' in sys.argv))\n"
    )
    run = subprocess.run([sys.executable, str(script)], capture_output=True, text=True)
    assert run.returncode == 1, run.stdout + run.stderr
    assert "MISS  x <= 1" in run.stdout
    run = subprocess.run([sys.executable, str(script), "--no-fail"], capture_output=True, text=True)
    assert run.returncode == 0
