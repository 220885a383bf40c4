"""Perturbations move the metrics they are meant to move; reports render every metric."""

from __future__ import annotations

import numpy as np
import pytest

from egoego_lib.eval.metrics import METRIC_INFO
from egoego_lib.eval.report import explain_metrics, markdown_table
from egoego_lib.eval.sensitivity import evaluate_perturbed, sweep
from egoego_lib.motion import MotionClip
from egoego_lib.motion.augment import Perturbation, perturb
from egoego_lib.paths import DATA_TINY


@pytest.fixture(scope="module")
def clip() -> MotionClip:
    return MotionClip.load(DATA_TINY / "clips" / "humanoid3d_walk.npz").slice(0, 90)


def test_yaw_keeps_heights_and_pelvis_start(clip):
    out = perturb(clip, Perturbation(yaw_deg=90))
    np.testing.assert_allclose(out.joints[..., 2], clip.joints[..., 2], atol=1e-5)
    np.testing.assert_allclose(out.joints[0, 0], clip.joints[0, 0], atol=1e-5)
    assert out.fk_residual() < 1e-4  # a rigid yaw keeps the clip self-consistent


def test_head_tilt_moves_only_o_head(clip):
    v = evaluate_perturbed(clip, Perturbation(head_tilt_deg=60))
    assert v["O_head"] == pytest.approx(2 * np.sqrt(2) * np.sin(np.deg2rad(30)), rel=1e-3)
    assert v["MPJPE"] < 1e-3 and v["T_head"] < 1e-3


def test_sweep_is_monotone_and_rejects_unknown_knobs(clip):
    res = sweep(clip, "jitter_m", [0.0, 0.02, 0.05])
    assert np.all(np.diff([r["MPJPE"] for r in res]) > 0)
    with pytest.raises(ValueError, match="unknown perturbation 'seed'"):
        sweep(clip, "seed", [1])


def test_every_metric_is_explained(clip):
    v = evaluate_perturbed(clip, Perturbation(jitter_m=0.01))
    assert set(v) == set(METRIC_INFO)
    table = explain_metrics(v)
    assert table.count("\n") == len(v) + 1 and all(f"| {k} |" in table for k in v)
    with pytest.raises(KeyError, match="no description"):
        explain_metrics({"Bogus": 1.0})


def test_markdown_table_formats_floats():
    assert markdown_table(("a", "b"), [(1.2345, "x")]) == "| a | b |\n|---|---|\n| 1.23 | x |"
