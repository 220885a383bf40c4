"""Scale-out: the training CLI under ``torchrun --nproc_per_node 2`` (DDP, gloo on CPU) trains the same model
as one process with the same global batch."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
import torch

from egoego_lib.models import build_model
from egoego_lib.paths import REPO_ROOT
from egoego_lib.train import TrainConfig, read_checkpoint
from tests.unit.test_train import small_data

ARGS = [
    "diffusion",
    "--profile",
    "tiny",
    "--steps",
    "8",
    "--batch-size",
    "4",
    "--checkpoint-every",
    "8",
    "--no-progress",
]


@pytest.mark.slow
def test_torchrun_two_processes_match_one_process(tmp_path):
    data = small_data(tmp_path / "data")
    env = {**os.environ, "MASTER_ADDR": "127.0.0.1", "OMP_NUM_THREADS": "1", "PYTHONPATH": str(REPO_ROOT)}
    common = [*ARGS, "--data", str(data)]
    torchrun = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2", "--standalone"]
    ddp = subprocess.run(
        [*torchrun, "-m", "egoego_lib.train", *common, "--out", str(tmp_path / "ddp")],
        cwd=REPO_ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert ddp.returncode == 0, ddp.stderr[-3000:]
    single = subprocess.run(
        [sys.executable, "-m", "egoego_lib.train", *common, "--out", str(tmp_path / "single")],
        cwd=REPO_ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert single.returncode == 0, single.stderr[-3000:]
    a, b = read_checkpoint(tmp_path / "ddp"), read_checkpoint(tmp_path / "single")
    assert a["provenance"]["world_size"] == 2 and b["provenance"]["world_size"] == 1
    assert a["step"] == b["step"] == 8
    # Same global batch, same noise (StepRandom slices the global draw), gradients averaged by DDP: the
    # runs differ only by floating-point summation order.
    la, lb = [h["loss"] for h in a["history"]], [h["loss"] for h in b["history"]]
    assert la == pytest.approx(lb, rel=1e-4)
    # Adam turns summation-order noise in near-zero gradients into up to ~lr-sized steps, hence atol 1e-3
    # (lr 2e-3); a run whose gradients were not synchronised is off by far more (and by ~4 % in the loss).
    for name, value in b["model"].items():
        torch.testing.assert_close(a["model"][name], value, rtol=0, atol=1e-3, msg=name)
    # ... and it did train: the weights moved away from their (seeded) initial values.
    torch.manual_seed(0)
    init = build_model(TrainConfig.from_dict(a["config"]).model).state_dict()
    assert max(float((a["model"][k] - init[k]).abs().max()) for k in init) > 1e-3
