"""The questionnaire: one self-contained, offline HTML page (inline CSS and JS, nothing loaded from the
network) that a rater opens from disk (``file://``) or from the loopback server (:mod:`.server`).

What the page does:

* asks for a rater id (``?rater=ID`` in the URL fills it in), then shows one question at a time with a
  progress bar: the two motions side by side (and, in study 1, the ego video above them), the
  paper's prompt, and two buttons (keys: left/right arrow or 1/2), enabled after
  ``min_watch_seconds``; "Back" revisits the previous question (the answer is replaced, never doubled);
* presents the questions in an order shuffled per rater (seeded by the study id and the rater id, so
  it is reproducible) and keeps every answer in ``localStorage`` (one entry per study and rater), so
  a reload resumes where the rater was;
* exports the answers as CSV (``rater_id,study,question_id,example_id,source_left,source_right,choice``)
  with a Blob download, and, when served by :mod:`.server`, also POSTs them to ``api/responses``.

Blinding: clip files have opaque names and the page shows only "left" and "right". The CSV needs the
source names, so the page carries them XOR-scrambled with the study id: enough that a rater never
sees them, not a secret from someone who reads the script (as with any browser-based study).
"""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path
from typing import Any

from egoego_lib.atomic import atomic_write
from egoego_lib.study.design import CSV_COLUMNS, StudyKey


def scramble(text: str, key: str) -> str:
    """``text`` XOR the bytes of ``key`` (repeated), base64; the page's ``unscramble`` inverts it."""
    data, k = text.encode("utf-8"), key.encode("utf-8")
    return base64.b64encode(bytes(b ^ k[i % len(k)] for i, b in enumerate(data))).decode("ascii")


def unscramble(token: str, key: str) -> str:
    data, k = base64.b64decode(token), key.encode("utf-8")
    return bytes(b ^ k[i % len(k)] for i, b in enumerate(data)).decode("utf-8")


def page_data(key: StudyKey, title: str, min_watch_seconds: float) -> dict[str, Any]:
    """What the page needs: no source names in clear, no attention flags, no expected answers."""
    return {
        "study_id": key.study_id,
        "study": key.study,
        "title": title,
        "prompt": key.prompt,
        "min_watch_seconds": float(min_watch_seconds),
        "columns": list(CSV_COLUMNS),
        "questions": [
            {
                "id": q.question_id,
                "example": q.example_id,
                "left": q.clip_left,
                "right": q.clip_right,
                "video": q.video,
                "s": scramble(f"{q.source_left}|{q.source_right}", key.study_id),
            }
            for q in key.questions
        ],
    }


def page_html(key: StudyKey, title: str, min_watch_seconds: float = 3.0) -> str:
    data = json.dumps(page_data(key, title, min_watch_seconds), separators=(",", ":"))
    data = data.replace("</", "<\\/")  # never close the <script> early
    intro = _INTRO[key.study]
    return (
        _TEMPLATE.replace("%%TITLE%%", html.escape(title))
        .replace("%%INTRO%%", intro)
        .replace("%%STYLE%%", _CSS)
        .replace("%%SCRIPT%%", _JS)
        .replace("%%DATA%%", data)
    )


def write_page(path: str | Path, key: StudyKey, title: str, min_watch_seconds: float = 3.0) -> Path:
    path = Path(path)
    with atomic_write(path) as f:
        f.write(page_html(key, title, min_watch_seconds))
    return path


_INTRO = {
    1: "<p>Each question shows a short <b>first-person video</b>, filmed by a camera on a person's head, "
    "and two stick-figure animations of a body. Watch them and choose the animation that is the more "
    "plausible motion of the person wearing the camera.</p>",
    2: "<p>Each question shows two short stick-figure animations of a human body. Watch both and choose "
    "the one that looks <b>more natural and realistic</b>.</p>",
}

_TEMPLATE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>%%TITLE%%</title>
<style>%%STYLE%%</style>
</head>
<body>
<main>
<h1>%%TITLE%%</h1>
<section id="start">
%%INTRO%%
<p>Both animations of a question are drawn the same way, from the same camera. There are no right or
wrong answers: go with your impression. Your answers are kept in this browser until you download them,
so you can pause and come back (reload the page).</p>
<label for="rater">Your rater id <input id="rater" autocomplete="off" maxlength="64"
 pattern="[A-Za-z0-9_.@-]{1,64}" placeholder="e.g. r01"></label>
<button id="begin" type="button">Start</button>
<p id="rater-error" class="error" hidden>Use 1 to 64 letters, digits or . _ @ -</p>
</section>
<section id="question" hidden>
<div class="progress"><span id="progress-text"></span><progress id="progress" value="0" max="1"></progress></div>
<div id="ego-panel" hidden><video id="ego" muted loop playsinline preload="auto"></video>
<div class="caption">First-person video</div></div>
<p id="prompt" class="prompt"></p>
<div class="pair">
<figure><video id="video-left" muted loop playsinline preload="auto"></video><figcaption>Left</figcaption></figure>
<figure><video id="video-right" muted loop playsinline preload="auto"></video><figcaption>Right</figcaption></figure>
</div>
<div class="choices">
<button id="choose-left" type="button" disabled>&larr; Left</button>
<button id="choose-right" type="button" disabled>Right &rarr;</button>
</div>
<p class="small"><span id="wait"></span>
<button id="replay" type="button" class="link">Replay</button>
<button id="back" type="button" class="link">Back</button>
<button id="export-partial" type="button" class="link">Download answers so far</button></p>
</section>
<section id="done" hidden>
<p>Thank you! You answered <b id="answered"></b> questions.</p>
<p><button id="export" type="button">Download answers (CSV)</button></p>
<p id="server-status" class="small"></p>
<p class="small">Please send the downloaded file to the researcher.
<button id="again" type="button" class="link">Start with another rater id</button></p>
</section>
</main>
<script type="application/json" id="study-data">%%DATA%%</script>
<script>%%SCRIPT%%</script>
</body>
</html>
"""

_CSS = """
body { font-family: system-ui, sans-serif; margin: 0; background: #fafaf8; color: #222; }
main { max-width: 900px; margin: 0 auto; padding: 1em; }
h1 { font-size: 1.3em; }
.progress { display: flex; gap: 1em; align-items: center; }
.progress progress { flex: 1; height: 0.8em; }
.pair { display: flex; gap: 1em; justify-content: center; }
figure { margin: 0; text-align: center; flex: 1; }
video { width: 100%; max-width: 400px; background: #eee; border: 1px solid #ccc; }
#ego-panel { text-align: center; }
#ego { max-width: 224px; }
.caption, figcaption { font-size: 0.9em; color: #555; }
.prompt { font-weight: 600; text-align: center; }
.choices { display: flex; gap: 2em; justify-content: center; margin: 1em 0; }
.choices button { font-size: 1.2em; padding: 0.5em 2em; }
button { cursor: pointer; }
button:disabled { cursor: default; opacity: 0.5; }
button.link { background: none; border: none; color: #2a5db0; text-decoration: underline; padding: 0 0.5em; }
.small { font-size: 0.85em; color: #555; }
.error { color: #b00020; }
label input { font-size: 1em; margin: 0 0.5em; }
"""

_JS = r"""
(function () {
  "use strict";
  var DATA = JSON.parse(document.getElementById("study-data").textContent);
  var PREFIX = "egoego-study:" + DATA.study_id + ":";
  var RATER_RE = /^[A-Za-z0-9_.@-]{1,64}$/;
  var $ = function (id) { return document.getElementById(id); };
  var state = null, server = false, timer = null, shownAt = 0;

  function fnv1a(s) {
    var h = 0x811c9dc5;
    for (var i = 0; i < s.length; i++) { h ^= s.charCodeAt(i); h = Math.imul(h, 0x01000193) >>> 0; }
    return h >>> 0;
  }
  function mulberry32(a) {
    return function () {
      a = (a + 0x6D2B79F5) >>> 0;
      var t = Math.imul(a ^ (a >>> 15), 1 | a);
      t = (t + Math.imul(t ^ (t >>> 7), 61 | t)) ^ t;
      return ((t ^ (t >>> 14)) >>> 0) / 4294967296;
    };
  }
  function orderFor(rater) {  // Fisher-Yates, seeded by study id and rater id
    var idx = DATA.questions.map(function (_q, i) { return i; });
    var rand = mulberry32(fnv1a(DATA.study_id + "|" + rater));
    for (var i = idx.length - 1; i > 0; i--) {
      var j = Math.floor(rand() * (i + 1)); var t = idx[i]; idx[i] = idx[j]; idx[j] = t;
    }
    return idx;
  }
  function unscramble(token) {
    var bin = atob(token), key = new TextEncoder().encode(DATA.study_id);
    var bytes = new Uint8Array(bin.length);
    for (var i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i) ^ key[i % key.length];
    return new TextDecoder().decode(bytes).split("|");
  }
  function save() {
    try {
      localStorage.setItem(PREFIX + "rater:" + state.rater, JSON.stringify(state));
      localStorage.setItem(PREFIX + "current", state.rater);
    } catch (e) { /* storage full or disabled: answers stay in memory */ }
  }
  function restore(rater) {
    try {
      var s = JSON.parse(localStorage.getItem(PREFIX + "rater:" + rater) || "null");
      if (s && s.rater === rater && s.order && s.order.length === DATA.questions.length) return s;
    } catch (e) { /* unreadable entry: start afresh */ }
    return { rater: rater, order: orderFor(rater), answers: {}, pos: 0 };
  }
  function show(id) {
    ["start", "question", "done"].forEach(function (s) { $(s).hidden = s !== id; });
  }
  function question() { return DATA.questions[state.order[state.pos]]; }
  function answeredCount() { return Object.keys(state.answers).length; }

  function setVideo(el, src) {
    if (el.getAttribute("src") !== src) { el.setAttribute("src", src); el.load(); }
  }
  function replay() {
    ["ego", "video-left", "video-right"].forEach(function (id) {
      var v = $(id);
      if (!v.getAttribute("src")) return;
      try { v.currentTime = 0; } catch (e) { /* not loaded yet */ }
      var p = v.play(); if (p && p.catch) p.catch(function () {});
    });
  }
  function enable(on) { $("choose-left").disabled = !on; $("choose-right").disabled = !on; }

  function render() {
    if (state.pos >= DATA.questions.length) { finish(); return; }
    show("question");
    var q = question(), n = DATA.questions.length;
    $("progress-text").textContent = "Question " + (state.pos + 1) + " of " + n;
    $("progress").max = n; $("progress").value = state.pos;
    $("prompt").textContent = DATA.prompt;
    $("ego-panel").hidden = !q.video;
    if (q.video) setVideo($("ego"), q.video); else $("ego").removeAttribute("src");
    setVideo($("video-left"), q.left); setVideo($("video-right"), q.right);
    replay();
    $("back").hidden = state.pos === 0;
    enable(false); shownAt = Date.now();
    if (timer) clearInterval(timer);
    var tick = function () {
      var left = DATA.min_watch_seconds - (Date.now() - shownAt) / 1000;
      if (left <= 0) { enable(true); $("wait").textContent = ""; clearInterval(timer); timer = null; }
      else $("wait").textContent = "Please watch both motions (" + Math.ceil(left) + " s)";
    };
    timer = setInterval(tick, 200); tick();
  }
  function choose(side) {
    if ($("choose-left").disabled || state.pos >= DATA.questions.length) return;
    state.answers[question().id] = { choice: side, t: Date.now() };
    state.pos += 1; save(); render();
  }
  function csv() {
    var lines = [DATA.columns.join(",")];
    state.order.forEach(function (i) {
      var q = DATA.questions[i], a = state.answers[q.id];
      if (!a) return;
      var s = unscramble(q.s);
      lines.push([state.rater, DATA.study, q.id, q.example, s[0], s[1], a.choice].join(","));
    });
    return lines.join("\n") + "\n";
  }
  function download() {
    var blob = new Blob([csv()], { type: "text/csv" });
    var a = document.createElement("a");
    a.href = URL.createObjectURL(blob);
    a.download = "responses-" + DATA.study_id + "-" + state.rater + ".csv";
    document.body.appendChild(a); a.click();
    setTimeout(function () { URL.revokeObjectURL(a.href); a.remove(); }, 1000);
  }
  function post() {
    if (!server) return;
    $("server-status").textContent = "Saving on the study server...";
    fetch("api/responses", { method: "POST", headers: { "Content-Type": "text/csv" }, body: csv() })
      .then(function (r) { return r.json().then(function (j) { return { ok: r.ok, j: j }; }); })
      .then(function (res) {
        $("server-status").textContent = res.ok ? "Saved on the study server (" + res.j.rows + " answers)."
          : "The server refused the answers: " + res.j.error + " Please download them instead.";
        $("server-status").dataset.saved = res.ok ? "yes" : "no";
      })
      .catch(function () { $("server-status").textContent = "Could not reach the study server; please download."; });
  }
  function finish() {
    if (timer) { clearInterval(timer); timer = null; }
    ["ego", "video-left", "video-right"].forEach(function (id) { $(id).pause(); });
    show("done"); $("answered").textContent = String(answeredCount());
    serverCheck.then(function (ok) { server = ok; post(); });
  }
  function begin() {
    var r = $("rater").value.trim();
    if (!RATER_RE.test(r)) { $("rater-error").hidden = false; return; }
    $("rater-error").hidden = true;
    state = restore(r); save(); render();
  }

  $("begin").addEventListener("click", begin);
  $("rater").addEventListener("keydown", function (e) { if (e.key === "Enter") begin(); });
  $("choose-left").addEventListener("click", function () { choose("left"); });
  $("choose-right").addEventListener("click", function () { choose("right"); });
  $("replay").addEventListener("click", replay);
  $("back").addEventListener("click", function () { if (state.pos > 0) { state.pos -= 1; save(); render(); } });
  $("export").addEventListener("click", download);
  $("export-partial").addEventListener("click", download);
  $("again").addEventListener("click", function () {
    try { localStorage.removeItem(PREFIX + "current"); } catch (e) { /* ignore */ }
    state = null; $("rater").value = ""; show("start");
  });
  document.addEventListener("keydown", function (e) {
    if ($("question").hidden) return;
    if (e.key === "ArrowLeft" || e.key === "1") choose("left");
    if (e.key === "ArrowRight" || e.key === "2") choose("right");
  });

  var serverCheck = location.protocol !== "http:" ? Promise.resolve(false) :
    fetch("api/status").then(function (r) { return r.ok ? r.json() : null; })
      .then(function (j) { return !!(j && j.study_id === DATA.study_id); })
      .catch(function () { return false; });
  serverCheck.then(function (ok) { server = ok; document.body.dataset.server = ok ? "yes" : "no"; });
  var fromUrl = new URLSearchParams(location.search).get("rater");
  var current = null;
  try { current = localStorage.getItem(PREFIX + "current"); } catch (e) { current = null; }
  if (fromUrl && RATER_RE.test(fromUrl)) { $("rater").value = fromUrl; }
  else if (current && RATER_RE.test(current)) { state = restore(current); render(); }
  document.body.dataset.ready = "yes";
})();
"""
