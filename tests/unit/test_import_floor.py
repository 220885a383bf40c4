"""Floors from the lowest sustained contact (robust to jumps, flips, lying down), tilted capture floors
levelled, reference frames and teleports cut, QA warnings, and clip names that say where a take came from."""

from __future__ import annotations

import json

import numpy as np
import pytest

from egoego_lib.conventions import HEAD
from egoego_lib.geometry.gravity import yaw_rotation
from egoego_lib.geometry.rotations import axis_angle_to_matrix
from egoego_lib.motion import MotionClip, load_clips
from egoego_lib.motion.clip import ClipError
from egoego_lib.motion.floor import estimate_floor_height, floor_tilt
from egoego_lib.motion.importer import (
    ImportOptions,
    clip_subject,
    continuous_span,
    import_file,
    import_sources,
    level_floor,
    qa_warnings,
    read_index,
)
from tests.factories import canonical_bvh_text, random_local_rotations

FPS = 30.0


@pytest.fixture(scope="module")
def walk() -> np.ndarray:
    """data_tiny's looped DeepMimic walk (10 s, floored at z = 0), with its own estimated floor removed."""
    clip = next(c for c in load_clips("data_tiny") if c.name == "humanoid3d_walk")
    j = clip.joints.astype(np.float64)
    return j - [0.0, 0.0, estimate_floor_height(j, FPS)]


def _rigid(j: np.ndarray, R: np.ndarray, lift: np.ndarray) -> np.ndarray:
    """Rotate each frame's body about its own pelvis by R (T,3,3), then lift it by ``lift`` (T,)."""
    c = j[:, :1]
    return np.einsum("tij,tkj->tki", R, j - c) + c + lift[:, None, None] * [0.0, 0.0, 1.0]


def test_floor_follows_a_shift(walk):
    assert estimate_floor_height(walk, FPS) == pytest.approx(0.0, abs=1e-9)
    assert estimate_floor_height(walk + np.array([0.0, 0.0, 0.37]), FPS) == pytest.approx(0.37, abs=1e-6)


def test_floor_ignores_a_jump(walk):
    j = walk.copy()
    t = np.arange(len(j)) / FPS
    air = (t > 3.0) & (t < 3.6)
    j[air] += (0.4 * np.sin(np.pi * (t[air] - 3.0) / 0.6))[:, None, None] * [0.0, 0.0, 1.0]
    assert estimate_floor_height(j, FPS) == pytest.approx(0.0, abs=0.005)


def test_floor_ignores_a_flip(walk):
    T = len(walk)
    t = np.arange(T) / FPS
    phase = np.clip((t - 4.0) / 0.8, 0.0, 1.0)
    angle = 2 * np.pi * phase
    R = axis_angle_to_matrix(np.stack([angle, np.zeros(T), np.zeros(T)], -1))
    lift = np.where((phase > 0) & (phase < 1), 1.0 * np.sin(np.pi * phase), 0.0)
    assert estimate_floor_height(_rigid(walk, R, lift), FPS) == pytest.approx(0.0, abs=0.005)


def test_floor_under_a_get_up(walk):
    """2 s lying on the back (torso horizontal, back on the floor), then getting up and walking."""
    lying = _rigid(
        walk[:60],
        np.broadcast_to(axis_angle_to_matrix(np.array([-np.pi / 2, 0.0, 0.0])), (60, 3, 3)),
        np.zeros(60),
    )
    lying = lying - [0.0, 0.0, lying[:, [0, 3, 6, 9, 15], 2].min() - 0.06]  # back and head rest on the floor
    j = np.concatenate([lying, walk], 0)
    assert estimate_floor_height(j, FPS) == pytest.approx(0.0, abs=0.01)
    # lying only, the feet raised: the body, not the feet, finds the floor
    feet_up = lying.copy()
    feet_up[:, [4, 5, 7, 8, 10, 11], 2] += 0.3
    assert abs(estimate_floor_height(feet_up, FPS)) < 0.03


def test_tilted_capture_floor_is_levelled(walk):
    j0 = walk[:150]  # 5 s of walking, about 6 m
    heading = j0[-1, 0, :2] - j0[0, 0, :2]
    side = np.array([-heading[1], heading[0], 0.0]) / np.linalg.norm(heading)
    R = axis_angle_to_matrix(side * np.deg2rad(1.5))  # the floor rises 1.5 degrees along the walk
    tilted = (j0 - j0[:1, :1]) @ R.T
    _, tilt = floor_tilt(tilted, FPS)
    assert tilt == pytest.approx(1.5, abs=0.3)
    rot = np.broadcast_to(np.eye(3), (*tilted.shape[:2], 3, 3))
    levelled, _, removed = level_floor(tilted, rot, FPS)
    assert removed == pytest.approx(tilt)
    low = levelled[:, [7, 8, 10, 11], 2].min(1)
    low -= estimate_floor_height(levelled, FPS)
    first, last = np.percentile(low[:45], 5), np.percentile(low[-45:], 5)
    assert abs(first - last) < 0.01  # level: the feet reach the floor at both ends
    small = (j0 - j0[:1, :1]) @ axis_angle_to_matrix(side * np.deg2rad(0.2)).T
    assert level_floor(small, rot, FPS)[2] == 0.0


# --- reference frames, teleports, QA ------------------------------------------------------------
def _bvh_lines(T: int = 90, seed: int = 1):
    """A 3 s walk-like take at 30 fps with the arms down (so a T-pose frame is far from any of its poses)."""
    local = random_local_rotations(T, seed=seed, scale=0.1)
    for j, sign in ((16, 1.0), (17, -1.0)):  # shoulders: arms down by 75 degrees
        local[:, j] = local[:, j] @ axis_angle_to_matrix(np.array([0.0, 0.0, -sign * np.deg2rad(75.0)]))
    root = np.stack([np.linspace(0, 3.0, T), np.full(T, 0.93), np.zeros(T)], -1)
    return canonical_bvh_text("cmu_3dsmax", local, root, unit="cm", fps=FPS).splitlines()


def test_reference_t_pose_frame_is_cut_without_a_warning(tmp_path):
    lines = _bvh_lines()
    k = lines.index("MOTION")
    first = lines[k + 3].split()
    tpose = ["0.0"] * len(first)
    tpose[:3] = first[:3]  # a T-pose at the take's start position, as cgspeed's conversions begin
    lines[k + 1] = f"Frames: {int(lines[k + 1].split()[1]) + 1}"
    lines.insert(k + 3, " ".join(tpose))
    path = tmp_path / "tpose.bvh"
    path.write_text("\n".join(lines) + "\n")
    _, facts = import_file(path)
    assert facts["trimmed_frames"] == {"start": 1, "end": 0, "teleports": 0}
    assert facts["qa_warnings"] == []


def test_teleport_keeps_the_longest_stretch_and_warns(tmp_path):
    lines = _bvh_lines()
    k = lines.index("MOTION")
    for i in range(k + 3 + 60, len(lines)):  # from frame 60 on, the root jumps 1.5 m sideways
        v = lines[i].split()
        v[0] = f"{float(v[0]) + 150.0:.6f}"  # cm
        lines[i] = " ".join(v)
    path = tmp_path / "teleport.bvh"
    path.write_text("\n".join(lines) + "\n")
    _, facts = import_file(path)
    assert facts["trimmed_frames"] == {"start": 0, "end": 30, "teleports": 1}
    assert any("teleport" in w for w in facts["qa_warnings"])
    with pytest.raises(ClipError, match=r"teleport\.bvh: implausible QA \(--strict-qa\): 1 root teleport"):
        import_file(path, ImportOptions(strict_qa=True))


def test_continuous_span_leaves_fast_motion_alone():
    t = np.arange(120) / 120.0
    p = np.zeros((120, 22, 3))
    p[:, 20, 0] = 0.5 * np.sin(2 * np.pi * 3 * t)  # a hand at ~9 m/s peak: fast, but motion
    assert continuous_span(p, 120.0) == (0, 120, {})


def _clip(joints: np.ndarray) -> MotionClip:
    T = len(joints)
    return MotionClip(
        joints=joints, rotations=np.broadcast_to(np.eye(3), (T, 22, 3, 3)).copy(), fps=30, name="x"
    )


def test_qa_warnings(walk):
    assert qa_warnings(_clip(walk), {"floor_shift_m": 0.05}) == []
    tall = walk + np.array([0.0, 0.0, 0.9])
    warn = qa_warnings(_clip(tall), {"floor_shift_m": 0.05})
    assert any(w.startswith("head at 2.") for w in warn)
    assert any("a foot is on the floor in 0%" in w for w in warn)
    assert qa_warnings(_clip(walk), {"floor_shift_m": 1.85}) == ["floor shift of +1.85 m (more than 0.5 m)"]
    assert np.median(tall[:, HEAD, 2]) > 2.0


# --- names, subjects, split ------------------------------------------------------------------------
def test_names_say_where_a_take_came_from_and_split_holds_out_subjects(tmp_path):
    src = tmp_path / "corpus"
    text = "\n".join(_bvh_lines(40)) + "\n"
    for rel in (
        "daz/08/08_07.bvh",
        "jump/cmu01-09/08/08_07.bvh",
        "acrnn/indian/04.bvh",
        "acrnn/martial/04.bvh",
        "cc/007/007_01.bvh",
        "loose.bvh",
    ):
        (src / rel).parent.mkdir(parents=True, exist_ok=True)
        (src / rel).write_text(text)
    out = tmp_path / "out"
    report = import_sources([src], out, progress=False, test_subjects=["08"])
    names = sorted(r["name"] for r in report.imported)
    assert names == [
        "acrnn-indian_04",
        "acrnn-martial_04",
        "cc-007_01",
        "corpus-loose",
        "daz-08_07",
        "jump-08_07",
    ]
    rows = {r["name"]: r for r in read_index(out / "index.jsonl")}
    assert rows["jump-08_07"]["source"].endswith("jump/cmu01-09/08/08_07.bvh")
    assert rows["jump-08_07"]["dialect"] == "cmu_3dsmax" and rows["jump-08_07"]["folder"] == "jump"
    assert {n: rows[n]["subject"] for n in names} == {
        "acrnn-indian_04": "94",
        "acrnn-martial_04": "135",
        "cc-007_01": "07",
        "corpus-loose": None,
        "daz-08_07": "08",
        "jump-08_07": "08",
    }
    split = json.loads((out / "split.json").read_text())
    assert split["test"] == ["daz-08_07", "jump-08_07"] and split["test_subjects"] == ["08"]
    assert len(split["train"]) == 4 and split["train_subjects"] == ["07", "135", "94"]
    with pytest.raises(ClipError, match=r"no clips of test subjects \['99'\]"):
        import_sources([src], tmp_path / "out2", progress=False, test_subjects=["99"])


def test_clip_subject_from_names():
    from pathlib import Path

    assert clip_subject(Path("x/007/007_03.bvh")) == "07"
    assert clip_subject(Path("x/140/140_02.txt")) == "140"
    assert clip_subject(Path("humanoid3d_walk.txt")) is None


def test_yaw_helper_is_a_rotation():
    assert np.allclose(yaw_rotation(0.3) @ yaw_rotation(-0.3), np.eye(3))
