"""nbval hooks for ``make notebooks`` (``pytest --nbval-lax notebooks/``).

* Kernels get matplotlib's inline backend: they inherit this process's environment, and the Makefile
  exports ``MPLBACKEND=Agg`` for everything else (see ``egoego_lib.workbook.figures``).
* After the cells of each notebook, one more test, ``<notebook>::figures``, checks that the cells' outputs
  showed every figure the notebook declares in its header (``egoego: figures:``) as an image: it fails
  when a notebook runs but shows no picture, which lax nbval alone never notices.
"""

from __future__ import annotations

import os

import pytest
from nbval.plugin import IPyNbCell, IPyNbFile

from egoego_lib.workbook.figures import INLINE_BACKEND, declared_figures, image_outputs, missing_figures

os.environ["MPLBACKEND"] = INLINE_BACKEND


class FiguresShown(pytest.Item):
    """The figures a notebook declares, checked against the image outputs its cells produced."""

    def __init__(self, *, cells: list[IPyNbCell], **kwargs):
        super().__init__(**kwargs)
        self.cells = cells

    def runtest(self) -> None:
        assert isinstance(self.parent, IPyNbFile)
        shown = [name for cell in self.cells for name in image_outputs(cell.test_outputs or [])]
        problems = missing_figures(declared_figures(self.parent.nb), shown, self.parent.name)
        assert not problems, "\n".join(problems)

    def reportinfo(self):
        return self.path, None, f"{self.parent.name if self.parent else ''}::figures"


def pytest_collection_modifyitems(session, config, items):
    last_of: dict[int, int] = {}
    for i, item in enumerate(items):
        if isinstance(item, IPyNbCell):
            last_of[id(item.parent)] = i
    for i in sorted(last_of.values(), reverse=True):
        parent = items[i].parent
        cells = [it for it in items if isinstance(it, IPyNbCell) and it.parent is parent]
        items.insert(i + 1, FiguresShown.from_parent(parent, name="figures", cells=cells))
