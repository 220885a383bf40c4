"""The reproduction report (``outputs/report/``) from a tiny synthetic run: every page is on disk and links
only to files of the report; then headless Chromium (Debian's /usr/bin/chromium, driven by Playwright)
opens each page from file:// with every request outside file:// aborted, and every image must load.

The browser half is skipped, with the reason, only where Chromium or Playwright is missing (install them
with ``scripts/install_browser.sh``)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from egoego_lib.workbook.figures import read_figures
from egoego_lib.workbook.report import write_report
from tests.unit.test_workbook_figures import CELLS, execute, synthetic_notebook

CHROMIUM = Path("/usr/bin/chromium")
GIF_CELL = (
    "from PIL import Image as PILImage\nfrom pathlib import Path\n"
    "frames = [PILImage.new('RGB', (40, 30), c) for c in ('red', 'blue')]\n"
    "gif = Path(out_dir) / 'clip.gif'\n"
    "frames[0].save(gif, save_all=True, append_images=frames[1:], duration=200, loop=0)\n"
    'figs.show_image(gif, "clip_animation")'
)
MARKDOWN_CELL = (
    "from IPython.display import Markdown, display\ndisplay(Markdown('| a | b |\\n|---|---|\\n| 1 | 2 |'))"
)
IMAGES_IN_NOTEBOOK = 5  # line, dots a, dots b, the plain plt.show(), the GIF


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("report")
    out = tmp / "out"
    cells = [*CELLS[:3], GIF_CELL, MARKDOWN_CELL, CELLS[4]]
    source = synthetic_notebook(tmp / "99_tiny.ipynb", ["line", "dots_*", "clip_animation"], cells)
    execute(source, tmp / "99_tiny.tiny.ipynb", out)
    (out / "skeletons.html").write_text("<!DOCTYPE html><html><body><canvas id='c'></canvas></body></html>")
    (out / "study2" / "rater" / "clips").mkdir(parents=True)
    (out / "study2" / "rater" / "clips" / "c01.gif").write_bytes(
        (out / "figures" / "clip_animation.gif").read_bytes()
    )
    (out / "study2" / "rater" / "index.html").write_text(
        "<!DOCTYPE html><html><body><img src='clips/c01.gif'></body></html>"
    )
    tables = tmp / "tables"
    tables.mkdir()
    (tables / "tables.md").write_text(
        "# Tables\n\n## Table 1\n\n| method | MPJPE |\n|---|---|\n| ours | 1.0 |\n"
    )
    run = {"status": "ok", "seconds": 6.0, "error": "", "images": IMAGES_IN_NOTEBOOK, "streams": 2}
    summary = {
        "profile": "tiny",
        "executed": str(tmp),
        "provenance": {"git": "abc1234", "dirty": False},
        "notebooks": [
            {
                **run,
                "notebook": "99_tiny.ipynb",
                "output": str(tmp / "99_tiny.tiny.ipynb"),
                "figures": read_figures(out),
                "out_dir": str(out),
            },
            {
                **run,
                "notebook": "98_failed.ipynb",
                "status": "failed",
                "error": "98_failed.ipynb: cell 3 failed: ValueError: boom",
                "output": str(tmp / "missing.ipynb"),
                "figures": {},
                "out_dir": str(tmp / "nowhere"),
            },
        ],
    }
    return write_report(summary, tmp / "report", tables)


def _pages(index: Path) -> list[Path]:
    return sorted(p for p in index.parent.rglob("*.html"))


def test_report_pages_link_only_inside_the_report(report):
    root = report.parent
    assert {p.relative_to(root).as_posix() for p in _pages(report)} == {
        "index.html",
        "notebooks/99_tiny.html",
        "tables.html",
        "viewers/out/skeletons.html",
        "viewers/out/study2/rater/index.html",
    }
    index = report.read_text()
    for text in ("abc1234", "98_failed.ipynb: cell 3 failed", "status-failed", 'href="tables.html"'):
        assert text in index
    assert "figures/99_tiny/line.png" in index and "figures/99_tiny/line.pdf" in index
    for page in _pages(report):
        html = page.read_text()
        links = re.findall(r"""(?:src|href)=["']([^"'#]+)""", html)
        outside = [u for u in links if re.match(r"^[a-z]+:", u) and not u.startswith("data:")]
        assert not outside, f"{page.name} refers outside the report: {outside[:3]}"
        for link in links:
            if not link.startswith("data:"):
                assert (page.parent / link).resolve().is_file(), f"{page.name}: broken link {link}"
    nb_page = (root / "notebooks" / "99_tiny.html").read_text()
    assert nb_page.count("<img") >= IMAGES_IN_NOTEBOOK and "data:image/gif;base64," in nb_page
    assert "<table" in nb_page  # the Markdown output rendered


@pytest.fixture(scope="module")
def browser(report):
    if not CHROMIUM.exists():
        pytest.skip(f"{CHROMIUM} not found: install Debian's chromium (scripts/install_browser.sh)")
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed")
    from tests.integration.test_study_browser import ARGS

    outside: list[str] = []
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), headless=True, args=ARGS)
        context = b.new_context(viewport={"width": 1100, "height": 900})

        def guard(route):
            if route.request.url.startswith(("file://", "data:", "blob:")):
                route.continue_()
            else:
                outside.append(route.request.url)
                route.abort()

        context.route("**/*", guard)
        yield context, outside
        b.close()


def test_every_report_page_loads_with_its_images_in_chromium(report, browser, tmp_path):
    context, outside = browser
    images_on = {}
    for page_path in _pages(report):
        page = context.new_page()
        errors: list[str] = []
        page.on("pageerror", lambda e, errors=errors: errors.append(str(e)))
        page.goto(page_path.as_uri(), wait_until="load")
        broken = page.evaluate(
            "[...document.images].filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.src.slice(0, 80))"
        )
        assert not broken, f"{page_path.name}: broken images {broken}"
        assert not errors, f"{page_path.name}: {errors}"
        images_on[page_path.relative_to(report.parent).as_posix()] = page.evaluate("document.images.length")
        if page_path == report:
            assert page.title() == "EgoEgo reproduction report"
            page.screenshot(path=str(tmp_path / "index.png"), full_page=True)
            page.click("text=99_tiny")  # the summary links to the notebook's page
            page.wait_for_load_state("load")
            assert page.url.endswith("notebooks/99_tiny.html")
        page.close()
    assert images_on["notebooks/99_tiny.html"] >= IMAGES_IN_NOTEBOOK
    assert images_on["index.html"] == 4  # the thumbnails of the declared figures
    assert not outside, f"the report tried to load {outside}"
