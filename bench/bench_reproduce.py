"""Benchmark of the one-command reproduction: ``make reproduce`` (tiny profile) from a fresh clone.

Target (issue "End to end"): <= 20 minutes on 2 CPU cores, from a fresh clone (the virtual environment is
created from environment.txt, every dataset, SLAM result and model is built or trained on first use).

The script clones the repository's committed HEAD into a temporary folder (nothing of this checkout's
``outputs/`` or ``.venv`` comes along), runs ``make reproduce`` there, and prints the wall time, the time of
the environment install, and each notebook's time from the run's ``summary.tiny.json``.

    python bench/bench_reproduce.py [--keep DIR] [--no-fail]   # --keep: clone into DIR and leave it there

Exits 1 when the target is missed or a notebook fails (``--no-fail``: only report the time).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from egoego_lib.eval.targets import Target, add_no_fail_flag, finish

TARGET_MINUTES = 20.0


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--keep", type=Path, default=None, help="clone here and keep it (must not exist)")
    add_no_fail_flag(parser)
    args = parser.parse_args()
    repo = Path(__file__).resolve().parents[1]
    tmp = None if args.keep else tempfile.TemporaryDirectory(prefix="egoego_reproduce_")
    dest = args.keep or Path(tmp.name) / "clone"  # type: ignore[union-attr]
    subprocess.run(["git", "clone", "--quiet", str(repo), str(dest)], check=True)
    head = subprocess.run(
        ["git", "rev-parse", "HEAD"], cwd=dest, capture_output=True, text=True
    ).stdout.strip()
    print(f"fresh clone of {head[:10]} in {dest}", flush=True)
    t0 = time.perf_counter()
    env_done = subprocess.run(["make", ".venv/.installed"], cwd=dest)
    t_env = time.perf_counter() - t0
    if env_done.returncode != 0:
        print("environment install failed", file=sys.stderr)
        return 1
    run = subprocess.run(["make", "reproduce"], cwd=dest)
    total = time.perf_counter() - t0
    summary_path = dest / "outputs" / "notebooks" / "summary.tiny.json"
    if summary_path.is_file():
        summary = json.loads(summary_path.read_text())
        for nb in summary["notebooks"]:
            print(f"  {nb['notebook']:28s} {nb['status']:6s} {nb['seconds'] / 60:5.1f} min  {nb['error']}")
    print(f"environment: {t_env / 60:.1f} min; make reproduce in all: {total / 60:.1f} min")
    if tmp is not None:
        tmp.cleanup()
    targets = [
        Target(run.returncode == 0, f"make reproduce exit status {run.returncode} (target 0)"),
        Target(
            total / 60 <= TARGET_MINUTES,
            f"fresh clone to reproduced: {total / 60:.1f} min (target <= {TARGET_MINUTES:.0f} min)",
        ),
    ]
    return finish(targets, no_fail=args.no_fail)


if __name__ == "__main__":
    raise SystemExit(main())
