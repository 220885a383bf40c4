"""What a notebook records and shows: its key numbers and its figures.

Numbers: :func:`record_figures` merges JSON values into ``<out_dir>/figures.json``; the runner puts them in
the summary and tests read them back with tolerances.

Figures: :meth:`Figures.show` is what a notebook calls instead of ``plt.show()``. It saves the figure in
``<out_dir>/figures/`` as PNG (and PDF for a figure a paper or a slide would use), lists it under
``"images"`` in figures.json, displays the PNG as the cell's output, tagged with its name in the output's
metadata, and closes the figure. Displaying the PNG itself does not depend on the matplotlib backend: with
``MPLBACKEND=Agg`` (which the Makefile exports and a kernel inherits) ``plt.show()`` draws nothing, which is
how six of the eight executed notebooks once came out without a single image. Kernels the workbook starts
also get the inline backend (:func:`kernel_environment`), so a reader's own ``plt.show()`` works too.

Each notebook declares the figures it must show in its metadata (``egoego: figures:``, in the jupytext
header); :func:`missing_figures` checks an executed notebook against that list, and the runner, the nbval
run of ``make test`` and the report all use it.
"""

from __future__ import annotations

import contextlib
import fnmatch
import io
import json
import os
import re
import shutil
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from egoego_lib.atomic import write_json_atomic
from egoego_lib.paths import resolve

FIGURE_KEY = "egoego_figure"
"""Output metadata key that names the figure an image output shows."""
IMAGE_MIMES = ("image/png", "image/jpeg", "image/gif", "image/svg+xml")
INLINE_BACKEND = "module://matplotlib_inline.backend_inline"


def figure_name(text: str) -> str:
    """A figure name (and file stem) from any text: lower case, runs of other characters become ``_``."""
    name = re.sub(r"[^a-z0-9_\-]+", "_", text.lower()).strip("_-")
    if not name:
        raise ValueError(f"figure name {text!r}: needs at least one letter or digit")
    return name


def record_figures(out_dir: str | Path, **figures: Any) -> Path:
    """Merge ``figures`` (JSON-serialisable) into ``<out_dir>/figures.json``; returns its path."""
    path = resolve(out_dir) / "figures.json"
    current = json.loads(path.read_text()) if path.exists() else {}
    current.update(figures)
    return write_json_atomic(path, current, sort_keys=True)


def read_figures(out_dir: str | Path) -> dict[str, Any]:
    path = resolve(out_dir) / "figures.json"
    return json.loads(path.read_text()) if path.exists() else {}


@dataclass(frozen=True)
class Figures:
    """A notebook's figures: ``figs = Figures(out_dir)`` once, then ``figs.show(fig, "name")`` per figure."""

    out_dir: str | Path
    """The notebook's output folder (its ``out_dir`` parameter)."""
    dpi: int = 110
    """Resolution of the saved and displayed PNG."""

    def __post_init__(self) -> None:
        # figures.json lists the figures of this run: forget the previous run's list
        figures = read_figures(self.out_dir)
        if "images" in figures:
            del figures["images"]
            write_json_atomic(resolve(self.out_dir) / "figures.json", figures, sort_keys=True)

    @property
    def folder(self) -> Path:
        return resolve(self.out_dir) / "figures"

    def show(self, fig: Any, name: str, *, paper: str = "", caption: str = "") -> Path:
        """Save ``fig`` as ``figures/<name>.png`` (+ ``.pdf`` when ``paper`` names the paper's figure it
        reproduces, e.g. ``"Fig. 4"``), list it in figures.json, display it and close it. Returns the PNG."""
        import matplotlib.pyplot as plt

        name = figure_name(name)
        self.folder.mkdir(parents=True, exist_ok=True)
        png = self.folder / f"{name}.png"
        buffer = io.BytesIO()
        fig.savefig(buffer, format="png", dpi=self.dpi, bbox_inches="tight")
        png.write_bytes(buffer.getvalue())
        entry: dict[str, Any] = {"png": png.relative_to(resolve(self.out_dir)).as_posix()}
        if paper:
            pdf = png.with_suffix(".pdf")
            fig.savefig(pdf, format="pdf", bbox_inches="tight")
            entry["pdf"] = pdf.relative_to(resolve(self.out_dir)).as_posix()
            entry["paper"] = paper
        self._record(name, entry, caption)
        plt.close(fig)
        _display(buffer.getvalue(), "png", name)
        return png

    def show_image(self, path: str | Path, name: str, *, paper: str = "", caption: str = "") -> Path:
        """Display an image file the notebook wrote (a GIF animation, a rendered PNG) as a named figure,
        copied to ``figures/<name>.<ext>`` and listed in figures.json. Returns the copy."""
        name, path = figure_name(name), resolve(path)
        fmt = path.suffix.lower().lstrip(".").replace("jpg", "jpeg")
        if f"image/{fmt}" not in IMAGE_MIMES[:3]:
            raise ValueError(f"{path}: show_image takes .png, .jpg or .gif files")
        self.folder.mkdir(parents=True, exist_ok=True)
        copy = self.folder / f"{name}{path.suffix.lower()}"
        if copy != path:
            shutil.copyfile(path, copy)
        entry: dict[str, Any] = {fmt: copy.relative_to(resolve(self.out_dir)).as_posix()}
        if paper:
            entry["paper"] = paper
        self._record(name, entry, caption)
        _display(copy.read_bytes(), fmt, name)
        return copy

    def _record(self, name: str, entry: dict[str, Any], caption: str) -> None:
        if caption:
            entry["caption"] = caption
        images = read_figures(self.out_dir).get("images", {})
        images[name] = entry
        record_figures(self.out_dir, images=images)


def _display(data: bytes, fmt: str, name: str) -> None:
    from egoego_lib.progress import in_notebook_kernel

    if not in_notebook_kernel():
        return
    from IPython.display import Image, display

    display(Image(data=data, format=fmt), metadata={FIGURE_KEY: name})


# --- checking executed notebooks -------------------------------------------------------------------------
def declared_figures(nb: Mapping[str, Any]) -> list[str]:
    """The figure names (or glob patterns, e.g. ``slam_*``) a notebook declares in its metadata."""
    return list(nb.get("metadata", {}).get("egoego", {}).get("figures", []))


def image_outputs(outputs: Iterable[Mapping[str, Any]]) -> list[str]:
    """The figure name of each image output (``""`` for an image without one), in order."""
    names = []
    for out in outputs:
        if out.get("output_type") in ("display_data", "execute_result") and any(
            m in out.get("data", {}) for m in IMAGE_MIMES
        ):
            names.append(str(out.get("metadata", {}).get(FIGURE_KEY, "")))
    return names


def notebook_images(nb: Mapping[str, Any]) -> list[str]:
    return [n for cell in nb.get("cells", []) for n in image_outputs(cell.get("outputs", []))]


def stream_outputs(nb: Mapping[str, Any]) -> int:
    """How many stream outputs (stdout/stderr chunks) an executed notebook holds."""
    return sum(o.get("output_type") == "stream" for c in nb.get("cells", []) for o in c.get("outputs", []))


def missing_figures(declared: list[str], shown: list[str], where: str) -> list[str]:
    """Problems, one line each: no declaration, or a declared figure that no image output shows."""
    if not declared:
        return [f"{where}: declares no figures (add `egoego: figures: [...]` to its jupytext header)"]
    problems = [
        f"{where}: figure {pattern!r} is declared but no image output shows it (shown: {sorted(set(shown))})"
        for pattern in declared
        if not any(fnmatch.fnmatchcase(name, pattern) for name in shown)
    ]
    return problems


def check_executed(path: str | Path) -> list[str]:
    """:func:`missing_figures` for an executed ``.ipynb`` file."""
    nb = json.loads(Path(path).read_text())
    return missing_figures(declared_figures(nb), notebook_images(nb), Path(path).name)


@contextlib.contextmanager
def kernel_environment() -> Iterator[None]:
    """Kernels started inside this block use matplotlib's inline backend, whatever ``MPLBACKEND`` says
    outside (a kernel inherits its parent's environment; ipykernel only picks inline when it is unset)."""
    before = os.environ.get("MPLBACKEND")
    os.environ["MPLBACKEND"] = INLINE_BACKEND
    try:
        yield
    finally:
        if before is None:
            os.environ.pop("MPLBACKEND", None)
        else:
            os.environ["MPLBACKEND"] = before
