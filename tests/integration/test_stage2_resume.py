"""Resume after SIGKILL: a training process killed mid-run and restarted with the same command ends where an
uninterrupted run ends (the loop is deterministic in (seed, step) and checkpoints atomically)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from egoego_lib.paths import REPO_ROOT
from egoego_lib.train import read_checkpoint
from tests.unit.test_train import small_data

SCRIPT = """
import sys
from pathlib import Path
from egoego_lib.train import train
from tests.unit.test_train import micro_train_config
cfg = micro_train_config(Path(sys.argv[1]), steps=int(sys.argv[3]), checkpoint_every=10, log_every=10, batch_size=8)
train(cfg, sys.argv[2], progress=False)
"""
STEPS = 300


def _launch(data: Path, out: Path) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(REPO_ROOT), "OMP_NUM_THREADS": "1"}
    return subprocess.Popen(
        [sys.executable, "-c", SCRIPT, str(data), str(out), str(STEPS)], cwd=REPO_ROOT, env=env
    )


def _step(out: Path) -> int:
    try:
        return int(read_checkpoint(out)["step"])
    except Exception:  # not written yet
        return -1


@pytest.mark.slow
def test_sigkill_mid_training_then_restart_matches_uninterrupted(tmp_path):
    data = small_data(tmp_path / "data")
    killed = tmp_path / "killed"
    proc = _launch(data, killed)
    deadline = time.time() + 60
    while _step(killed) < 30 and proc.poll() is None and time.time() < deadline:
        time.sleep(0.005)
    time.sleep(0.05)  # let it run past the checkpoint, so the kill lands between checkpoints
    proc.send_signal(signal.SIGKILL)
    assert proc.wait() == -signal.SIGKILL, "the run finished before it could be killed; raise STEPS"
    at_kill = read_checkpoint(killed)  # the checkpoint on disk is whole, not half-written
    assert 30 <= at_kill["step"] < STEPS and not at_kill["complete"]

    assert _launch(data, killed).wait() == 0  # same command: resumes
    reference = tmp_path / "reference"
    assert _launch(data, reference).wait() == 0

    a, b = read_checkpoint(killed), read_checkpoint(reference)
    assert a["step"] == b["step"] == STEPS and a["complete"]
    for key in ("model", "ema"):
        for name, value in b[key].items():
            torch.testing.assert_close(a[key][name], value, rtol=0, atol=1e-6, msg=f"{key}.{name}")
    losses_a = [h["loss"] for h in a["history"]]
    losses_b = [h["loss"] for h in b["history"]]
    assert [h["step"] for h in a["history"]] == [h["step"] for h in b["history"]]
    assert losses_a == pytest.approx(losses_b, abs=1e-6)
