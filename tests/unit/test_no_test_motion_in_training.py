"""No model behind a table trains on a motion it is tested on: the stage-2 model of Tables 1 and 5 holds
out every source clip of ARES-tiny's test sequences (as HeadNet, PoseReg and Kinpoly-OF hold out their
windows), and Table 3's models never train on data_tiny's test split. Checked on the configs, by clip."""

from __future__ import annotations

from dataclasses import replace

import pytest

from egoego_lib.eval.tables import relation_counts, table_notes
from egoego_lib.motion.registry import clip_paths
from egoego_lib.paths import DATA_TINY
from egoego_lib.synth.cache import plan_windows
from egoego_lib.train.config import (
    STAGE1_EVAL,
    DataConfig,
    ares_tiny_test_clips,
    default_config,
    video_stage2_config,
)
from egoego_lib.train.data import source_paths


def leaked(data: DataConfig, test_clips) -> set[str]:
    """Training clips of ``data`` that are also test clips."""
    return {p.stem for p in source_paths(data)} & set(test_clips)


@pytest.fixture(scope="module")
def test_windows():
    return plan_windows(STAGE1_EVAL.motions, STAGE1_EVAL.config, "test")


def test_the_check_finds_an_overlap(test_windows):
    """The tiny profile's plain diffusion config (``egoego infer``'s) does train on those motions."""
    test_clips = ares_tiny_test_clips()
    assert test_clips == tuple(sorted({w[0] for w in test_windows})) and test_clips
    assert leaked(default_config("diffusion", "tiny").data, test_clips)


def test_tables_1_and_5_stage2_never_saw_a_test_motion(test_windows):
    cfg = video_stage2_config("tiny")
    assert not leaked(cfg.data, ares_tiny_test_clips()), "the stage-2 model of Tables 1 and 5 leaks"
    base = default_config("diffusion", "tiny")
    assert replace(cfg, data=replace(cfg.data, exclude=base.data.exclude)) == base  # nothing else differs
    assert {p.stem for p in source_paths(cfg.data)}, "it still trains on something"


@pytest.mark.parametrize("kind", ["gravitynet", "headnet", "posereg", "kinpoly_of"])
def test_stage1_and_video_baselines_hold_out_every_test_window(kind, test_windows):
    held = set(default_config(kind, "tiny").data.exclude_windows)
    assert set(test_windows) <= held, f"{kind} trains on ARES-tiny test windows {set(test_windows) - held}"


@pytest.mark.parametrize("kind", ["diffusion", "avatarposer", "kinpoly_head"])
def test_table3_models_never_train_on_their_test_clips(kind):
    test = {p.stem for p in clip_paths(DATA_TINY, "test")}
    assert not leaked(default_config(kind, "tiny").data, test)


def test_a_leaked_model_is_flagged_in_the_tables():
    metrics = {"_meta": {"stage2_trained_on_test_motions": ["humanoid3d_walk"]}}
    assert "LEAK" in table_notes(metrics) and "humanoid3d_walk" in table_notes(metrics)
    line = relation_counts({"table1/official": {"held": 9, "total": 10, "leak": ["humanoid3d_walk"]}})
    assert line == "table1/official: 9/10 relations hold (LEAK: no evidence)"
