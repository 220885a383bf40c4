"""Figures and progress in executed notebooks, on a tiny synthetic notebook (a few seconds).

The workbook once executed six of its eight notebooks without a single image (``MPLBACKEND=Agg``, which
the Makefile exports, reached the papermill kernel and ``plt.show()`` drew nothing) and with hundreds of
stream outputs per notebook (every redraw of a progress bar). Here a notebook executed as the runner does,
under ``MPLBACKEND=Agg``, must show its figures as tagged images, save them, and keep one output per bar;
and the nbval hook of ``make notebooks`` must fail a notebook that shows no image.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest

from egoego_lib.paths import REPO_ROOT
from egoego_lib.workbook.figures import (
    FIGURE_KEY,
    Figures,
    check_executed,
    declared_figures,
    figure_name,
    image_outputs,
    kernel_environment,
    missing_figures,
    notebook_images,
    read_figures,
    record_figures,
    stream_outputs,
)

CELLS = [
    "import time\nimport matplotlib.pyplot as plt\nfrom egoego_lib.progress import tqdm\n"
    "from egoego_lib.workbook import Figures",
    "figs = Figures(out_dir)\nfig, ax = plt.subplots()\nax.plot([0, 1], [1, 0])\n"
    'figs.show(fig, "line", paper="Fig. 9")',
    "for name in ('a', 'b'):\n    fig = plt.figure()\n    plt.scatter([0], [0])\n"
    '    figs.show(fig, f"dots {name}")',
    "print('before the bars')\nfor _ in tqdm(range(300), desc='step one', mininterval=0):\n"
    "    time.sleep(0.001)\nfor _ in tqdm(range(50), desc='step two', leave=False):\n    time.sleep(0.01)\n"
    "print('after the bars')",
    "plt.plot([1, 2, 3])\nplt.show()  # a reader's own figure: the kernel's inline backend shows it",
]


def synthetic_notebook(path: Path, declared: list[str], cells: list[str]) -> Path:
    nb = nbformat.v4.new_notebook()
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nb.metadata["egoego"] = {"figures": declared}
    params = nbformat.v4.new_code_cell('out_dir = "unset"')
    params.metadata["tags"] = ["parameters"]
    nb.cells = [nbformat.v4.new_markdown_cell("# A tiny notebook"), params]
    nb.cells += [nbformat.v4.new_code_cell(c) for c in cells]
    nbformat.write(nb, path)
    return path


def execute(source: Path, executed: Path, out_dir: Path) -> nbformat.NotebookNode:
    """As ``run_notebooks`` executes a notebook (papermill, the kernel environment of the workbook)."""
    import papermill

    with kernel_environment():
        papermill.execute_notebook(
            str(source),
            str(executed),
            parameters={"out_dir": str(out_dir)},
            kernel_name="python3",
            cwd=str(REPO_ROOT),
            progress_bar=False,
        )
    return nbformat.read(executed, as_version=4)


@pytest.fixture(scope="module")
def executed(tmp_path_factory) -> tuple[nbformat.NotebookNode, Path, Path]:
    """The synthetic notebook executed under MPLBACKEND=Agg (as `make reproduce` leaves it)."""
    tmp = tmp_path_factory.mktemp("nb")
    source = synthetic_notebook(tmp / "tiny.ipynb", ["line", "dots_*"], CELLS)
    mp = pytest.MonkeyPatch()
    mp.setenv("MPLBACKEND", "Agg")
    try:
        nb = execute(source, tmp / "tiny.executed.ipynb", tmp / "out")
    finally:
        mp.undo()
    return nb, tmp / "tiny.executed.ipynb", tmp / "out"


def test_figures_are_shown_as_named_images_under_agg(executed):
    nb, path, _ = executed
    assert notebook_images(nb) == ["line", "dots_a", "dots_b", ""]  # "": the plain plt.show()
    assert check_executed(path) == []
    png = next(o for c in nb["cells"] for o in c.get("outputs", []) if o.get("metadata", {}).get(FIGURE_KEY))
    assert png["data"]["image/png"].startswith("iVBOR")  # a PNG, base64


def test_figures_are_saved_and_listed(executed):
    _, _, out = executed
    images = read_figures(out)["images"]
    assert set(images) == {"line", "dots_a", "dots_b"}
    assert images["line"] == {"png": "figures/line.png", "pdf": "figures/line.pdf", "paper": "Fig. 9"}
    assert "pdf" not in images["dots_a"], "only paper figures get a PDF"
    assert (out / "figures" / "line.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "figures" / "line.pdf").read_bytes()[:5] == b"%PDF-"
    assert (out / "figures" / "dots_b.png").stat().st_size > 1000
    record_figures(out, sequences=3)
    Figures(out)  # a new run starts a new list of images and keeps the numbers
    assert read_figures(out) == {"sequences": 3}


def test_progress_bars_leave_one_output_each(executed):
    nb, _, _ = executed
    cell = next(c for c in nb["cells"] if "step one" in c["source"])
    bars = [o for o in cell["outputs"] if o["output_type"] == "display_data"]
    assert [o["data"]["text/plain"].split(":")[0] for o in bars] == ["step one", "step two"]
    assert "300/300" in bars[0]["data"]["text/plain"] and "50/50" in bars[1]["data"]["text/plain"]
    streams = [o for o in cell["outputs"] if o["output_type"] == "stream"]
    assert "".join(s["text"] for s in streams) == "before the bars\nafter the bars\n"
    assert stream_outputs(nb) == len(streams) <= 2


def test_terminal_bar_outside_a_kernel(capsys):
    from egoego_lib.progress import tqdm

    for _ in tqdm(range(3), desc="terminal", mininterval=0):
        pass
    assert "terminal: 100%" in capsys.readouterr().err


def test_missing_figures_are_reported():
    shown = ["scene", "slam_seq0", ""]
    assert missing_figures(["scene", "slam_*"], shown, "nb") == []
    problems = missing_figures(["scene", "ego_frames", "flow_*"], shown, "nb")
    assert len(problems) == 2 and "'ego_frames'" in problems[0] and "'flow_*'" in problems[1]
    assert "declares no figures" in missing_figures([], shown, "nb")[0]
    outputs = [
        {"output_type": "display_data", "data": {"image/png": "x"}, "metadata": {FIGURE_KEY: "a"}},
        {"output_type": "stream", "name": "stdout", "text": "image/png"},
        {"output_type": "display_data", "data": {"text/plain": "<Figure size 640x480 with 1 Axes>"}},
        {"output_type": "execute_result", "data": {"image/gif": "x"}, "metadata": {}},
    ]
    assert image_outputs(outputs) == ["a", ""]
    assert declared_figures({"metadata": {"egoego": {"figures": ["a"]}}}) == ["a"]
    assert figure_name("SLAM: seq 0/1") == "slam_seq_0_1"
    with pytest.raises(ValueError, match="at least one letter"):
        figure_name("::")


def test_every_workbook_notebook_declares_its_figures():
    for path in sorted((REPO_ROOT / "notebooks").glob("[0-9][0-9]_*.ipynb")):
        nb = nbformat.read(path, as_version=4)
        declared = declared_figures(nb)
        assert declared, f"{path.name}: declare its figures (egoego: figures:) in the jupytext header"
        source = "\n".join(c.source for c in nb.cells if c.cell_type == "code")
        shows = source.count("figs.show(") + source.count("figs.show_image(")
        assert shows >= len(declared), f"{path.name}: declares {declared} but has {shows} figs.show calls"
        assert "plt.show()" not in source, f"{path.name}: use figs.show(fig, name) (saved, listed, shown)"


def test_nbval_hook_fails_a_notebook_without_its_figures(tmp_path):
    """``make notebooks`` runs nbval with notebooks/conftest.py: a notebook whose plt.show() draws nothing
    under Agg fails its ``::figures`` item, naming the figure it lacks and not the one figs.show showed."""
    shutil.copy(REPO_ROOT / "notebooks" / "conftest.py", tmp_path / "conftest.py")
    cells = [
        "import matplotlib\nmatplotlib.use('Agg')\nimport matplotlib.pyplot as plt\n"
        "from egoego_lib.workbook import Figures",
        CELLS[1].replace("out_dir", repr(str(tmp_path / "out"))),
        "plt.plot([0, 1])\nplt.show()  # under Agg: nothing",
    ]
    synthetic_notebook(tmp_path / "nb.ipynb", ["line", "curve"], cells)
    proc = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "--nbval-lax", "-p", "no:cacheprovider", "-rA", "nb.ipynb"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    out = proc.stdout
    assert "FAILED nb.ipynb::figures" in out and "'curve' is declared but no image output" in out, out
    assert "'line' is declared" not in out and "shown: ['line']" in out, out
    assert proc.returncode == 1 and "1 failed, 4 passed" in out, out


def test_runner_fails_a_notebook_without_its_figures_and_writes_the_report(tmp_path, monkeypatch):
    """``egoego reproduce`` on a synthetic two-notebook workbook under MPLBACKEND=Agg: the notebook that
    shows its figure is ok (1 image), the one whose figure never appears is failed and named; the summary
    counts images and stream outputs, and the report is written."""
    from egoego_lib.workbook import run_notebooks

    monkeypatch.setenv("MPLBACKEND", "Agg")
    nbs = tmp_path / "notebooks"
    nbs.mkdir()
    synthetic_notebook(nbs / "01_good.ipynb", ["line"], CELLS[:2])
    synthetic_notebook(nbs / "02_bad.ipynb", ["line"], [CELLS[0], "fig = plt.figure()\nplt.plot([1, 0])"])
    runs = run_notebooks("tiny", outputs=tmp_path / "outputs", notebook_dir=nbs)
    # 02's open figure is drawn by the kernel's inline backend, but unnamed: not the declared "line"
    assert [(r.notebook, r.status, r.images) for r in runs] == [
        ("01_good.ipynb", "ok", 1),
        ("02_bad.ipynb", "failed", 1),
    ]
    assert "02_bad.tiny.ipynb: figure 'line' is declared but no image output shows it" in runs[1].error
    assert runs[0].streams == 0 and runs[0].figures["images"]["line"]["pdf"] == "figures/line.pdf"
    index = (tmp_path / "outputs" / "report" / "index.html").read_text()
    assert 'href="notebooks/01_good.html"' in index and "status-failed" in index
    assert (tmp_path / "outputs" / "tiny" / "01_good" / "figures" / "line.png").exists()
