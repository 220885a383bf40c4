"""The questionnaire in a real browser: headless Chromium (Debian's /usr/bin/chromium) driven by
Playwright opens the page from file:// and from the loopback server, answers every question by
clicking (and by keyboard), survives a reload, exports the CSV (a captured download, or the server's
saved copy), and the analysis reads that file: every row must match the key and the clicks.

Skipped, with the reason, only where Chromium or Playwright is missing: install them with
``scripts/install_browser.sh`` (Debian's chromium package; playwright from environment.txt; Playwright
never downloads a browser here)."""

from __future__ import annotations

import csv
import shutil
from pathlib import Path

import pytest

from egoego_lib.study.analysis import AnalysisOptions, analyze
from egoego_lib.study.build import KEY_FILE, RATER_DIR, StudyConfig, build_study
from egoego_lib.study.design import CSV_COLUMNS, StudyKey
from egoego_lib.study.render import RenderStyle
from egoego_lib.study.server import StudyServer
from tests.integration.test_study_build import ego_examples
from tests.unit.test_study_design import toy_examples, toy_sources

CHROMIUM = Path("/usr/bin/chromium")
if not CHROMIUM.exists():
    pytest.skip(
        f"{CHROMIUM} not found: install Debian's chromium (scripts/install_browser.sh) to run the browser test",
        allow_module_level=True,
    )
sync_api = pytest.importorskip(
    "playwright.sync_api", reason="playwright is not installed: pip install -r environment.txt (playwright)"
)
ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--autoplay-policy=no-user-gesture-required",
]
STYLE = RenderStyle(width=96, height=72, fps=10, supersample=1)


@pytest.fixture(scope="module")
def browser_context(tmp_path_factory):
    """One Chromium for the module, its own profile folder; every request outside file:// and the
    loopback address is aborted and recorded (the page must load nothing from the network)."""
    profile = tmp_path_factory.mktemp("chromium-profile")
    outside: list[str] = []
    with sync_api.sync_playwright() as p:
        context = p.chromium.launch_persistent_context(
            str(profile),
            executable_path=str(CHROMIUM),
            headless=True,
            args=ARGS,
            accept_downloads=True,
            viewport={"width": 900, "height": 700},
        )

        def guard(route):
            url = route.request.url
            if url.startswith(("file://", "http://127.0.0.1", "blob:", "data:")):
                route.continue_()
            else:
                outside.append(url)
                route.abort()

        context.route("**/*", guard)
        yield context, outside
        context.close()


def _question_of(page, key: StudyKey):
    left = page.get_attribute("#video-left", "src")
    right = page.get_attribute("#video-right", "src")
    matches = [q for q in key.questions if (q.clip_left, q.clip_right) == (left, right)]
    assert len(matches) == 1, f"the page shows clips {left}, {right} that are not one question of the key"
    return matches[0]


def _answer(page, key: StudyKey, index: int) -> tuple[str, str]:
    """Answer the shown question: attention checks correctly, the others left/right alternately."""
    q = _question_of(page, key)
    side = q.expected if q.attention else ("left" if index % 2 == 0 else "right")
    page.click(f"#choose-{side}:enabled")
    return q.question_id, side


def _read_csv(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        reader = csv.DictReader(f)
        assert tuple(reader.fieldnames or ()) == CSV_COLUMNS
        return list(reader)


def _check_rows(rows, key: StudyKey, rater: str, clicked: dict[str, str]) -> None:
    assert len(rows) == len(key.questions) == len(clicked)
    by_id = key.by_id
    for r in rows:
        q = by_id[r["question_id"]]
        assert r["rater_id"] == rater and r["study"] == str(key.study)
        assert (r["example_id"], r["source_left"], r["source_right"]) == (
            q.example_id,
            q.source_left,
            q.source_right,
        )
        assert r["choice"] == clicked[q.question_id]


def test_rater_answers_every_question_from_file_and_exports_the_csv(browser_context, tmp_path):
    context, outside = browser_context
    # 1.5 s: long enough that a loaded machine cannot let it pass between showing the question and the
    # first check below (0.4 s did under a load of 6 on 2 cores).
    config = StudyConfig(study=1, attention_checks=2, min_watch_seconds=1.5, style=STYLE)
    built = build_study(
        tmp_path / "study", ego_examples(tmp_path, 2, 20), toy_sources(), config, progress=False
    )
    key = built.key
    n = len(key.questions)
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(built.page.as_uri())
    page.fill("#rater", "r01")
    page.click("#begin")
    page.wait_for_selector("#question:not([hidden])")
    assert page.is_disabled("#choose-left"), "answers must wait min_watch_seconds"
    assert page.text_content("#progress-text") == f"Question 1 of {n}"
    # Videos decode (H.264 in Debian's Chromium): the two motions and, in study 1, the ego video.
    page.wait_for_function(
        "['video-left', 'video-right', 'ego'].every(id => document.getElementById(id).videoWidth > 0)",
        timeout=10000,
    )
    assert page.is_visible("#ego")
    clicked: dict[str, str] = {}
    last = ""
    for i in range(n // 2):
        last, side = _answer(page, key, i)
        clicked[last] = side
    # A reload resumes at the next unanswered question with the answers kept.
    page.reload()
    page.wait_for_selector("#question:not([hidden])")
    assert page.text_content("#progress-text") == f"Question {n // 2 + 1} of {n}"
    # Back to the last answered question and change the answer: replaced, not doubled.
    page.click("#back")
    q = _question_of(page, key)
    assert q.question_id == last
    side = q.expected if q.attention else {"left": "right", "right": "left"}[clicked[last]]
    page.click(f"#choose-{side}:enabled")
    clicked[last] = side
    assert page.text_content("#progress-text") == f"Question {n // 2 + 1} of {n}"
    for i in range(n // 2, n):
        qid, side = _answer(page, key, i)
        clicked[qid] = side
    page.wait_for_selector("#done:not([hidden])")
    assert page.text_content("#answered") == str(n)
    with page.expect_download() as download:
        page.click("#export")
    saved = tmp_path / "downloaded.csv"
    download.value.save_as(saved)
    assert download.value.suggested_filename == f"responses-{key.study_id}-r01.csv"
    rows = _read_csv(saved)
    _check_rows(rows, key, "r01", clicked)
    result = analyze([saved], StudyKey.load(tmp_path / "study" / KEY_FILE), AnalysisOptions(bootstrap=0))
    assert result["issues"] == [] and result["counts"]["rows_counted"] == n
    assert result["attention"]["raters"]["r01"]["kept"]
    assert result["counts"]["judgments"] == sum(not q.attention for q in key.questions)
    assert not errors, errors
    assert not outside, f"the page tried to load {outside}"
    page.close()


def test_rater_answers_by_keyboard_on_the_loopback_server_which_saves_the_answers(browser_context, tmp_path):
    context, outside = browser_context
    config = StudyConfig(study=2, attention_checks=1, min_watch_seconds=0.0, style=STYLE)
    out = tmp_path / "served"
    built = build_study(out, toy_examples(1, 20), toy_sources(), config, progress=False)
    key = built.key
    with StudyServer(out) as server:
        page = context.new_page()
        page.goto(server.url + "?rater=r02")
        page.wait_for_function("document.body.dataset.server === 'yes'")
        page.click("#begin")
        clicked = {}
        for i in range(len(key.questions)):
            page.wait_for_selector("#choose-left:enabled")
            q = _question_of(page, key)
            side = q.expected if q.attention else ("left" if i % 3 else "right")
            page.keyboard.press("ArrowLeft" if side == "left" else "ArrowRight")
            clicked[q.question_id] = side
            if i + 1 < len(key.questions):
                page.wait_for_function(
                    f"document.getElementById('progress-text').textContent.startsWith('Question {i + 2} ')"
                )
        page.wait_for_selector("#server-status[data-saved='yes']", timeout=10000)
        page.close()
    saved = sorted((out / "responses").glob("r02-*.csv"))
    assert len(saved) == 1
    _check_rows(_read_csv(saved[0]), key, "r02", clicked)
    result = analyze(saved, key, AnalysisOptions(bootstrap=0))
    assert result["issues"] == [] and result["counts"]["raters_kept"] == 1
    assert not (out / RATER_DIR / KEY_FILE).exists()
    assert not outside, f"the page tried to load {outside}"
    shutil.rmtree(out / "responses")
