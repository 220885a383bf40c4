"""The browsable report of a reproduction: ``outputs/report/``, a folder of static pages that needs no
Jupyter and no network (open ``index.html`` from disk, copy the folder anywhere).

* ``index.html``: the summary (status, minutes, image count and key numbers per notebook, provenance), the
  figures each notebook saved (thumbnails linking to the PNG/PDF), links to the pages below;
* ``notebooks/<NN_name>.html``: each executed notebook rendered by nbconvert (its ``basic`` template, which
  embeds images as data URIs and loads no script from a CDN) inside this module's own small page;
* ``tables.html``: the five tables as notebook 60 wrote them (``outputs/tables/tables.md``);
* ``viewers/``: copies of the offline viewers the notebooks wrote (meshcat scenes and skeleton animations,
  single files; the human study's questionnaire with its clips).
"""

from __future__ import annotations

import base64
import copy
import html
import json
import shutil
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from egoego_lib.paths import OUTPUTS, resolve
from egoego_lib.workbook import _key_figures

REPORT_DIR = OUTPUTS / "report"
TABLES_DIR = OUTPUTS / "tables"
VIEWER_NAMES = ("skeletons.html", "scene.html")
"""Files the notebooks write that are self-contained single-file viewers (meshcat, skeleton animations)."""
QUESTIONNAIRE = "rater"
"""A human-study folder's questionnaire (``<study>/rater/index.html`` with its clips beside it)."""

CSS = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1100px; padding: 0 1em;
       color: #222; line-height: 1.45; }
table { border-collapse: collapse; margin: 0.8em 0; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: left; vertical-align: top; }
th { background: #f3f3f3; }
img { max-width: 100%; }
pre { background: #f7f7f7; padding: 0.6em; overflow-x: auto; font-size: 0.85em; }
.status-ok { color: #17762d; font-weight: bold; }
.status-failed { color: #b00020; font-weight: bold; }
.thumbs { display: flex; flex-wrap: wrap; gap: 0.8em; }
.thumbs figure { margin: 0; width: 250px; }
.thumbs img { width: 250px; border: 1px solid #ddd; }
.thumbs figcaption { font-size: 0.8em; }
.input_area pre, .highlight pre { background: #f4f6fa; }
.prompt { display: none; }
.output_stderr pre { background: #fff5f5; }
nav { margin-bottom: 1.2em; }
"""


def _page(title: str, body: str, index_href: str | None = None) -> str:
    nav = f'<nav><a href="{index_href}">report index</a></nav>' if index_href else ""
    return (
        "<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>"
        f"<title>{html.escape(title)}</title><style>{CSS}</style></head>\n"
        f"<body>{nav}\n{body}\n</body></html>\n"
    )


def _gif_as_html(nb: Any) -> Any:
    """nbconvert's templates have no GIF renderer: show GIF outputs as ``<img>`` with a data URI."""
    nb = copy.deepcopy(nb)
    for cell in nb.cells:
        for out in cell.get("outputs", []):
            data = out.get("data", {})
            if "image/gif" in data and "text/html" not in data:
                gif = data["image/gif"]
                gif = gif if isinstance(gif, str) else base64.b64encode(gif).decode()
                data["text/html"] = f'<img src="data:image/gif;base64,{gif.strip()}" alt="animation">'
    return nb


def notebook_html(executed: Path, title: str) -> str:
    """One executed notebook as a standalone offline page (inputs, outputs, embedded images)."""
    import nbformat
    from nbconvert import HTMLExporter

    exporter = HTMLExporter(template_name="basic")
    body, _ = exporter.from_notebook_node(_gif_as_html(nbformat.read(executed, as_version=4)))
    return _page(title, f"<h1>{html.escape(title)}</h1>\n{body}", index_href="../index.html")


def markdown_html(text: str) -> str:
    import mistune

    return str(mistune.html(text))


def _figures_of(run: Mapping[str, Any], stem: str, report_dir: Path) -> str:
    """Thumbnails of the figures a notebook saved, copied into ``figures/<stem>/``."""
    images = run.get("figures", {}).get("images", {})
    out_dir = run.get("out_dir")
    if not images or not out_dir:
        return ""
    items = []
    for name, entry in images.items():
        file = entry.get("png") or entry.get("gif") or entry.get("jpeg")
        src = resolve(out_dir) / file if file else None
        if src is None or not src.exists():
            continue
        dest = report_dir / "figures" / stem
        dest.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, dest / src.name)
        links = f'<a href="figures/{stem}/{src.name}">PNG</a>'
        if entry.get("pdf") and (resolve(out_dir) / entry["pdf"]).exists():
            pdf = resolve(out_dir) / entry["pdf"]
            shutil.copy2(pdf, dest / pdf.name)
            links += f' · <a href="figures/{stem}/{pdf.name}">PDF</a>'
        label = html.escape(name + (f" ({entry['paper']})" if entry.get("paper") else ""))
        items.append(
            f'<figure><a href="figures/{stem}/{src.name}"><img src="figures/{stem}/{src.name}" alt="{label}">'
            f"</a><figcaption>{label}: {links}</figcaption></figure>"
        )
    return f'<div class="thumbs">{"".join(items)}</div>' if items else ""


def _copy_viewers(out_dirs: Iterable[Path], report_dir: Path) -> list[tuple[str, str]]:
    """Copy the viewers into ``viewers/<notebook>/``: single-file pages, and questionnaire folders (the
    page with its clips). Returns (link, label) pairs."""
    viewers = []
    for out_dir in out_dirs:
        if not out_dir.exists():
            continue
        pages = [p for name in VIEWER_NAMES for p in sorted(out_dir.rglob(name))]
        for src in pages + sorted(out_dir.rglob(f"{QUESTIONNAIRE}/index.html")):
            rel = src.relative_to(out_dir)
            dest = report_dir / "viewers" / out_dir.name / rel
            dest.parent.mkdir(parents=True, exist_ok=True)
            if src.parent.name == QUESTIONNAIRE and src.name == "index.html":
                shutil.copytree(src.parent, dest.parent, dirs_exist_ok=True)
                label = f"{out_dir.name}: {rel.as_posix()} (the study questionnaire, with its clips)"
            else:
                shutil.copy2(src, dest)
                label = f"{out_dir.name}: {rel.as_posix()}"
            viewers.append((dest.relative_to(report_dir).as_posix(), label))
    return viewers


def write_report(
    summary: Mapping[str, Any], report_dir: Path | None = None, tables_dir: Path | None = None
) -> Path:
    """Write the report folder for a reproduction ``summary`` (what :func:`run_notebooks` returns as
    ``summary.<profile>.json``); returns ``index.html``. Re-running replaces the folder."""
    report_dir = resolve(report_dir or REPORT_DIR)
    tables_dir = resolve(tables_dir or TABLES_DIR)
    if report_dir.exists():
        shutil.rmtree(report_dir)
    (report_dir / "notebooks").mkdir(parents=True)
    rows, sections, out_dirs = [], [], []
    for run in summary["notebooks"]:
        stem = Path(run["notebook"]).stem
        executed = Path(run["output"])
        link = html.escape(stem)
        if executed.exists():
            (report_dir / "notebooks" / f"{stem}.html").write_text(notebook_html(executed, stem))
            link = f'<a href="notebooks/{stem}.html">{html.escape(stem)}</a>'
        status = html.escape(run["status"])
        key = html.escape(run.get("error") or _key_figures(run.get("figures", {})))
        rows.append(
            f"<tr><td>{link}</td><td class='status-{status}'>{status}</td>"
            f"<td>{run['seconds'] / 60:.1f}</td><td>{run.get('images', 0)}</td><td>{key}</td></tr>"
        )
        if run.get("out_dir"):
            out_dirs.append(resolve(run["out_dir"]))
        thumbs = _figures_of(run, stem, report_dir)
        if thumbs:
            sections.append(f"<h3>{link}</h3>{thumbs}")
    parts = [
        f"<h1>EgoEgo workbook: reproduction report ({html.escape(summary['profile'])} profile)</h1>",
        _provenance_line(summary),
        "<h2>Summary</h2>",
        "<table><tr><th>notebook</th><th>status</th><th>minutes</th><th>images</th><th>key numbers</th></tr>"
        + "".join(rows)
        + "</table>",
    ]
    tables_md = tables_dir / "tables.md"
    if tables_md.exists():
        page = _page("The five tables", markdown_html(tables_md.read_text()), index_href="index.html")
        (report_dir / "tables.html").write_text(page)
        parts.append('<h2>Tables</h2><p><a href="tables.html">Tables 1-5, ours beside the paper\'s</a></p>')
    viewers = _copy_viewers(out_dirs, report_dir)
    if viewers:
        parts.append(
            "<h2>Viewers</h2><p>Self-contained pages that work offline: 3D scenes (drag to orbit) and the "
            "human-study questionnaire.</p><ul>"
            + "".join(f'<li><a href="{rel}">{html.escape(label)}</a></li>' for rel, label in viewers)
            + "</ul>"
        )
    if sections:
        parts.append("<h2>Figures</h2>" + "".join(sections))
    parts.append(
        f"<p>Made by <code>egoego reproduce</code> from the executed notebooks in "
        f"<code>{html.escape(str(summary.get('executed', '')))}</code>.</p>"
    )
    index = report_dir / "index.html"
    index.write_text(_page("EgoEgo reproduction report", "\n".join(parts)))
    return index


def _provenance_line(summary: Mapping[str, Any]) -> str:
    p = summary.get("provenance", {})
    total = sum(r["seconds"] for r in summary["notebooks"]) / 60
    return (
        f"<p>git <code>{html.escape(str(p.get('git')))}</code> (dirty: {html.escape(str(p.get('dirty')))}), "
        f"{total:.1f} minutes in all.</p>"
    )


def report_from_summary(summary_json: Path, report_dir: Path | None = None) -> Path:
    """Rebuild the report from an existing ``summary.<profile>.json`` (no notebook is run)."""
    return write_report(json.loads(Path(summary_json).read_text()), report_dir)
