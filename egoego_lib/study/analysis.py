"""Analysis of a study's answers: validated reading, attention screening, pairwise preferences with
exact tests, Bradley-Terry strengths, rater agreement, and the comparison with the paper.

Reading (:func:`read_responses`). Every CSV row is checked against the key; a row with any problem
is reported as an :class:`Issue` with its file and line and is *not counted*: malformed rows (wrong
field count, empty or invalid rater id, a choice other than ``left``/``right``), rows of another study,
question ids not in the key, unknown source names, sources or example ids that contradict the key's
question (e.g. left and right swapped), and repeated answers of one rater to one question (the first
answer counts; each later one is reported with where the first was). Blank lines are skipped.

Attention rule (:class:`AnalysisOptions`). A rater is kept if they answered at least
``min_attention_answered`` attention checks and failed at most ``max_attention_failures`` of them
(defaults 1 and 0: one wrong attention answer drops the rater). Only kept raters' answers to the
comparison questions enter the statistics; attention checks never do.

Statistics, per unordered pair of sources oriented as the key lists them (EgoEgo first):
* the preference rate of the first source, its Wilson 95 % interval and the two-sided exact binomial
  p-value against 50 % (``scipy.stats.binomtest``). Both treat judgments as independent; the rater
  bootstrap interval (resampling raters with replacement) allows for raters who differ;
* Bradley-Terry log-strengths (``P(i beats j) = sigmoid(theta_i - theta_j)``, centred to mean 0), fitted by
  Newton's method with ``bt_prior`` pseudo-wins added to both directions of every pair (keeps the fit
  finite when a source never loses), with observed-information standard errors and rater-bootstrap
  percentile intervals; ``p_beats_reference`` = sigmoid(theta - theta_ground_truth);
* Fleiss' kappa (the version for a varying number of raters per item) over comparison questions
  answered by at least two kept raters, categories left/right, with a bootstrap over questions.
"""

from __future__ import annotations

import csv
import math
import re
from collections import Counter, defaultdict
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from egoego_lib.eval.report import markdown_table
from egoego_lib.study.design import (
    ATTENTION_SOURCE,
    CHOICES,
    CSV_COLUMNS,
    GROUND_TRUTH,
    SOURCE_LABELS,
    StudyKey,
    source_pairs,
)
from egoego_lib.study.paper import PAPER_HUMAN_STUDY, PAPER_NOTE

RATER_ID = re.compile(r"^[A-Za-z0-9_.@-]{1,64}$")
SIMULATED_PREFIX = "sim-"
"""Rater ids of simulated raters start with this (see :mod:`.simulate`)."""


@dataclass(frozen=True)
class Issue:
    """A problem with one line of a response file; that line is not counted."""

    file: str
    line: int
    kind: str
    """``bad_header``, ``malformed``, ``wrong_study``, ``unknown_question``, ``unknown_source``,
    ``contradicts_key`` or ``duplicate``."""
    message: str

    def __str__(self) -> str:
        return f"{self.file}:{self.line}: {self.kind}: {self.message}"


@dataclass(frozen=True)
class Response:
    """One counted answer."""

    rater_id: str
    question_id: str
    choice: str
    file: str
    line: int


@dataclass(frozen=True)
class AnalysisOptions:
    """How answers are screened and how uncertainty is estimated."""

    max_attention_failures: int = 0
    """A rater who failed more attention checks than this is dropped."""
    min_attention_answered: int = 1
    """A rater who answered fewer attention checks than this is dropped (0: keep raters who saw none)."""
    bootstrap: int = 1000
    """Bootstrap resamples (raters for rates and strengths, questions for kappa); 0 = none."""
    confidence: float = 0.95
    bt_prior: float = 0.5
    """Pseudo-wins added to each direction of every pair in the Bradley-Terry fit."""
    seed: int = 0


def read_responses(paths: Sequence[str | Path], key: StudyKey) -> tuple[list[Response], list[Issue], int]:
    """Counted answers, issues (file, line) and the number of data rows read, over all files."""
    questions = key.by_id
    known = set(key.source_names) | {ATTENTION_SOURCE}
    rows: list[Response] = []
    issues: list[Issue] = []
    first_seen: dict[tuple[str, str], tuple[str, int, str]] = {}
    read = 0
    for path in paths:
        name = str(path)
        try:
            data = Path(path).read_bytes()
        except OSError as e:
            issues.append(Issue(name, 0, "malformed", f"unreadable file ({e.strerror or e})"))
            continue
        lines, undecodable = _decode_lines(data)
        for line, msg in undecodable:
            issues.append(Issue(name, line, "malformed", msg))
            read += line > 1
        reader = csv.reader(lines)
        header = next(reader, None)
        if header is None or not any(h.strip() for h in header):
            issues.append(Issue(name, 0, "malformed", "empty file (no header)"))
            continue
        header = [h.strip() for h in header]
        extra = [h for h in header if h not in CSV_COLUMNS]
        if extra and sorted(h for h in header if h in CSV_COLUMNS) == sorted(CSV_COLUMNS):
            # Columns beyond the seven (a spreadsheet's notes, a timestamp) are ignored; the rows still count.
            issues.append(
                Issue(
                    name, 1, "extra_columns", f"columns {','.join(extra)} are not used (ignored; rows kept)"
                )
            )
        elif sorted(header) != sorted(CSV_COLUMNS):
            rest = sum(1 for r in reader if any(f.strip() for f in r))
            issues.append(
                Issue(
                    name,
                    1,
                    "bad_header",
                    f"expected columns {','.join(CSV_COLUMNS)}, got {','.join(header)}; "
                    f"the file's {rest} rows are not counted",
                )
            )
            read += rest
            continue
        for fields in reader:
            line = reader.line_num
            if not any(f.strip() for f in fields):
                continue
            read += 1
            problems = _row_problems(fields, header, key, questions, known)
            if problems:
                issues += [Issue(name, line, kind, msg) for kind, msg in problems]
                continue
            row = dict(zip(header, (f.strip() for f in fields), strict=True))
            row = {k: v for k, v in row.items() if k in CSV_COLUMNS}
            ident = (row["rater_id"], row["question_id"])
            if ident in first_seen:
                f0, l0, c0 = first_seen[ident]
                same = "the same" if c0 == row["choice"] else "a different"
                issues.append(
                    Issue(
                        name,
                        line,
                        "duplicate",
                        f"rater {ident[0]} already answered {ident[1]} at {f0}:{l0} "
                        f"({same} choice); only the first answer counts",
                    )
                )
                continue
            first_seen[ident] = (name, line, row["choice"])
            rows.append(Response(row["rater_id"], row["question_id"], row["choice"], name, line))
    return rows, issues, read


def _decode_lines(data: bytes) -> tuple[list[str], list[tuple[int, str]]]:
    """The file's lines as text, and (line, message) for each line that is not UTF-8 (left blank, so one
    bad byte costs one row, not the file)."""
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    lines: list[str] = []
    bad: list[tuple[int, str]] = []
    for i, raw in enumerate(data.split(b"\n"), 1):
        try:
            lines.append(raw.decode("utf-8").rstrip("\r"))
        except UnicodeDecodeError as e:
            lines.append("")
            bad.append(
                (i, f"not UTF-8 text (byte 0x{raw[e.start]:02x} at column {e.start + 1}); row not counted")
            )
    return lines, bad


def _row_problems(fields, header, key: StudyKey, questions, known) -> list[tuple[str, str]]:
    if len(fields) != len(header):
        return [("malformed", f"{len(fields)} fields, expected {len(header)}")]
    row = dict(zip(header, (f.strip() for f in fields), strict=True))
    out = []
    if not RATER_ID.match(row["rater_id"]):
        out.append(("malformed", f"rater_id {row['rater_id']!r}: need 1-64 of letters, digits, . _ @ -"))
    if row["choice"] not in CHOICES:
        out.append(("malformed", f"choice {row['choice']!r}: must be 'left' or 'right'"))
    if row["study"] != str(key.study):
        out.append(
            ("wrong_study", f"study {row['study']!r}, but the key is study {key.study} ({key.study_id})")
        )
    unknown = [s for s in (row["source_left"], row["source_right"]) if s not in known]
    if unknown:
        out.append(("unknown_source", f"source(s) {unknown} not in the key ({sorted(known)})"))
    q = questions.get(row["question_id"])
    if q is None:
        out.append(
            ("unknown_question", f"question_id {row['question_id']!r} is not in the key ({key.study_id})")
        )
    elif not unknown:
        got = (row["example_id"], row["source_left"], row["source_right"])
        want = (q.example_id, q.source_left, q.source_right)
        if got != want:
            out.append(
                (
                    "contradicts_key",
                    f"{q.question_id}: example/left/right {'/'.join(got)} but the key says {'/'.join(want)}",
                )
            )
    return out


# --- statistics --------------------------------------------------------------------------------------
def wilson_interval(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``k / n`` (``(nan, nan)`` for ``n = 0``)."""
    if n == 0:
        return math.nan, math.nan
    z = float(stats.norm.ppf(1 - (1 - confidence) / 2))
    p = k / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    # Exact at the ends (the formula gives 0 and 1 there up to rounding).
    return (0.0 if k == 0 else max(0.0, centre - half)), (1.0 if k == n else min(1.0, centre + half))


def binomial_p_value(k: int, n: int) -> float:
    """Two-sided exact binomial test of ``k`` successes in ``n`` against 1/2."""
    return float(stats.binomtest(k, n, 0.5, alternative="two-sided").pvalue) if n else math.nan


def bradley_terry(
    wins: np.ndarray, prior: float = 0.5, tol: float = 1e-10, max_iter: int = 100
) -> tuple[np.ndarray, np.ndarray, bool]:
    """Bradley-Terry log-strengths (centred) from ``wins[i, j]`` = times i beat j, their covariance (from
    the observed information, centred parametrisation) and whether Newton's method converged.

    Maximizes ``sum_ij w_ij log sigmoid(theta_i - theta_j)`` with ``w = wins + prior`` off the diagonal,
    ``theta_0`` held at 0 while iterating (the likelihood fixes only differences), step halving when a
    step does not increase it."""
    w = np.asarray(wins, dtype=np.float64).copy()
    S = len(w)
    off = ~np.eye(S, dtype=bool)
    w[off] += prior
    w[~off] = 0.0
    n = w + w.T

    def loglik(theta: np.ndarray) -> float:
        d = theta[:, None] - theta[None, :]
        return float((w * -np.logaddexp(0.0, -d))[off].sum())

    def grad_hess(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p = 1.0 / (1.0 + np.exp(-(theta[:, None] - theta[None, :])))
        g = (w - n * p).sum(1)
        v = n * p * (1 - p)
        v[~off] = 0.0
        return g, v - np.diag(v.sum(1))

    theta = np.zeros(S)
    converged = False
    current = loglik(theta)
    for _ in range(max_iter):
        g, h = grad_hess(theta)
        step = np.zeros(S)
        step[1:] = np.linalg.solve(h[1:, 1:], -g[1:])
        t = 1.0
        while t > 1e-8:
            candidate = theta + t * step
            value = loglik(candidate)
            if value >= current - 1e-12:
                break
            t /= 2
        theta, current = candidate, value
        if np.abs(t * step).max() < tol:
            converged = True
            break
    theta = theta - theta.mean()
    _, h = grad_hess(theta)
    return theta, np.linalg.pinv(-h), converged


def fleiss_kappa(counts: np.ndarray) -> float:
    """Fleiss' kappa of ``counts[item, category]`` (raters per item may vary; items with < 2 ignored)."""
    counts = np.asarray(counts, dtype=np.float64)
    n = counts.sum(1)
    counts, n = counts[n >= 2], n[n >= 2]
    if len(counts) == 0:
        return math.nan
    p_item = ((counts * (counts - 1)).sum(1) / (n * (n - 1))).mean()
    p_cat = counts.sum(0) / n.sum()
    p_e = float((p_cat**2).sum())
    return math.nan if p_e >= 1.0 else float((p_item - p_e) / (1 - p_e))


def kappa_label(kappa: float) -> str:
    """Landis and Koch's words for a kappa."""
    if math.isnan(kappa):
        return "undefined"
    for bound, word in (
        (0.0, "poor"),
        (0.2, "slight"),
        (0.4, "fair"),
        (0.6, "moderate"),
        (0.8, "substantial"),
    ):
        if kappa <= bound:
            return word
    return "almost perfect"


def _clean(value: Any) -> Any:
    """JSON-safe: NaN -> None, numpy scalars -> Python."""
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _percentile_ci(samples: np.ndarray, confidence: float) -> list[float]:
    a = (1 - confidence) / 2 * 100
    return [float(np.nanpercentile(samples, a)), float(np.nanpercentile(samples, 100 - a))]


def attention_screen(
    rows: Sequence[Response], key: StudyKey, options: AnalysisOptions
) -> dict[str, dict[str, Any]]:
    """Per rater: answers, attention checks answered and failed, kept or not and why."""
    questions = key.by_id
    out: dict[str, dict[str, Any]] = {}
    for r in rows:
        s = out.setdefault(
            r.rater_id, {"answers": 0, "attention_answered": 0, "attention_failed": 0, "left": 0}
        )
        q = questions[r.question_id]
        if q.attention:
            s["attention_answered"] += 1
            s["attention_failed"] += int(r.choice != q.expected)
        else:
            s["answers"] += 1
            s["left"] += int(r.choice == "left")
    for s in out.values():
        if s["attention_answered"] < options.min_attention_answered:
            s["kept"], s["reason"] = False, f"answered {s['attention_answered']} attention checks"
        elif s["attention_failed"] > options.max_attention_failures:
            s["kept"], s["reason"] = (
                False,
                f"failed {s['attention_failed']} of {s['attention_answered']} attention checks",
            )
        else:
            s["kept"], s["reason"] = True, ""
        s["left_rate"] = s.pop("left") / s["answers"] if s["answers"] else None
    return out


def analyze(
    responses: Sequence[str | Path], key: StudyKey, options: AnalysisOptions = AnalysisOptions()
) -> dict[str, Any]:
    """Read, screen and analyze response files against a key; a JSON-ready result (see module docs)."""
    rows, issues, read = read_responses(responses, key)
    raters = attention_screen(rows, key, options)
    kept = sorted(r for r, s in raters.items() if s["kept"])
    questions = key.by_id
    names = key.source_names
    index = {s: i for i, s in enumerate(names)}
    S, conf = len(names), options.confidence
    pairs = source_pairs(names)
    comparison_ids = sorted(q.question_id for q in key.questions if not q.attention)
    qindex = {qid: i for i, qid in enumerate(comparison_ids)}

    # Per kept rater: win matrix and left/right counts per comparison question.
    wins_r = np.zeros((len(kept), S, S))
    answers_q = np.zeros((len(comparison_ids), 2))
    examples_per_pair: dict[tuple[str, str], set[str]] = defaultdict(set)
    rid = {r: i for i, r in enumerate(kept)}
    judgments = 0
    for r in rows:
        q = questions[r.question_id]
        if q.attention or r.rater_id not in rid:
            continue
        winner, loser = (
            (q.source_left, q.source_right) if r.choice == "left" else (q.source_right, q.source_left)
        )
        wins_r[rid[r.rater_id], index[winner], index[loser]] += 1
        answers_q[qindex[r.question_id], CHOICES.index(r.choice)] += 1
        examples_per_pair[tuple(sorted((winner, loser), key=index.__getitem__))].add(q.example_id)
        judgments += 1
    wins = wins_r.sum(0)

    rng = np.random.default_rng(options.seed)
    B = options.bootstrap if len(kept) > 1 else 0
    boot_wins = None
    if B:
        draws = rng.integers(0, len(kept), size=(B, len(kept)))
        weights = np.stack([np.bincount(d, minlength=len(kept)) for d in draws]).astype(np.float64)
        boot_wins = np.einsum("br,rij->bij", weights, wins_r)

    pair_rows = []
    for a, b in pairs:
        i, j = index[a], index[b]
        k, n = int(wins[i, j]), int(wins[i, j] + wins[j, i])
        row = {
            "first": a,
            "second": b,
            "n": n,
            "wins_first": k,
            "rate_first": k / n if n else math.nan,
            "wilson_ci": list(wilson_interval(k, n, conf)),
            "p_value": binomial_p_value(k, n),
            "examples": len(examples_per_pair[(a, b)]),
            "bootstrap_ci": [math.nan, math.nan],
        }
        if boot_wins is not None and n:
            tot = boot_wins[:, i, j] + boot_wins[:, j, i]
            row["bootstrap_ci"] = _percentile_ci(
                np.where(tot > 0, boot_wins[:, i, j] / np.maximum(tot, 1), np.nan), conf
            )
        pair_rows.append(row)

    bt = {
        "reference": GROUND_TRUTH if GROUND_TRUTH in index else names[-1],
        "prior": options.bt_prior,
        "sources": {},
    }
    if judgments:
        theta, cov, converged = bradley_terry(wins, options.bt_prior)
        ref = index[bt["reference"]]
        boot_theta = (
            np.stack([bradley_terry(w, options.bt_prior)[0] for w in boot_wins])
            if boot_wins is not None
            else None
        )
        for s, i in index.items():
            diff_se = math.sqrt(max(cov[i, i] + cov[ref, ref] - 2 * cov[i, ref], 0.0))
            entry = {
                "log_strength": float(theta[i]),
                "se": math.sqrt(max(cov[i, i], 0.0)),
                "ci": [math.nan, math.nan],
                "vs_reference": float(theta[i] - theta[ref]),
                "vs_reference_se": diff_se,
                "p_beats_reference": float(1 / (1 + math.exp(-(theta[i] - theta[ref])))),
            }
            if boot_theta is not None:
                entry["ci"] = _percentile_ci(boot_theta[:, i], conf)
            bt["sources"][s] = entry
        bt["converged"] = converged

    kappa = fleiss_kappa(answers_q)
    multi = answers_q[answers_q.sum(1) >= 2]
    kappa_ci = [math.nan, math.nan]
    if options.bootstrap and len(multi) > 1:
        picks = rng.integers(0, len(multi), size=(options.bootstrap, len(multi)))
        kappa_ci = _percentile_ci(np.array([fleiss_kappa(multi[p]) for p in picks]), conf)

    simulated = sorted(r for r in raters if r.startswith(SIMULATED_PREFIX))
    result = {
        "_meta": {
            "study_id": key.study_id,
            "study": key.study,
            "files": [str(p) for p in responses],
            "simulated": bool(simulated),
            "simulated_raters": len(simulated),
            "note": (
                "SIMULATED raters (ids 'sim-...'): these numbers exercise the analysis, they are not human judgments"
                if simulated
                else ""
            ),
            "stand_ins": key.stand_ins,
            "options": asdict(options),
        },
        "counts": {
            "rows_read": read,
            "rows_counted": len(rows),
            "rows_rejected": read - len(rows),
            "issues": len(issues),
            "raters": len(raters),
            "raters_kept": len(kept),
            "judgments": judgments,
            "questions": len(comparison_ids),
            "attention_questions": sum(q.attention for q in key.questions),
        },
        "issues": [asdict(i) for i in issues],
        "attention": {
            "rule": f"keep a rater who answered >= {options.min_attention_answered} attention checks and failed "
            f"<= {options.max_attention_failures}",
            "dropped": sorted(r for r, s in raters.items() if not s["kept"]),
            "raters": raters,
        },
        "pairs": pair_rows,
        "bradley_terry": bt,
        "agreement": {
            "fleiss_kappa": kappa,
            "ci": kappa_ci,
            "items": len(multi),
            "raters_per_item": float(multi.sum(1).mean()) if len(multi) else math.nan,
            "interpretation": kappa_label(kappa),
        },
        "paper": paper_comparison(pair_rows, key.study),
    }
    return _clean(result)


def paper_comparison(pair_rows: Sequence[Mapping[str, Any]], study: int) -> dict[str, Any]:
    """The paper's reported preferences for this study beside ours (``None`` where a pair was not asked)."""
    by_pair = {(r["first"], r["second"]): r for r in pair_rows}
    rows = []
    for first, second, value in PAPER_HUMAN_STUDY[study]["rows"]:
        ours = by_pair.get((first, second))
        flipped = by_pair.get((second, first))
        rate, ci, n = None, [None, None], 0
        if ours and ours["n"]:
            rate, ci, n = ours["rate_first"], ours["wilson_ci"], ours["n"]
        elif flipped and flipped["n"]:
            rate, ci, n = (
                1 - flipped["rate_first"],
                [1 - flipped["wilson_ci"][1], 1 - flipped["wilson_ci"][0]],
                flipped["n"],
            )
        inside = None if rate is None else bool(ci[0] <= value <= ci[1])
        rows.append(
            {
                "first": first,
                "second": second,
                "paper": value,
                "ours": rate,
                "wilson_ci": ci,
                "n": n,
                "paper_in_ci": inside,
            }
        )
    return {"rows": rows, "note": PAPER_NOTE}


def summary_markdown(result: Mapping[str, Any], labels: Mapping[str, str] = SOURCE_LABELS) -> str:
    """A readable summary of :func:`analyze`'s result (sources named by ``labels``)."""
    meta, counts = result["_meta"], result["counts"]

    def name(source: str) -> str:
        return labels.get(source, source)

    def pct(x: float | None) -> str:
        return "n/a" if x is None else f"{100 * x:.0f} %"

    def ci(c: Sequence[float | None]) -> str:
        return "n/a" if c[0] is None else f"[{100 * c[0]:.0f}, {100 * c[1]:.0f}]"

    out = [f"## Study {meta['study']} ({meta['study_id']})", ""]
    if meta["simulated"]:
        out += [f"**{meta['note']}** ({meta['simulated_raters']} simulated raters)", ""]
    if meta["stand_ins"]:
        out += ["**Stand-in sources:** " + "; ".join(f"{k}: {v}" for k, v in meta["stand_ins"].items()), ""]
    out += [
        f"{counts['rows_read']} rows read, {counts['rows_counted']} counted, {counts['rows_rejected']} rejected "
        f"({counts['issues']} issues); {counts['raters']} raters, {counts['raters_kept']} kept "
        f"({result['attention']['rule']}); {counts['judgments']} judgments.",
        "",
    ]
    if result["attention"]["dropped"]:
        reasons = [
            f"{r} ({result['attention']['raters'][r]['reason']})" for r in result["attention"]["dropped"]
        ]
        out += ["Dropped by the attention checks: " + ", ".join(reasons) + ".", ""]
    rows = [
        [
            f"{name(r['first'])} vs {name(r['second'])}",
            r["n"],
            pct(r["rate_first"]),
            ci(r["wilson_ci"]),
            ci(r["bootstrap_ci"]),
            "n/a" if r["p_value"] is None else f"{r['p_value']:.2g}",
        ]
        for r in result["pairs"]
    ]
    out += [
        markdown_table(["pair", "n", "first preferred", "Wilson 95 %", "rater bootstrap", "exact p"], rows),
        "",
    ]
    bt = result["bradley_terry"]
    if bt["sources"]:
        rows = [
            [
                name(s),
                f"{v['log_strength']:+.2f}",
                "n/a" if v["ci"][0] is None else f"[{v['ci'][0]:+.2f}, {v['ci'][1]:+.2f}]",
                f"{v['se']:.2f}",
                pct(v["p_beats_reference"]),
            ]
            for s, v in sorted(bt["sources"].items(), key=lambda kv: -kv[1]["log_strength"])
        ]
        out += [
            markdown_table(
                [
                    "source",
                    "Bradley-Terry log-strength",
                    "95 % CI",
                    "SE",
                    f"P(beats {name(bt['reference'])})",
                ],
                rows,
            ),
            "",
        ]
    ag = result["agreement"]
    kappa = "n/a" if ag["fleiss_kappa"] is None else f"{ag['fleiss_kappa']:.2f}"
    kci = "" if ag["ci"][0] is None else f" [{ag['ci'][0]:.2f}, {ag['ci'][1]:.2f}]"
    out += [f"Fleiss' kappa {kappa}{kci} ({ag['interpretation']}) over {ag['items']} questions.", ""]
    prow = [
        [
            f"{name(r['first'])} vs {name(r['second'])}",
            pct(r["paper"]),
            pct(r["ours"]),
            ci(r["wilson_ci"]),
            "n/a" if r["paper_in_ci"] is None else ("yes" if r["paper_in_ci"] else "no"),
        ]
        for r in result["paper"]["rows"]
    ]
    out += [markdown_table(["paper's pair", "paper", "ours", "Wilson 95 %", "paper in CI"], prow), ""]
    if result["issues"]:
        shown = result["issues"][:20]
        out += [f"Issues ({len(result['issues'])}, first {len(shown)}):", ""]
        out += [f"- {i['file']}:{i['line']}: {i['kind']}: {i['message']}" for i in shown]
    kinds = Counter(i["kind"] for i in result["issues"])
    if kinds:
        out += ["", "Issue counts: " + ", ".join(f"{k} {v}" for k, v in sorted(kinds.items()))]
    return "\n".join(out).rstrip() + "\n"
