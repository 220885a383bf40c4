"""Finding runs: the shipped default weights (small, with provenance, loadable), user folders, errors."""

from __future__ import annotations

import numpy as np
import pytest

from egoego_lib.motion import load_clips
from egoego_lib.pipeline import Stage2Predictor, head_of
from egoego_lib.pipeline.registry import DEFAULT_RUNS, resolve_run, slim_checkpoint
from egoego_lib.train import load_run
from egoego_lib.train.checkpoint import CheckpointError


def test_default_weights_are_small_documented_and_load():
    path, trained = resolve_run("default", "diffusion")
    assert path == DEFAULT_RUNS["diffusion"] and not trained
    size = (path / "last.pt").stat().st_size
    assert size < 20e6
    prov = (path / "PROVENANCE.md").read_text()
    assert (
        "mocap.cs.cmu.edu" in prov and "scripts/train_default_weights.py" in prov and "cmu_iclone_cc" in prov
    )
    run = load_run(path)
    assert run.config.kind == "diffusion" and run.config.data.representation == "head_relative"
    assert run.complete and run.step > 0
    clip = load_clips("data_tiny", "test")[0].slice(0, 60)
    body = Stage2Predictor(run).predict(*head_of(clip), 1)
    np.testing.assert_allclose(body.joints[0, :, 15], clip.joints[:, 15], atol=1e-5)  # the head is given


def test_unknown_specs_are_clear_errors(tmp_path):
    with pytest.raises(CheckpointError, match="no shipped default weights for 'headnet'"):
        resolve_run("default", "headnet")
    with pytest.raises(CheckpointError, match=r"nope: no such run \(give a run folder"):
        resolve_run(tmp_path / "nope", "diffusion")
    assert resolve_run(tmp_path, "diffusion") == (tmp_path, False)


def test_slim_checkpoint_keeps_what_inference_needs(tmp_path):
    out = slim_checkpoint(DEFAULT_RUNS["diffusion"], tmp_path / "copy", {"why": "test"})
    a, b = load_run(DEFAULT_RUNS["diffusion"]), load_run(out.parent)
    for (k, v), (_, w) in zip(a.model.state_dict().items(), b.model.state_dict().items(), strict=True):
        assert k and np.array_equal(v.numpy(), w.numpy())
    assert b.normalizer is not None and b.config == a.config


def test_body_command_samples_the_default_weights_and_refuses_bad_tracks(tmp_path, capsys):
    from egoego_lib.pipeline.infer import body_command, load_body_samples
    from egoego_lib.pipeline.stage2 import save_head_track

    clip = load_clips("data_tiny", "test")[0].slice(0, 40)
    p, R = head_of(clip)
    track = save_head_track(tmp_path / "head.npz", p, R)
    out = tmp_path / "body.npz"
    assert body_command(track, out, samples=2, steps=5, progress=False) == 0
    drawn = load_body_samples(out).samples.joints
    assert drawn.shape == (2, 40, 22, 3) and not np.allclose(drawn[0], drawn[1])
    np.testing.assert_allclose(drawn[:, :, 15], np.broadcast_to(p, (2, 40, 3)), atol=1e-5)
    mode = tmp_path / "mode.npz"
    assert body_command(track, mode, samples=2, steps=5, temperature=0.0, progress=False) == 0
    modes = load_body_samples(mode).samples.joints
    np.testing.assert_allclose(modes[0], modes[1], atol=1e-6)  # no starting noise: one answer
    p[17, 0] += 3.0
    bad = save_head_track(tmp_path / "jump.npz", p, R)
    assert body_command(bad, tmp_path / "no.npz", steps=5, progress=False) == 2
    assert "between frames 16 and 17" in capsys.readouterr().err and not (tmp_path / "no.npz").exists()
