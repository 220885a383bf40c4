"""Every notebook keeps the teaching layout of :mod:`egoego_lib.workbook.structure`: a Try-this cell of
papermill commands on its own parameters, and its checks in one marked cell at the end."""

from __future__ import annotations

from pathlib import Path

import pytest

from egoego_lib.workbook import notebook_list
from egoego_lib.workbook.structure import read_cells, structure_problems, try_commands

HEADER = "# ---\n# jupyter:\n#   kernelspec:\n#     name: python3\n# ---\n\n"
PARAMS = '# %% tags=["parameters"]\nsteps = 10\nout_dir = "x"\n\n'
TRY = (
    "# %% [markdown]\n# ## Try this\n#\n"
    "# * `papermill notebooks/99_demo.ipynb /tmp/a.ipynb -p steps 100`: the loss falls further.\n"
    "# * `papermill notebooks/99_demo.ipynb /tmp/b.ipynb -p steps 1 -p out_dir /tmp/b`: it barely moves.\n\n"
)
CHECKS = "# %% [markdown]\n# ## Checks\n\n# %%\nassert steps > 0\nrecord_figures(out_dir, steps=steps)\n"


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "99_demo.py"
    p.write_text(HEADER + text)
    return p


def test_a_notebook_in_the_layout_passes(tmp_path):
    body = PARAMS + "# %%\nx = steps * 2\n\n" + TRY + CHECKS
    assert structure_problems(write(tmp_path, body)) == []
    cells = read_cells(write(tmp_path, body).read_text())
    assert [c.kind for c in cells] == ["code", "code", "markdown", "markdown", "code"]
    assert try_commands(cells) == [("99_demo", ["steps"]), ("99_demo", ["steps", "out_dir"])]


@pytest.mark.parametrize(
    ("body", "expected"),
    [
        (PARAMS + "# %%\nassert steps\n\n" + TRY + CHECKS, "assert at line 1 outside the Checks cell"),
        (PARAMS + "# %%\nrecord_figures('x', a=1)\n\n" + TRY + CHECKS, "record_figures at line 1 outside"),
        (PARAMS + TRY.replace("-p steps 100", "-p stepz 100") + CHECKS, "-p stepz, which is not a parameter"),
        (PARAMS + TRY.replace("99_demo.ipynb /tmp/a", "98_other.ipynb /tmp/a") + CHECKS, "runs 98_other"),
        (
            PARAMS + "# %% [markdown]\n# ## Try this\n#\n# nothing\n\n" + CHECKS,
            "needs 2-4 papermill commands",
        ),
        (PARAMS + TRY + CHECKS + "\n# %%\nprint(1)\n", "last two cells must be"),
        (PARAMS + TRY, "last two cells must be"),
        ("# %%\nx = 1\n\n" + TRY + CHECKS, "no cell tagged parameters"),
    ],
)
def test_each_break_of_the_layout_is_named(tmp_path, body, expected):
    problems = structure_problems(write(tmp_path, body))
    assert any(expected in p for p in problems), problems


@pytest.mark.parametrize("notebook", [p.with_suffix(".py") for p in notebook_list()], ids=lambda p: p.stem)
def test_every_workbook_notebook_keeps_the_layout(notebook):
    assert structure_problems(notebook) == []
