"""A metrics JSON carries a fingerprint of the code, config and data behind it; reading one that the current
code, config or data would not produce fails with what changed and the command to rerun, or is marked."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from egoego_lib.eval import fingerprint as fp_mod
from egoego_lib.eval.fingerprint import code_files, code_hash, fingerprint, stale_reasons
from egoego_lib.eval.results import StaleMetricsError, pipeline_results
from egoego_lib.eval.tables import table_notes, write_tables


def _clips(folder: Path, n: int = 2) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for i in range(n):
        np.savez(folder / f"clip{i}.npz", joints=np.full((5, 22, 3), float(i), np.float32))
    return folder


def _metrics(folder: Path, runs=("diffusion-aaa",)) -> dict:
    source = {"kind": "clips", "path": str(folder), "split": "all", "clips": None}
    return {
        "official/EgoEgo": {"MPJPE": 1.0},
        "_meta": {"sequences": ["s0", "s1"], "fingerprint": fingerprint({"samples": 1}, runs, source)},
    }


def test_fresh_metrics_are_not_stale(tmp_path):
    m = _metrics(_clips(tmp_path / "clips"))
    assert stale_reasons(m, expected_runs=["diffusion-aaa"]) == []
    # a loaded run's path is its checkpoint file: the run is named by its folder
    m = _metrics(_clips(tmp_path / "clips"), runs=(tmp_path / "runs" / "diffusion-aaa" / "last.pt",))
    assert m["_meta"]["fingerprint"]["runs"] == ["diffusion-aaa"]
    assert stale_reasons(m, expected_runs=["diffusion-aaa"]) == []


def test_changed_data_config_and_code_are_each_named(tmp_path, monkeypatch):
    folder = _clips(tmp_path / "clips")
    m = _metrics(folder)
    np.savez(folder / "clip1.npz", joints=np.zeros((6, 22, 3), np.float32))  # the data changes
    (reason,) = stale_reasons(m)
    assert reason.startswith("the data changed") and str(folder) in reason
    (reason,) = stale_reasons(_metrics(folder), expected_runs=["diffusion-bbb"])
    assert "the config changed" in reason and "diffusion-bbb" in reason and "diffusion-aaa" in reason
    fresh = _metrics(folder)
    monkeypatch.setattr(fp_mod, "code_hash", lambda: "0" * 16)  # the code changes
    (reason,) = stale_reasons(fresh)
    assert reason.startswith("the code changed")
    assert stale_reasons({"_meta": {}}) == [
        "it has no fingerprint (written before fingerprints were recorded, or by hand)"
    ]


def test_code_hash_covers_metric_code_not_rendering():
    names = {p.relative_to(fp_mod.PACKAGE).as_posix() for p in code_files()}
    assert {"eval/metrics.py", "models/diffusion.py", "pipeline/stage2.py"} <= names
    assert "eval/tables.py" not in names and not any(n.startswith("viz/") for n in names)
    assert len(code_hash()) == 16


def test_reading_a_stale_json_fails_naming_the_change_and_the_command(tmp_path):
    folder = _clips(tmp_path / "clips")
    path = tmp_path / "pipeline.json"
    path.write_text(json.dumps(_metrics(folder)))
    assert pipeline_results("tiny", path).stale == ()
    np.savez(folder / "clip0.npz", joints=np.ones((7, 22, 3), np.float32))
    with pytest.raises(StaleMetricsError) as e:
        pipeline_results("tiny", path)
    msg = str(e.value)
    assert str(path) in msg and "the data changed" in msg and "egoego evaluate pipeline" in msg
    marked = pipeline_results("tiny", path, on_stale="mark")
    assert marked.stale and "STALE" in marked.origin
    assert "STALE INPUT" in table_notes(marked.metrics)
    summary = write_tables(tmp_path / "tables", {"pipeline": marked.metrics})
    assert summary["table1/official"]["stale"] == list(marked.stale)
    assert "STALE INPUT" in (tmp_path / "tables" / "table1_official.md").read_text()
    assert json.loads((tmp_path / "tables" / "relations.json").read_text())["table1/official"]["stale"]
