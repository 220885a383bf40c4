"""The embedded clips are real, plausible human motion on the canonical body (read back from data_tiny)."""

from __future__ import annotations

import numpy as np
import pytest

from egoego_lib.body import canonical_skeleton
from egoego_lib.conventions import HEAD
from egoego_lib.motion import MotionClip, clip_paths, clip_qa, load_clips

CLIPS = clip_paths("data_tiny")
UPRIGHT = ("01_01", "humanoid3d_walk", "humanoid3d_run", "humanoid3d_punch", "humanoid3d_jump")


@pytest.mark.parametrize("path", CLIPS, ids=lambda p: p.stem)
def test_clip_is_canonical_and_floored(path):
    clip = MotionClip.load(path)
    assert clip.fps == 30 and clip.licence
    assert clip.fk_residual() < 1e-4
    qa = clip_qa(clip)
    assert qa["bone_length_spread_mm"] < 0.1
    # the floor is at z = 0: feet touch it, and nothing sinks far below it
    assert -0.08 < qa["min_foot_height_m"] < 0.03
    lengths = np.linalg.norm(
        clip.joints[0, 1:] - clip.joints[0, list(canonical_skeleton().parents[1:])], axis=-1
    )
    np.testing.assert_allclose(lengths, canonical_skeleton().bone_lengths[1:], atol=1e-4)


@pytest.mark.parametrize("name", UPRIGHT)
def test_upright_clips_look_human(name):
    clip = MotionClip.load(next(p for p in CLIPS if p.stem == name))
    qa = clip_qa(clip)
    assert 1.3 < qa["median_head_height_m"] < 1.6
    assert qa["foot_on_floor_share"] > 0.4
    head_up = clip.rotations[:, HEAD] @ np.array([0.0, 1.0, 0.0])
    assert np.median(head_up[:, 2]) > 0.8  # the head is mostly upright


def test_walk_faces_where_it_goes():
    clip = MotionClip.load(next(p for p in CLIPS if p.stem == "humanoid3d_walk"))
    j = clip.joints.astype(np.float64)
    facing = np.cross(j[:, 1] - j[:, 2], [0.0, 0.0, 1.0])[:, :2]
    vel = np.gradient(j[:, 0, :2], axis=0)
    cos = (
        (facing * vel).sum(-1)
        / np.linalg.norm(facing, axis=-1)
        / np.maximum(np.linalg.norm(vel, axis=-1), 1e-9)
    )
    assert np.median(cos) > 0.95
    assert clip.seconds >= 10.0  # looped from the 1.3 s original


def test_splits_load():
    assert len(load_clips("data_tiny", "train")) > len(load_clips("data_tiny", "test")) > 0
