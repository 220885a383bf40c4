"""The teaching layout every notebook keeps, checked on its jupytext source (``notebooks/NN_name.py``).

A notebook is read by a student top to bottom, so the cells that teach carry no checks. It ends with:

* a ``## Try this`` Markdown cell: two or three ``papermill`` commands, each varying one or two of the
  notebook's own parameters (``-p NAME VALUE``), and what the student should observe;
* a ``## Checks`` Markdown cell followed by the notebook's last cell, the only code cell that holds
  ``assert`` statements and :func:`~egoego_lib.workbook.record_figures` calls (what a reproduction
  records and what a test run insists on). Bad input in the teaching cells raises a named error instead.

:func:`structure_problems` lists what a notebook's source breaks of this; ``tests/unit`` runs it on
every notebook of the workbook.
"""

from __future__ import annotations

import ast
import re
from dataclasses import dataclass
from pathlib import Path

TRY_HEADING = "## Try this"
CHECKS_HEADING = "## Checks"
_COMMAND = re.compile(
    r"papermill\s+notebooks/(?P<nb>\d\d_\w+)\.ipynb\s+\S+(?P<args>(?:\s+-p\s+\w+\s+[^\s`]+)+)"
)
_PARAM = re.compile(r"-p\s+(\w+)\s+")


@dataclass(frozen=True)
class Cell:
    kind: str
    """"markdown" or "code"."""
    source: str
    """The cell's text; for Markdown cells without the leading ``# ``."""
    tags: tuple[str, ...] = ()


def read_cells(text: str) -> list[Cell]:
    """The cells of a jupytext percent-format notebook, header excluded."""
    cells: list[Cell] = []
    kind, tags, lines = None, (), []

    def close() -> None:
        if kind is not None:
            cells.append(Cell(kind, "\n".join(lines).strip("\n"), tags))

    for line in text.splitlines():
        if line.startswith("# %%"):
            close()
            kind = "markdown" if "[markdown]" in line else "code"
            m = re.search(r"tags=\[([^\]]*)\]", line)
            tags = tuple(t.strip().strip("\"'") for t in m.group(1).split(",")) if m else ()
            lines = []
        elif kind is not None:
            lines.append(re.sub(r"^# ?", "", line) if kind == "markdown" else line)
    close()
    return cells


def parameter_names(cells: list[Cell]) -> set[str]:
    """Names assigned in the cell tagged ``parameters`` (what papermill's ``-p`` may set)."""
    for c in cells:
        if "parameters" in c.tags:
            tree = ast.parse(c.source)
            return {
                t.id
                for node in tree.body
                if isinstance(node, ast.Assign)
                for t in node.targets
                if isinstance(t, ast.Name)
            }
    return set()


def try_commands(cells: list[Cell]) -> list[tuple[str, list[str]]]:
    """The ``papermill`` commands of the ``## Try this`` cell: (notebook stem, parameter names) each."""
    for c in cells:
        if c.kind == "markdown" and c.source.lstrip().startswith(TRY_HEADING):
            return [(m["nb"], _PARAM.findall(m["args"] + " ")) for m in _COMMAND.finditer(c.source)]
    return []


def _checks(source: str) -> list[str]:
    """What in a code cell is a check: ``assert`` statements and ``record_figures`` calls."""
    tree = ast.parse(source)
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Assert):
            found.append(f"assert at line {node.lineno}")
        elif isinstance(node, ast.Call):
            f = node.func
            name = f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else ""
            if name == "record_figures":
                found.append(f"record_figures at line {node.lineno}")
    return found


def structure_problems(notebook: Path) -> list[str]:
    """Everything in ``notebook`` (its ``.py`` source) that breaks the layout above; empty when it keeps it."""
    cells = read_cells(notebook.read_text())
    name = notebook.stem
    problems = []
    params = parameter_names(cells)
    if not params:
        problems.append(f"{name}: no cell tagged parameters")
    commands = try_commands(cells)
    if not 2 <= len(commands) <= 4:
        problems.append(
            f"{name}: the '{TRY_HEADING}' cell needs 2-4 papermill commands, found {len(commands)}"
        )
    for nb, used in commands:
        if nb != name:
            problems.append(f"{name}: a Try-this command runs {nb}, not this notebook")
        problems += [
            f"{name}: Try-this sets -p {p}, which is not a parameter" for p in used if p not in params
        ]
    heads = [
        i
        for i, c in enumerate(cells)
        if c.kind == "markdown" and c.source.lstrip().startswith(CHECKS_HEADING)
    ]
    if len(heads) != 1 or heads[0] != len(cells) - 2 or cells[-1].kind != "code":
        problems.append(
            f"{name}: the last two cells must be a '{CHECKS_HEADING}' Markdown cell and one code cell"
        )
        checks_cell = None
    else:
        checks_cell = len(cells) - 1
    for i, c in enumerate(cells):
        if c.kind == "code" and i != checks_cell:
            problems += [f"{name}: cell {i}: {what} outside the Checks cell" for what in _checks(c.source)]
    return problems


__all__ = [
    "CHECKS_HEADING",
    "TRY_HEADING",
    "Cell",
    "parameter_names",
    "read_cells",
    "structure_problems",
    "try_commands",
]
