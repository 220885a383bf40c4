"""The five tables: the paper's numbers as data, our numbers beside them, relation checks, three formats."""

from __future__ import annotations

import csv
import io
import json

import pytest

from egoego_lib.eval.paper_numbers import PAPER
from egoego_lib.eval.tables import (
    TABLES,
    available_protocols,
    check_relations,
    measured,
    render_table,
    write_tables,
)


def _entry(o: float, t: float, mpjpe: float, accel: float, fs: float) -> dict[str, float]:
    return {"O_head": o, "T_head": t, "MPJPE": mpjpe, "Accel": accel, "FS": fs}


PIPELINE = {
    "official/EgoEgo": _entry(0.3, 200.0, 140.0, 8.0, 3.0),
    "official/PoseReg": _entry(0.5, 300.0, 150.0, 20.0, 10.0),
    "official/Kinpoly-OF": _entry(0.4, 100.0, 160.0, 9.0, 4.0),  # better T_head than EgoEgo
    "gt_head/EgoEgo": _entry(0.05, 20.0, 120.0, 8.0, 3.0),
    "_meta": {"profile": "test"},
}


def test_every_relation_holds_on_the_papers_own_ares_numbers():
    # The relations are the paper's claims: each must be true of the numbers the paper reports.
    for spec in TABLES.values():
        for protocol in spec.protocols[:1]:
            for c in check_relations(spec, {}, protocol):
                assert c.paper_holds is True, (spec.key, c.relation.name, c.paper)
                assert c.holds is None and c.verdict == "not measured"


def test_paper_tables_have_all_three_datasets_and_five_metrics():
    for key in ("table1", "table5"):
        for method, numbers in PAPER[key].items():
            assert len(numbers) == 15, (key, method)
    assert PAPER["table1"]["EgoEgo"]["GIMO/MPJPE"] == 152.1
    assert PAPER["table5"]["EgoEgo w/ GT head"]["Kinpoly-MoCap/MPJPE"] == 76.0
    assert PAPER["table1"]["PoseReg"]["ARES/Accel"] == 127.6


def test_relations_follow_our_numbers():
    checks = {c.relation.name: c for c in check_relations(TABLES["table1"], PIPELINE, "official")}
    assert checks["MPJPE: EgoEgo < PoseReg"].holds is True
    assert checks["T_head: EgoEgo < Kinpoly-OF"].holds is False
    assert checks["T_head: EgoEgo < Kinpoly-OF"].verdict == "does NOT hold"
    flipped = dict(PIPELINE, **{"official/EgoEgo": _entry(0.3, 99.0, 140.0, 8.0, 3.0)})
    again = {c.relation.name: c for c in check_relations(TABLES["table1"], flipped, "official")}
    assert again["T_head: EgoEgo < Kinpoly-OF"].holds is True
    # a protocol the JSON lacks: nothing measured, every relation says so
    assert all(c.holds is None for c in check_relations(TABLES["table1"], PIPELINE, "gt_free"))
    assert available_protocols(TABLES["table1"], PIPELINE) == ["official"]


def test_markdown_puts_ours_beside_the_paper_and_counts_relations():
    md = render_table("table1", PIPELINE, "official")
    lines = md.splitlines()
    assert "MPJPE [mm] (ours)" in lines[0] and "MPJPE (paper ARES)" in lines[0]
    ego = next(line for line in lines if line.startswith("| EgoEgo "))
    assert "140.0 | 121.1" in ego  # ours, then the paper's ARES number
    assert "9/10 hold (not: T_head vs Kinpoly-OF)" in ego
    t5 = render_table("table5", PIPELINE, "official")  # the paper's layout: metrics as rows
    assert t5.splitlines()[2].startswith("| O_head | 0.30 | 0.20 | 0.05 | 0.04 |")
    assert "3/3 hold" in t5


def test_csv_parses_and_latex_is_booktabs_with_consistent_columns():
    rows = list(csv.reader(io.StringIO(render_table("table1", PIPELINE, "official", "csv"))))
    assert len(rows) == 1 + 3 and all(len(r) == len(rows[0]) for r in rows)
    assert rows[3][0] == "EgoEgo" and float(rows[3][5]) == 140.0
    tex = render_table("table1", PIPELINE, "official", "latex")
    assert r"\toprule" in tex and r"\midrule" in tex and r"\bottomrule" in tex
    spec = tex.split(r"\begin{tabular}{")[1].split("}")[0]
    body = [line for line in tex.splitlines() if line.startswith(("PoseReg", "Kinpoly", "EgoEgo"))]
    assert len(body) == 3
    for line in body:
        assert line.count(" & ") + 1 == len(spec), line
    assert "Kinpoly-OF & 0.40" in tex


def test_table3_finds_the_best_of_n_entry_and_rejects_ambiguity():
    stage2 = {
        "diffusion": _entry(0.12, 90.0, 141.0, 10.0, 13.0),
        "diffusion best-of-20 (oracle)": _entry(0.13, 95.0, 131.0, 10.0, 14.0),
        "avatarposer": _entry(0.14, 69.0, 139.0, 23.0, 22.0),
        "kinpoly_head": _entry(0.14, 87.0, 135.0, 12.0, 16.0),
    }
    oracle = measured(TABLES["table3"], stage2, "diffusion best-of-* (oracle)")
    assert oracle["EgoEgo diffusion"]["MPJPE"] == 131.0
    assert measured(TABLES["table3"], stage2, "diffusion")["EgoEgo diffusion"]["MPJPE"] == 141.0
    with pytest.raises(ValueError, match="several"):
        measured(
            TABLES["table3"],
            dict(stage2, **{"diffusion best-of-5 (oracle)": stage2["diffusion"]}),
            "diffusion best-of-* (oracle)",
        )
    with pytest.raises(ValueError, match="protocol"):
        measured(TABLES["table3"], stage2, "official")


def test_write_tables_writes_every_format_and_a_relations_summary(tmp_path):
    summary = write_tables(tmp_path, {"pipeline": PIPELINE, "stage1": None, "stage2": None})
    assert set(summary) == {"table1/official", "table5/official"}
    assert summary["table1/official"]["held"] == 9 and summary["table1/official"]["total"] == 10
    for stem in ("table1_official", "table5_official"):
        for ext in ("md", "csv", "tex"):
            assert (tmp_path / f"{stem}.{ext}").stat().st_size > 0
    assert json.loads((tmp_path / "relations.json").read_text()) == json.loads(json.dumps(summary))
    page = (tmp_path / "tables.md").read_text()
    assert "Table 2" in page and "not measured" in page
    stage2 = {
        "diffusion": _entry(0.12, 90.0, 141.0, 10.0, 13.0),
        "diffusion best-of-20 (oracle)": _entry(0.13, 95.0, 131.0, 10.0, 14.0),
        "avatarposer": _entry(0.14, 69.0, 139.0, 23.0, 22.0),
        "kinpoly_head": _entry(0.14, 87.0, 135.0, 12.0, 16.0),
    }
    (tmp_path / "t3").mkdir()
    (tmp_path / "t3" / "table3_stale.md").write_text("from an earlier run")
    t3 = write_tables(tmp_path / "t3", {"stage2": stage2})
    assert not (tmp_path / "t3" / "table3_stale.md").exists()
    assert set(t3) == {"table3/single sample", "table3/best of N (oracle)"}
    assert (tmp_path / "t3" / "table3_best_of_N_oracle.tex").is_file()
    assert t3["table3/best of N (oracle)"]["held"] == 8  # the oracle's MPJPE 131 beats both baselines
