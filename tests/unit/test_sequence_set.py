"""One declared sequence set for Tables 1, 2, 4 and 5: a sequence whose SLAM fails is dropped for every
method, with the reason, by the one function both evaluations call; the tables' notes list it."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from egoego_lib.eval import pipeline as pipeline_mod
from egoego_lib.eval import stage1 as stage1_mod
from egoego_lib.eval.tables import table_notes
from egoego_lib.slam.base import SlamError

ROWS = [{"id": "walk", "frames": 150}, {"id": "cartwheel", "frames": 120}, {"id": "blink", "frames": 90}]


def _fake_slam(_dataset, row, _config=None):
    if row["id"] == "cartwheel":
        raise SlamError("no reconstruction")
    n = 3 if row["id"] == "blink" else 150
    return SimpleNamespace(result=SimpleNamespace(main_segment=SimpleNamespace(start=0, stop=n)))


@pytest.fixture
def fake_dataset(monkeypatch):
    monkeypatch.setattr(stage1_mod, "split_rows", lambda *a, **k: [dict(r) for r in ROWS])
    monkeypatch.setattr(stage1_mod, "sequence_slam", _fake_slam)


def test_slam_failures_and_short_tracks_are_dropped_with_the_reason(fake_dataset):
    chosen = stage1_mod.sequence_set("ares", "test")
    assert chosen.ids == ["walk"]
    assert chosen.dropped["cartwheel"] == "SLAM failed: no reconstruction"
    assert (
        "3 frames" in chosen.dropped["blink"] and str(stage1_mod.MIN_TRACK_FRAMES) in chosen.dropped["blink"]
    )


def test_no_usable_sequence_is_an_error(monkeypatch):
    monkeypatch.setattr(stage1_mod, "split_rows", lambda *a, **k: [{"id": "cartwheel", "frames": 9}])
    monkeypatch.setattr(stage1_mod, "sequence_slam", _fake_slam)
    with pytest.raises(SlamError, match="no test sequence is usable"):
        stage1_mod.sequence_set("ares", "test")


@pytest.mark.parametrize("which", ["stage1", "pipeline"])
def test_both_evaluations_take_their_sequences_from_sequence_set(monkeypatch, which):
    seen = []

    def spy(dataset_dir, split, max_sequences, slam_config):
        seen.append((dataset_dir, split, max_sequences))
        raise LookupError("spy")

    monkeypatch.setattr(stage1_mod, "sequence_set", spy)
    monkeypatch.setattr(pipeline_mod, "sequence_set", spy)
    with pytest.raises(LookupError, match="spy"):
        if which == "stage1":
            stage1_mod.evaluate_stage1("ares", object(), "test", max_sequences=3, progress=False)  # type: ignore[arg-type]
        else:
            pipeline_mod.evaluate_pipeline("ares", object(), split="test", max_sequences=3, progress=False)  # type: ignore[arg-type]
    assert seen == [("ares", "test", 3)]


def test_the_table_notes_show_the_set_and_what_was_dropped(fake_dataset):
    chosen = stage1_mod.sequence_set("ares", "test")
    notes = table_notes({"_meta": {"sequences": chosen.ids, "dropped": chosen.dropped}})
    assert "Computed on 1 sequences: walk." in notes
    assert "Dropped for every method (2): cartwheel (SLAM failed: no reconstruction)" in notes
    assert "None dropped." in table_notes({"_meta": {"sequences": ["a", "b"], "dropped": {}}})
    # Table 3's clips: too-short clips are dropped for every method too, and shown
    t3 = table_notes({"_meta": {"clips": ["run", "punch"], "skipped_short_clips": ["blink"]}})
    assert "Computed on 2 clips: run, punch." in t3 and "blink (shorter than" in t3
