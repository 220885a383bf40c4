"""A SIMULATED rater panel, only to exercise the analysis (never a substitute for human raters).

Rater model (Bradley-Terry with rater heterogeneity and lapses). Source ``s`` has a latent quality
``q_s`` (logit scale); each (example, source) motion deviates from it by ``delta_es ~ N(0, item_sd^2)``,
shared by all raters (some examples of a method look better than others; this is what makes
raters agree on a question). Rater ``r`` has a discrimination ``beta_r ~ LogNormal(0,
discrimination_sd^2)`` and a side bias ``b_r ~ N(0, side_bias_sd^2)``. An *attentive* rater answers

    P(left) = lapse / 2 + (1 - lapse) * sigmoid(beta_r * (q_L + delta_eL - q_R - delta_eR) + b_r),

an *inattentive* one (probability ``inattentive``) clicks at random, P(left) = 1/2, including on the
attention checks, where the corrupted motion has quality ``attention_quality``. Rater ids are
``sim-01``, ``sim-02``, ... so every downstream result can say it is simulated.

:func:`paper_qualities` sets ``q`` so that, for a rater with beta = 1, no bias and no lapse,
EgoEgo's preference rates are the paper's (98 %, 69 %, 34 % in study 1; 88 %, 79 % in study 2, plus
an assumed 34 % against the ground truth, which the paper does not report for study 2). The
*expected* rates of the simulated population (:attr:`SimulatedPanel.truth`) are lower than those
(heterogeneity and lapses pull them towards 50 %): that is what the analysis should recover.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from egoego_lib.atomic import atomic_write
from egoego_lib.study.analysis import SIMULATED_PREFIX
from egoego_lib.study.design import (
    ATTENTION_SOURCE,
    CSV_COLUMNS,
    EGOEGO,
    GROUND_TRUTH,
    StudyKey,
    source_pairs,
)
from egoego_lib.study.paper import PAPER_HUMAN_STUDY

ASSUMED_GT_PREFERENCE = 0.34
"""EgoEgo vs ground truth where the paper does not report it (study 2): study 1's value."""


def _logit(p: float) -> float:
    return math.log(p / (1 - p))


def paper_qualities(study: int) -> dict[str, float]:
    """Latent qualities (ground truth = 0) reproducing the paper's reported preferences for an ideal rater."""
    rows = {(a, b): v for a, b, v in PAPER_HUMAN_STUDY[study]["rows"]}
    q_egoego = _logit(rows.get((EGOEGO, GROUND_TRUTH), ASSUMED_GT_PREFERENCE))
    out = {GROUND_TRUTH: 0.0, EGOEGO: q_egoego}
    for (a, b), v in rows.items():
        if a == EGOEGO and b != GROUND_TRUTH:
            out[b] = q_egoego - _logit(v)
    return out


@dataclass(frozen=True)
class RaterModel:
    """The simulated raters (see the module docstring)."""

    qualities: Mapping[str, float]
    """Latent quality of every compared source (logit scale)."""
    attention_quality: float = -6.0
    """Quality of the corrupted motion of the attention checks."""
    discrimination_sd: float = 0.3
    item_sd: float = 0.3
    side_bias_sd: float = 0.2
    lapse: float = 0.04
    inattentive: float = 0.1


@dataclass(frozen=True)
class SimulatedPanel:
    rows: list[dict[str, Any]]
    """CSV rows (dicts with :data:`~egoego_lib.study.design.CSV_COLUMNS`)."""
    raters: dict[str, dict[str, Any]]
    """Rater id -> attentive, discrimination, side bias."""
    truth: dict[str, float]
    """``"first|second"`` -> the population's expected share of answers preferring the first source (attentive
    raters, averaged over the key's questions of the pair)."""
    model: RaterModel
    seed: int
    label: str = field(default="SIMULATED raters: for exercising the analysis only, not human judgments")

    def describe(self) -> dict[str, Any]:
        return {
            "label": self.label,
            "model": asdict(self.model),
            "seed": self.seed,
            "raters": len(self.raters),
        }


def _sigmoid(x: np.ndarray | float) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-np.asarray(x, dtype=np.float64)))


def simulate_panel(key: StudyKey, model: RaterModel, raters: int = 20, seed: int = 0) -> SimulatedPanel:
    """Every simulated rater answers every question of the key (order does not matter to the model)."""
    missing = [s for s in key.source_names if s not in model.qualities]
    if missing:
        raise ValueError(f"RaterModel.qualities has no quality for sources {missing}")
    rng = np.random.default_rng(seed)
    examples = sorted({q.example_id for q in key.questions})
    delta = {(e, s): rng.normal(0.0, model.item_sd) for e in examples for s in key.source_names}

    def quality(example: str, source: str) -> float:
        if source == ATTENTION_SOURCE:
            return model.attention_quality
        return model.qualities[source] + delta[(example, source)]

    width = max(2, len(str(raters)))
    people = {}
    for k in range(raters):
        people[f"{SIMULATED_PREFIX}{k + 1:0{width}d}"] = {
            "attentive": bool(rng.random() >= model.inattentive),
            "discrimination": float(np.exp(rng.normal(0.0, model.discrimination_sd))),
            "side_bias": float(rng.normal(0.0, model.side_bias_sd)),
        }
    rows = []
    for rid, p in people.items():
        for q in key.questions:
            if p["attentive"]:
                diff = quality(q.example_id, q.source_left) - quality(q.example_id, q.source_right)
                p_left = model.lapse / 2 + (1 - model.lapse) * float(
                    _sigmoid(p["discrimination"] * diff + p["side_bias"])
                )
            else:
                p_left = 0.5
            choice = "left" if rng.random() < p_left else "right"
            rows.append(
                dict(
                    zip(
                        CSV_COLUMNS,
                        (rid, key.study, q.question_id, q.example_id, q.source_left, q.source_right, choice),
                        strict=True,
                    )
                )
            )
    # Expected shares over the attentive population (Monte Carlo over rater draws, the items fixed).
    mc = np.random.default_rng(seed + 1)
    beta = np.exp(mc.normal(0.0, model.discrimination_sd, 20000))
    bias = mc.normal(0.0, model.side_bias_sd, 20000)
    truth = {}
    for a, b in source_pairs(key.source_names):
        shares = []
        for q in key.questions:
            if q.attention or {q.source_left, q.source_right} != {a, b}:
                continue
            diff = quality(q.example_id, q.source_left) - quality(q.example_id, q.source_right)
            p_left = model.lapse / 2 + (1 - model.lapse) * _sigmoid(beta * diff + bias).mean()
            shares.append(p_left if q.source_left == a else 1 - p_left)
        truth[f"{a}|{b}"] = float(np.mean(shares)) if shares else math.nan
    return SimulatedPanel(rows=rows, raters=people, truth=truth, model=model, seed=seed)


def write_responses_csv(rows: Sequence[Mapping[str, Any]], path: str | Path) -> Path:
    """Rows as a response CSV (the page's format), written atomically."""
    with atomic_write(path) as f:
        writer = csv.DictWriter(f, fieldnames=list(CSV_COLUMNS), lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
    return Path(path)


def panel_recovery(result: Mapping[str, Any], panel: SimulatedPanel) -> dict[str, Any]:
    """How well an analysis of a simulated panel recovered what the simulation knows: each pair's expected
    share against the observed rate and its intervals, and which raters the attention checks dropped."""
    rows = []
    for r in result["pairs"]:
        truth = panel.truth[f"{r['first']}|{r['second']}"]
        lo, hi = r["wilson_ci"]
        blo, bhi = r["bootstrap_ci"]
        rows.append(
            {
                "first": r["first"],
                "second": r["second"],
                "truth": truth,
                "observed": r["rate_first"],
                "wilson_ci": [lo, hi],
                "bootstrap_ci": [blo, bhi],
                "in_wilson": None if lo is None else bool(lo <= truth <= hi),
                "in_bootstrap": None if blo is None else bool(blo <= truth <= bhi),
            }
        )
    dropped = set(result["attention"]["dropped"])
    inattentive = {r for r, p in panel.raters.items() if not p["attentive"]}
    return {
        "pairs": rows,
        "inattentive": len(inattentive),
        "inattentive_dropped": len(inattentive & dropped),
        "attentive_dropped": len(dropped - inattentive),
    }
