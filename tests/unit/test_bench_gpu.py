"""bench/bench_gpu.py, the script a session runs when a GPU is lent: it must work before anyone has one
(a smoke run on the CPU with the tiny preset), and skip cleanly where no GPU is."""

from __future__ import annotations

import importlib.util
import json

import pytest
import torch

from egoego_lib.eval.targets import SKIPPED
from egoego_lib.paths import REPO_ROOT


def bench_gpu():
    spec = importlib.util.spec_from_file_location("bench_gpu", REPO_ROOT / "bench" / "bench_gpu.py")
    module = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    spec.loader.exec_module(module)
    return module


def test_the_gpu_bench_runs_on_the_cpu_and_writes_its_figures(tmp_path, capsys):
    out = tmp_path / "gpu.json"
    rc = bench_gpu().main(device="cpu", preset="tiny", batch=2, steps=1, ddpm=False, repeats=1, json_out=out)
    assert rc == 0
    figures = json.loads(out.read_text())
    assert figures["device"].startswith("CPU") and [r["representation"] for r in figures["rows"]] == [
        "head_relative",
        "official",
    ]
    for r in figures["rows"]:
        assert r["steps_per_s_fp32"] > 0 and r["hours_to_800k_bf16"] > 0 and r["ddim50_s_per_window"] > 0
        assert r["cpu_agreement_mm"] == 0.0  # the CPU against itself
    assert "| head_relative |" in capsys.readouterr().out


@pytest.mark.skipif(torch.cuda.is_available(), reason="a GPU is here")
def test_without_a_gpu_the_bench_skips():
    assert bench_gpu().main(device="cuda") == SKIPPED
