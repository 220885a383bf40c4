"""The paper's numbers live in egoego_lib/eval/paper_numbers.py only: no notebook types one again (as a
number or inside a string), so a correction there reaches every table and every "paper vs ours" list."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

from egoego_lib.eval.paper_numbers import PAPER, RELEASE_DEMO
from egoego_lib.paths import REPO_ROOT

VALUES = {v for table in PAPER.values() for row in table.values() for v in row.values()} | set(
    RELEASE_DEMO.values()
)
DISTINCTIVE = {v for v in VALUES if len(f"{v:g}".replace(".", "").lstrip("0")) >= 3}
"""Paper numbers with three or more significant digits (0.62 or 4.4 could be anything)."""
NOTEBOOKS = sorted((REPO_ROOT / "notebooks").glob("[0-9][0-9]_*.py"))


def retyped(source: str) -> list[str]:
    hits = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Constant) and isinstance(node.value, float) and node.value in DISTINCTIVE:
            hits.append(f"line {node.lineno}: {node.value!r}")
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            for tok in re.findall(r"\d+\.\d+", node.value):
                if float(tok) in DISTINCTIVE:
                    hits.append(f"line {node.lineno}: {tok!r} in a string")
    return hits


def test_the_check_sees_a_retyped_number():
    assert retyped('paper = [("Table 4 SLAM T_head", "411.33", ours)]') == ["line 1: '411.33' in a string"]
    assert retyped("x = 176.54") == ["line 1: 176.54"]
    assert retyped("y = PAPER['table4']['SLAM']['ARES/T_head']") == []


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_code_reads_the_papers_numbers(path: Path):
    hits = retyped(path.read_text())
    assert not hits, f"{path.name} types the paper's numbers again ({hits}); read them from PAPER"
