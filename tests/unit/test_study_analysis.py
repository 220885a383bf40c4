"""Study analysis: validation by line, attention screening, Wilson / exact binomial, Bradley-Terry,
Fleiss' kappa, the simulated panel (recovered within its intervals) and the charts."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from egoego_lib.study.analysis import (
    AnalysisOptions,
    analyze,
    binomial_p_value,
    bradley_terry,
    fleiss_kappa,
    read_responses,
    summary_markdown,
    wilson_interval,
)
from egoego_lib.study.charts import paper_figure, results_figure
from egoego_lib.study.design import CSV_COLUMNS
from egoego_lib.study.paper import PAPER_HUMAN_STUDY
from egoego_lib.study.simulate import RaterModel, paper_qualities, simulate_panel, write_responses_csv
from tests.unit.test_study_design import toy_key


def _row(rater, q, choice, study=2):
    return [rater, str(study), q.question_id, q.example_id, q.source_left, q.source_right, choice]


def _write(path: Path, rows, header=CSV_COLUMNS) -> Path:
    with path.open("w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(header)
        w.writerows(rows)
    return path


# --- validation ----------------------------------------------------------------------------------------
def test_every_bad_row_is_reported_by_line_and_not_counted(tmp_path):
    key = toy_key()
    q0, q1, q2 = key.questions[:3]
    rows = [
        _row("r1", q0, "left"),  # line 2: fine
        _row("r1", q1, "right"),  # 3: fine
        ["r1", "2", q2.question_id, q2.example_id],  # 4: too few fields
        _row("r1", q2, "middle"),  # 5: bad choice
        _row("r1", q2, "left", study=1),  # 6: another study
        ["r1", "2", "q999", q2.example_id, q2.source_left, q2.source_right, "left"],  # 7: unknown question
        ["r1", "2", q2.question_id, q2.example_id, "nobody", q2.source_right, "left"],  # 8: unknown source
        ["r1", "2", q2.question_id, q2.example_id, q2.source_right, q2.source_left, "left"],  # 9: swapped
        _row("r1", q0, "right"),  # 10: duplicate of line 2
        [],  # 11: blank, skipped
        _row("bad id!", q2, "left"),  # 12: invalid rater id
        _row("r2", q2, "left"),  # 13: fine
    ]
    good = _write(tmp_path / "a.csv", rows)
    bad_header = _write(tmp_path / "b.csv", [_row("r3", q0, "left")], header=("rater", "q", "choice"))
    counted, issues, read = read_responses([good, bad_header], key)
    assert [(r.rater_id, r.question_id, r.line) for r in counted] == [
        ("r1", q0.question_id, 2),
        ("r1", q1.question_id, 3),
        ("r2", q2.question_id, 13),
    ]
    by_line = {(Path(i.file).name, i.line): i.kind for i in issues}
    assert by_line == {
        ("a.csv", 4): "malformed",
        ("a.csv", 5): "malformed",
        ("a.csv", 6): "wrong_study",
        ("a.csv", 7): "unknown_question",
        ("a.csv", 8): "unknown_source",
        ("a.csv", 9): "contradicts_key",
        ("a.csv", 10): "duplicate",
        ("a.csv", 12): "malformed",
        ("b.csv", 1): "bad_header",
    }
    dup = next(i for i in issues if i.kind == "duplicate")
    assert "a.csv:2" in dup.message and "different choice" in dup.message
    assert read == 12  # 11 data rows of a.csv (blank skipped) + 1 of b.csv
    result = analyze([good, bad_header], key, AnalysisOptions(min_attention_answered=0, bootstrap=0))
    assert result["counts"]["rows_counted"] == 3 and result["counts"]["rows_rejected"] == 9
    assert len(result["issues"]) == len(issues)


def test_attention_rule_drops_raters_who_fail_or_skip_the_checks(tmp_path):
    key = toy_key(attention=2)
    checks = [q for q in key.questions if q.attention]
    other = [q for q in key.questions if not q.attention]
    flip = {"left": "right", "right": "left"}
    rows = [_row("good", q, q.expected) for q in checks] + [_row("good", q, "left") for q in other]
    rows += [
        _row("careless", checks[0], flip[checks[0].expected]),
        _row("careless", checks[1], checks[1].expected),
    ]
    rows += [_row("careless", q, "right") for q in other]
    rows += [_row("nochecks", q, "right") for q in other]
    path = _write(tmp_path / "r.csv", rows)
    result = analyze([path], key, AnalysisOptions(bootstrap=0))
    att = result["attention"]["raters"]
    assert att["good"]["kept"] and not att["careless"]["kept"] and not att["nochecks"]["kept"]
    assert att["careless"]["attention_failed"] == 1 and att["careless"]["attention_answered"] == 2
    assert result["attention"]["dropped"] == ["careless", "nochecks"]
    assert result["counts"]["judgments"] == len(other)  # only the kept rater's comparisons
    lenient = analyze(
        [path], key, AnalysisOptions(max_attention_failures=1, min_attention_answered=0, bootstrap=0)
    )
    assert lenient["counts"]["raters_kept"] == 3 and lenient["counts"]["judgments"] == 3 * len(other)


# --- statistics ------------------------------------------------------------------------------------------
def test_wilson_interval_textbook_value_and_coverage():
    lo, hi = wilson_interval(8, 10)
    assert lo == pytest.approx(0.4902, abs=1e-4) and hi == pytest.approx(0.9433, abs=1e-4)  # Wilson (1927)
    rng = np.random.default_rng(0)
    p, n = 0.3, 60
    ks = rng.binomial(n, p, size=4000)
    covered = np.mean([lo <= p <= hi for lo, hi in (wilson_interval(int(k), n) for k in ks)])
    assert 0.93 < covered < 0.97
    assert all(math.isnan(v) for v in wilson_interval(0, 0))


@given(st.integers(1, 300), st.data())
@settings(max_examples=80, deadline=None)
def test_wilson_interval_contains_the_estimate_and_shrinks(n, data):
    k = data.draw(st.integers(0, n))
    lo, hi = wilson_interval(k, n)
    assert 0 <= lo <= k / n <= hi <= 1
    lo4, hi4 = wilson_interval(4 * k, 4 * n)
    assert hi4 - lo4 < hi - lo


def test_exact_binomial_p_values():
    assert binomial_p_value(5, 10) == pytest.approx(1.0)
    assert binomial_p_value(0, 10) == pytest.approx(2 / 1024)
    assert binomial_p_value(3, 10) == pytest.approx(binomial_p_value(7, 10))
    assert binomial_p_value(9, 10) == pytest.approx(22 / 1024)


def _simulated_wins(theta, n_per_pair, seed=0):
    rng = np.random.default_rng(seed)
    S = len(theta)
    wins = np.zeros((S, S))
    for i in range(S):
        for j in range(i + 1, S):
            k = rng.binomial(n_per_pair, 1 / (1 + np.exp(-(theta[i] - theta[j]))))
            wins[i, j], wins[j, i] = k, n_per_pair - k
    return wins


def test_bradley_terry_recovers_strengths_and_satisfies_the_likelihood_equations():
    theta = np.array([1.0, -0.5, 0.3, -0.8])
    theta -= theta.mean()
    wins = _simulated_wins(theta, 4000)
    est, cov, ok = bradley_terry(wins, prior=0.0)
    assert ok and np.allclose(est, theta, atol=0.06)
    assert (
        np.allclose(np.sqrt(np.diag(cov)), np.sqrt(np.diag(cov))[0], rtol=0.5) and np.diag(cov).max() < 0.01
    )
    # At the MLE each source's expected wins equal its observed wins.
    n = wins + wins.T
    p = 1 / (1 + np.exp(-(est[:, None] - est[None, :])))
    assert np.allclose((n * p).sum(1) - np.diag(n * p), wins.sum(1), atol=1e-6)
    # Relabelling the sources relabels the strengths.
    perm = np.array([2, 0, 3, 1])
    est_p, _, _ = bradley_terry(wins[np.ix_(perm, perm)], prior=0.0)
    assert np.allclose(est_p, est[perm], atol=1e-8)


def test_bradley_terry_stays_finite_when_a_source_never_loses():
    wins = np.array([[0, 20, 20], [0, 0, 10], [0, 10, 0]], dtype=float)
    est, cov, ok = bradley_terry(wins, prior=0.5)
    assert ok and np.isfinite(est).all() and np.isfinite(cov).all() and est[0] > est[1] + 2


def test_fleiss_kappa_reference_example_and_limits():
    # Fleiss (1971) as worked on Wikipedia: 10 subjects, 14 raters, 5 categories -> kappa = 0.210.
    table = np.array(
        [
            [0, 0, 0, 0, 14],
            [0, 2, 6, 4, 2],
            [0, 0, 3, 5, 6],
            [0, 3, 9, 2, 0],
            [2, 2, 8, 1, 1],
            [7, 7, 0, 0, 0],
            [3, 2, 6, 3, 0],
            [2, 5, 3, 2, 2],
            [6, 5, 2, 1, 0],
            [0, 2, 2, 3, 7],
        ]
    )
    assert fleiss_kappa(table) == pytest.approx(0.210, abs=5e-4)
    assert fleiss_kappa(np.array([[5, 0], [0, 5], [5, 0]])) == pytest.approx(1.0)
    rng = np.random.default_rng(1)
    left = rng.binomial(20, 0.5, size=400)
    assert abs(fleiss_kappa(np.stack([left, 20 - left], 1))) < 0.03
    assert math.isnan(fleiss_kappa(np.array([[1, 0], [0, 1]])))  # no item with two raters


# --- simulated panel -------------------------------------------------------------------------------------
def test_paper_qualities_reproduce_the_reported_preferences_for_an_ideal_rater():
    for study, spec in PAPER_HUMAN_STUDY.items():
        q = paper_qualities(study)
        for first, second, value in spec["rows"]:
            assert 1 / (1 + math.exp(-(q[first] - q[second]))) == pytest.approx(value)


def test_the_analysis_recovers_a_simulated_panel(tmp_path):
    key = toy_key(examples=10, attention=3)
    model = RaterModel(paper_qualities(2), attention_quality=-40.0, lapse=0.0, inattentive=0.25)
    panel = simulate_panel(key, model, raters=150, seed=3)
    path = write_responses_csv(panel.rows, tmp_path / "sim.csv")
    result = analyze([path], key, AnalysisOptions(bootstrap=200))
    assert result["_meta"]["simulated"] and result["_meta"]["simulated_raters"] == 150
    assert "SIMULATED" in summary_markdown(result)
    attentive = {r for r, p in panel.raters.items() if p["attentive"]}
    kept = {r for r, s in result["attention"]["raters"].items() if s["kept"]}
    assert attentive <= kept  # no lapses: every attentive rater passes
    assert (
        len(kept - attentive) < 0.25 * (150 - len(attentive)) + 5
    )  # random clickers pass 3 checks 1/8 of the time
    for row in result["pairs"]:
        truth = panel.truth[f"{row['first']}|{row['second']}"]
        assert abs(row["rate_first"] - truth) < 0.05, row
        lo, hi = row["bootstrap_ci"]
        assert lo - 0.02 <= truth <= hi + 0.02
    bt = result["bradley_terry"]["sources"]
    order = sorted(bt, key=lambda s: -bt[s]["log_strength"])
    assert order == sorted(paper_qualities(2), key=lambda s: -paper_qualities(2)[s])
    assert result["agreement"]["fleiss_kappa"] > 0.2  # items differ and raters see the same items


def test_charts_draw_the_rates_they_are_given(tmp_path):
    key = toy_key(examples=4, attention=2)
    panel = simulate_panel(key, RaterModel(paper_qualities(2)), raters=10, seed=0)
    result = analyze([write_responses_csv(panel.rows, tmp_path / "s.csv")], key, AnalysisOptions(bootstrap=0))
    fig = results_figure({2: result})
    ax = fig.axes[1]
    widths = sorted(round(p.get_width(), 6) for p in ax.patches)
    rates = [r["ours"] * 100 for r in result["paper"]["rows"]]
    expected = sorted(round(v, 6) for r in rates for v in (r, 100 - r))
    assert widths == expected
    assert "SIMULATED" in fig.texts[0].get_text()
    paper_widths = sorted(round(p.get_width()) for p in paper_figure().axes[0].patches)
    assert paper_widths == sorted([98, 2, 69, 31, 34, 66])
