"""Notebook 60 reads notebook 55's end-to-end metrics JSON only when it answers the request: a request for the
release's stage 2 never reads the workbook's JSON (``_meta.stage2`` says which), nor one with other samples
or data; what is read is still checked for staleness."""

from __future__ import annotations

import json

import numpy as np
import pytest

from egoego_lib.eval import results as results_mod
from egoego_lib.eval.fingerprint import fingerprint
from egoego_lib.eval.pipeline import release_stage2_options, stage2_label
from egoego_lib.eval.results import (
    StaleMetricsError,
    is_release_stage2,
    pipeline_mismatch,
    pipeline_results,
    pipeline_upstream,
)
from egoego_lib.pipeline.stage2 import Stage2Options


def _metrics(tmp_path, release: bool = False, samples: int = 1) -> dict:
    clips = tmp_path / "clips"
    clips.mkdir(exist_ok=True)
    np.savez(clips / "clip0.npz", joints=np.zeros((5, 22, 3), np.float32))
    source = {"kind": "clips", "path": str(clips), "split": "all", "clips": None}
    label = (
        stage2_label(release_stage2_options(), "official")
        if release
        else stage2_label(Stage2Options(), "head_relative")
    )
    meta = {
        "stage2": label,
        "samples": samples,
        "data": f"{tmp_path / 'ares'}:test",
        "fingerprint": fingerprint({"samples": samples}, ["diffusion-aaa"], source),
    }
    return {"official/EgoEgo": {"MPJPE": 1.0}, "_meta": meta}


@pytest.fixture
def outputs(tmp_path, monkeypatch):
    monkeypatch.setattr(results_mod, "OUTPUTS", tmp_path / "outputs")
    return tmp_path / "outputs"


def _upstream(metrics: dict, profile: str = "full"):
    path = pipeline_upstream(profile)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(metrics))
    return path


def test_the_upstream_json_is_read_when_it_answers_the_request(tmp_path, outputs):
    path = _upstream(_metrics(tmp_path))
    assert path == outputs / "full" / "55_pipeline" / "pipeline_metrics.json"
    res = pipeline_results("full")
    assert res.origin == f"read {path}" and res.stale == ()
    assert pipeline_results("full", dataset=tmp_path / "ares").origin == f"read {path}"


def test_a_release_request_never_reads_the_workbook_json(tmp_path, outputs):
    workbook = _metrics(tmp_path)
    assert not is_release_stage2(workbook) and is_release_stage2(_metrics(tmp_path, release=True))
    _upstream(workbook)
    # the full profile computes nothing: the refusal says why the upstream was not used
    with pytest.raises(FileNotFoundError, match="not used: it holds the workbook's stage 2"):
        pipeline_results("full", stage2="release")
    for kwargs, why in (({"samples": 4}, "1 stage-2 sample"), ({"dataset": tmp_path / "x"}, "computed on")):
        with pytest.raises(FileNotFoundError, match=why):
            pipeline_results("full", **kwargs)  # type: ignore[arg-type]
    _upstream(_metrics(tmp_path, release=True))
    assert pipeline_results("full", stage2="release").origin.startswith("read ")
    with pytest.raises(FileNotFoundError, match="holds the release's stage 2"):
        pipeline_results("full")


def test_a_given_json_of_the_other_stage2_is_refused(tmp_path, outputs):
    path = tmp_path / "pipeline.json"
    path.write_text(json.dumps(_metrics(tmp_path)))
    assert pipeline_results("full", path).origin == f"read {path}"
    with pytest.raises(ValueError, match=r"workbook's stage 2.*--stage2 release"):
        pipeline_results("full", path, stage2="release")
    assert pipeline_mismatch(_metrics(tmp_path), "workbook", samples=1) == []


def test_a_stale_upstream_json_is_refused_or_marked(tmp_path, outputs):
    metrics = _metrics(tmp_path)
    _upstream(metrics)
    np.savez(tmp_path / "clips" / "clip0.npz", joints=np.ones((6, 22, 3), np.float32))  # the data changes
    with pytest.raises(StaleMetricsError, match="egoego reproduce --only 55"):
        pipeline_results("full")
    marked = pipeline_results("full", on_stale="mark")
    assert marked.stale and "STALE" in marked.origin
