"""Benchmark targets: one verdict line per target, and a missed target turned into a failing exit status.

Every ``bench/*.py`` collects its targets as :class:`Target` values and ends with
``sys.exit(finish(targets, no_fail=...))``: exit 0 when every target is met (or ``--no-fail`` was given, for
exploring), 1 when one is missed. A benchmark whose inputs are not on this machine (the real-capture corpus
under ``../shared``) exits :data:`SKIPPED` after saying why, so ``make bench`` can report it as skipped.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

SKIPPED = 77
"""Exit status of a benchmark that could not run here (the automake convention for a skipped test)."""


@dataclass(frozen=True)
class Target:
    """One benchmark target and whether this run met it."""

    met: bool
    """The measured value satisfies the target."""
    message: str
    """What was measured against what (printed after MET / MISS)."""


def verdict_lines(targets: Sequence[Target]) -> str:
    return "\n".join(f"{'MET ' if t.met else 'MISS'}  {t.message}" for t in targets)


def finish(targets: Sequence[Target], *, no_fail: bool = False, out: TextIO | None = None) -> int:
    """Print the verdicts and a one-line summary; the exit status (1 on a miss unless ``no_fail``)."""
    out = out or sys.stdout
    if not targets:
        raise ValueError("a benchmark without targets cannot pass or fail; give it at least one Target")
    missed = [t for t in targets if not t.met]
    print("\n## Targets\n\n" + verdict_lines(targets), file=out)
    if not missed:
        print(f"\nall {len(targets)} targets met", file=out)
        return 0
    what = f"{len(missed)} of {len(targets)} targets missed"
    if no_fail:
        print(f"\n{what} (--no-fail: exit status 0)", file=out)
        return 0
    print(f"\n{what}: exit status 1 (--no-fail to only report)", file=out)
    return 1


def skip_unless_present(paths: Iterable[Path], why: str, out: TextIO | None = None) -> None:
    """Exit with :data:`SKIPPED` (after printing which inputs are missing) unless every path exists."""
    missing = [str(p) for p in paths if not Path(p).exists()]
    if missing:
        print(f"SKIPPED: {why}; missing {', '.join(missing)}", file=out or sys.stdout)
        sys.exit(SKIPPED)


def add_no_fail_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--no-fail", action="store_true", help="exit 0 even when a target is missed (only report)"
    )
