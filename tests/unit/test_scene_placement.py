"""Placement and the penetration cut (the ARES recipe)."""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from egoego_lib.conventions import PELVIS
from egoego_lib.motion.clip import MotionClip
from egoego_lib.scene.placement import PlacementConfig, Placer, cut_sequence, motion_windows
from egoego_lib.scene.procedural import ProceduralSceneConfig, make_procedural_scene
from egoego_lib.synth.walks import procedural_walk

EMPTY = ProceduralSceneConfig(
    shapes=("rectangle",), furniture_per_10m2=(0.0, 0.0), atlas_size=512, texels_per_metre=20.0
)
FURNISHED = ProceduralSceneConfig(furniture_per_10m2=(3.0, 3.0), atlas_size=1024, texels_per_metre=40.0)


@pytest.fixture(scope="module")
def empty_room():
    return make_procedural_scene(11, EMPTY)


@settings(max_examples=100, deadline=None)
@given(
    trace=st.lists(st.floats(0, 3, allow_nan=False), min_size=1, max_size=200),
    seed=st.integers(0, 1000),
    drop=st.integers(0, 20),
)
def test_cut_is_at_the_first_bad_frame(trace, seed, drop):
    trace = np.array(trace)
    inside = np.random.default_rng(seed).random(len(trace)) > 0.02
    cut = cut_sequence(trace, inside, threshold=1.5, drop_frames=drop)
    ok_before = (trace[: cut.cut_frame] <= 1.5) & inside[: cut.cut_frame]
    assert ok_before.all()
    assert cut.keep == max(0, cut.cut_frame - drop)
    if cut.cut_frame < len(trace):
        bad_pen = trace[cut.cut_frame] > 1.5
        assert cut.reason == ("penetration" if bad_pen else "left_scene")
        assert bad_pen or not inside[cut.cut_frame]
    else:
        assert cut.reason == "end"


def test_windows_tile_the_clip():
    cfg = PlacementConfig()
    for n in (1, 79, 150, 151, 449, 450, 1000):
        w = motion_windows(n, cfg)
        assert w[0][0] == 0 and w[-1][1] == n
        assert all(a[1] == b[0] for a, b in itertools.pairwise(w))
        assert all(0 < b - a <= cfg.window for a, b in w)


def test_config_rejects_impossible_windows():
    with pytest.raises(ValueError, match="window"):
        PlacementConfig(window=60, min_frames=70)


def test_standing_clip_is_placed_on_the_floor_with_official_yaws(empty_room):
    clip = procedural_walk(150, speed=0.0, turn_rate_deg=0.0, seed=1)
    placer = Placer(empty_room)
    rng = np.random.default_rng(0)
    for _ in range(5):
        pl = placer.place(clip, rng)
        assert pl.accepted and pl.cut.reason == "end" and pl.cut.keep == 140 and pl.attempts == 1
        assert np.isclose(np.degrees(pl.yaw) % 20.0, 0.0) or np.isclose(np.degrees(pl.yaw) % 20.0, 20.0)
        placed = pl.apply(clip)
        lowest = placer.body.world(placed.joints, placed.rotations)[..., 2].min(axis=1)
        assert abs(np.quantile(lowest, 0.2)) < 1e-6  # feet on the floor...
        assert lowest.min() > -0.02 and lowest.max() < 0.05  # ...all along the clip
        assert empty_room.floor.contains(placed.joints[0, PELVIS, :2])
        assert np.all(pl.penetration[: pl.cut.keep] <= pl.threshold)
        # the clip's heading turns by the yaw
        np.testing.assert_allclose(
            placed.rotations[0, PELVIS], pl.rotation @ clip.rotations[0, PELVIS], atol=1e-5
        )


def test_walk_into_a_wall_is_cut_before_it(empty_room):
    placer = Placer(empty_room, replace(PlacementConfig(), tries=1))
    clip = procedural_walk(150, speed=1.2, turn_rate_deg=0.0, heading_deg=0.0, seed=2)
    lo, hi = empty_room.bounds
    # start 1.5 m before the +x wall, walking along +x (yaw 0): the wall is hit after ~1 s
    start = np.array([hi[0] - 1.5, (lo[1] + hi[1]) / 2])
    root0 = clip.joints[0, PELVIS, :2]
    lift = placer.lift(clip)
    trace, cut = placer.evaluate(clip, 0.0, np.array([*(start - root0), lift]))
    assert cut.reason == "penetration"
    assert 10 < cut.cut_frame < 45
    assert trace[cut.cut_frame] > placer.threshold
    # the body at the cut frame reaches the wall; before the cut it does not go deep
    placed = clip.with_rigid(np.eye(3), np.array([*(start - root0), lift]))
    pts = placer.body.world(
        placed.joints[cut.cut_frame : cut.cut_frame + 1], placed.rotations[cut.cut_frame : cut.cut_frame + 1]
    )
    assert pts[0, :, 0].max() > hi[0]


def test_penetrating_placements_are_rejected_with_a_reason():
    scene = make_procedural_scene(5, FURNISHED)
    placer = Placer(scene, replace(PlacementConfig(), tries=3))
    # a clip that walks fast in a straight line for 5 s leaves or hits something in every try
    clip = procedural_walk(150, speed=3.0, turn_rate_deg=0.0, seed=3)
    pl = placer.place(clip, np.random.default_rng(0))
    assert not pl.accepted and pl.attempts == 3
    assert pl.cut.keep < 70 and pl.cut.reason in ("penetration", "left_scene")


def test_placement_is_deterministic_for_a_seed(empty_room):
    placer = Placer(empty_room)
    clip = procedural_walk(150, speed=0.8, turn_rate_deg=20.0, seed=4)
    a = placer.place(clip, np.random.default_rng(42))
    b = placer.place(clip, np.random.default_rng(42))
    assert a.yaw == b.yaw
    np.testing.assert_array_equal(a.translation, b.translation)
    np.testing.assert_array_equal(a.penetration, b.penetration)


def test_feet_go_on_the_floor_even_if_the_clip_starts_in_the_air(empty_room):
    placer = Placer(empty_room)
    clip = procedural_walk(150, speed=1.0, seed=5)
    jumped = clip.joints.copy()
    jumped[:10, :, 2] += np.linspace(0.3, 0.0, 10)[:, None]  # starts mid-jump
    airborne = MotionClip(joints=jumped, rotations=clip.rotations, name="jump-start")
    assert placer.lift(airborne) == pytest.approx(placer.lift(clip), abs=1e-3)
    raised = clip.with_rigid(np.eye(3), np.array([0.0, 0.0, 0.25]))  # a clip with another floor height
    assert placer.lift(raised) == pytest.approx(placer.lift(clip) - 0.25, abs=1e-6)
