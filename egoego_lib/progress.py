"""Progress bars that fit where they run.

In a terminal (the CLI, scripts, pytest) :class:`tqdm` is tqdm's own bar on stderr. In a Jupyter kernel
(JupyterLab, papermill, nbval) every redraw of that bar would become one more stream output of the
executed notebook (hundreds per training run), so there the bar is one text line shown with a display
handle and updated in place: the executed notebook keeps a single output per bar, its final state.
tqdm's ``ipywidgets`` bar is not used because an executed notebook saves widgets as state that only a
live kernel can draw (in the HTML report they would be blank).

The library imports ``tqdm`` from here instead of ``tqdm.auto``; the arguments are tqdm's.
"""

from __future__ import annotations

import io
import sys
from typing import Any

from tqdm import tqdm as _terminal_tqdm

NOTEBOOK_MININTERVAL_S = 0.5
"""Seconds between redraws in a notebook (each redraw is a message to the front end)."""


def in_notebook_kernel() -> bool:
    """True inside a Jupyter kernel (ipykernel's shell), False in a terminal or a plain interpreter."""
    ipython = sys.modules.get("IPython")
    if ipython is None:
        return False
    shell = ipython.get_ipython()
    return shell is not None and getattr(shell, "kernel", None) is not None


class DisplayLine(io.TextIOBase):
    """A text file for tqdm that shows the last line written in one notebook output, updated in place.

    tqdm redraws with ``"\\r" + bar``; the line after the last carriage return is the bar. A blank redraw
    (``leave=False`` erasing the bar at the end) keeps the last bar, so the notebook records how the step
    finished.
    """

    def __init__(self) -> None:
        super().__init__()
        self._handle: Any = None
        self.last = ""

    def writable(self) -> bool:
        return True

    def write(self, s: str) -> int:
        from IPython.display import display

        line = s.rsplit("\r", 1)[-1].strip()
        if line and line != self.last:
            self.last = line
            if self._handle is None:
                self._handle = display({"text/plain": line}, raw=True, display_id=True)
            else:
                self._handle.update({"text/plain": line}, raw=True)
        return len(s)


class tqdm(_terminal_tqdm):
    """``tqdm.tqdm``, drawn as one in-place line when running in a notebook kernel (see the module)."""

    def __init__(self, iterable: Any = None, *args: Any, **kwargs: Any) -> None:
        notebook = kwargs.get("file") is None and in_notebook_kernel()
        if notebook:
            kwargs["file"] = DisplayLine()
            kwargs["dynamic_ncols"] = False
            kwargs.setdefault("ncols", 100)
            kwargs["mininterval"] = max(kwargs.get("mininterval", 0.0), NOTEBOOK_MININTERVAL_S)
        super().__init__(iterable, *args, **kwargs)
        self.in_notebook = notebook

    def close(self) -> None:
        """In a notebook, draw the final state first (the throttled last redraw may be older)."""
        if getattr(self, "in_notebook", False) and not self.disable:
            self.refresh()
        super().close()
