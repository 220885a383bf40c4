"""DeepMimic, AMASS and native npz importers, the clip format, and the batch import."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from egoego_lib.body import canonical_skeleton, forward_kinematics
from egoego_lib.conventions import HEAD, R_WORLD_REST
from egoego_lib.geometry.rotations import axis_angle_to_matrix
from egoego_lib.motion.clip import ClipError, MotionClip
from egoego_lib.motion.deepmimic import FRAME_SIZE, QUAT_SPANS, deepmimic_source_track, tile_loop
from egoego_lib.motion.importer import ImportOptions, clip_qa, import_file, import_sources, read_index
from egoego_lib.motion.retarget import retarget
from tests.factories import write_amass_npz


# --- DeepMimic -----------------------------------------------------------------------------------
def _deepmimic_walk(T: int = 40, fps: float = 30.0) -> np.ndarray:
    """Identity pose, root moving along DeepMimic +x (its forward) at 1 m/s, legs swinging."""
    frames = np.zeros((T, FRAME_SIZE))
    frames[:, 0] = 1.0 / fps
    frames[:, 1] = np.arange(T) / fps
    frames[:, 2] = 0.9
    frames[:, [c for c, _ in QUAT_SPANS]] = 1.0  # identity quaternions (w first)
    swing = 0.4 * np.sin(np.arange(T) / fps * 2 * np.pi)
    # hip swing about DeepMimic z (the lateral axis): quaternion (cos, 0, 0, sin)
    frames[:, 16], frames[:, 19] = np.cos(swing / 2), np.sin(swing / 2)
    frames[:, 30], frames[:, 33] = np.cos(-swing / 2), np.sin(-swing / 2)
    return frames


def test_deepmimic_walk_faces_its_velocity_and_head_is_upright():
    track = deepmimic_source_track(_deepmimic_walk(), 30.0)
    joints, rot, _ = retarget(track)
    left_minus_right = joints[:, 1] - joints[:, 2]
    facing = np.cross(left_minus_right, [0.0, 0.0, 1.0])
    velocity = joints[-1, 0] - joints[0, 0]
    cos = facing[:, :2] @ velocity[:2] / np.linalg.norm(facing[:, :2], axis=-1) / np.linalg.norm(velocity[:2])
    assert cos.min() > 0.99
    head_forward = rot[:, HEAD] @ np.array([0.0, 0.0, 1.0])
    head_up = rot[:, HEAD] @ np.array([0.0, 1.0, 0.0])
    assert (head_forward[:, :2] @ velocity[:2] / np.linalg.norm(velocity[:2])).min() > 0.99
    assert head_up[:, 2].min() > 0.99
    # spine1, spine2, the toes and the collars are synthesized; everything else is measured
    assert set(np.flatnonzero(track.virtual)) == {3, 6, 10, 11, 13, 14}


def test_deepmimic_hanging_arms_rest_maps_to_arms_down():
    # Rest correction: DeepMimic's identity pose has the arms hanging; the canonical arms must hang too.
    joints, _, _ = retarget(deepmimic_source_track(_deepmimic_walk(2), 30.0))
    upper_arm = joints[0, 18] - joints[0, 16]
    assert upper_arm[2] / np.linalg.norm(upper_arm) < -0.99


def test_tile_loop_continues_the_root():
    frames = _deepmimic_walk(31)
    tiled = tile_loop(frames, 3)
    assert len(tiled) == 3 * 30 + 1
    step = np.diff(tiled[:, 1])
    np.testing.assert_allclose(step, step[0], atol=1e-9)  # constant forward speed across the seams


def test_deepmimic_bad_files(tmp_path):
    bad = tmp_path / "short.txt"
    bad.write_text(json.dumps({"Loop": "wrap", "Frames": [[0.03] * 20]}))
    with pytest.raises(ClipError, match=r"short\.txt: each frame must have 44"):
        import_file(bad)
    empty = tmp_path / "empty.txt"
    empty.write_text(json.dumps({"Loop": "none", "Frames": []}))
    with pytest.raises(ClipError, match=r"empty\.txt"):
        import_file(empty)
    zero = _deepmimic_walk(3)
    zero[1, 8:12] = 0.0
    zq = tmp_path / "zero_quat.txt"
    zq.write_text(json.dumps({"Loop": "none", "Frames": zero.tolist()}))
    with pytest.raises(ClipError, match=r"zero_quat\.txt: zero-length quaternion in frame 1"):
        import_file(zq)
    broken = tmp_path / "broken.json"
    broken.write_text('{"Frames": [[0.03, 1, 2,')
    with pytest.raises(ClipError, match=r"broken\.json: not valid JSON"):
        import_file(broken)


# --- AMASS ---------------------------------------------------------------------------------------
@pytest.mark.parametrize(("fps", "key"), [(60.0, "mocap_framerate"), (120.0, "mocap_frame_rate")])
def test_amass_npz_is_fk_on_the_canonical_skeleton(tmp_path, fps, key):
    path = tmp_path / "subject_walk_poses.npz"
    data = write_amass_npz(path, T=121, fps=fps, fps_key=key)
    clip, facts = import_file(path)
    assert facts["format"] == "amass" and clip.name == "subject_walk"
    step = int(fps // 30)
    assert clip.num_frames == (121 - 1) // step + 1
    local = axis_angle_to_matrix(data["poses"][::step, :66].reshape(-1, 22, 3))
    want, _ = forward_kinematics(local, data["trans"][::step] + canonical_skeleton().rest_joints[0])
    rel = clip.joints - clip.joints[:, :1]
    np.testing.assert_allclose(rel, want - want[:, :1], atol=1e-4)
    # the root follows trans (up to the floor / centring shift)
    np.testing.assert_allclose(np.diff(clip.joints[:, 0], axis=0), np.diff(want[:, 0], axis=0), atol=1e-4)


@pytest.mark.parametrize(
    ("arrays", "message"),
    [
        (
            {"poses": np.zeros((10, 30)), "trans": np.zeros((10, 3)), "mocap_framerate": 30.0},
            "'poses' must be",
        ),
        (
            {"poses": np.zeros((10, 156)), "trans": np.zeros((9, 3)), "mocap_framerate": 30.0},
            "'trans' must be",
        ),
        ({"poses": np.full((10, 156), np.nan), "trans": np.zeros((10, 3)), "mocap_framerate": 30.0}, "NaN"),
        ({"poses": np.zeros((10, 156)), "trans": np.zeros((10, 3))}, "no frame rate"),
        ({"poses": np.zeros((0, 156)), "trans": np.zeros((0, 3)), "mocap_framerate": 30.0}, "zero-length"),
    ],
)
def test_amass_bad_arrays(tmp_path, arrays, message):
    path = tmp_path / "bad_poses.npz"
    np.savez(path, **arrays)
    with pytest.raises(ClipError, match=message):
        import_file(path)


def test_pickled_npz_is_never_unpickled(tmp_path):
    path = tmp_path / "evil_poses.npz"
    np.savez(path, poses=np.array([{"a": 1}], dtype=object), trans=np.zeros((1, 3)), mocap_framerate=30.0)
    with pytest.raises(ClipError, match=r"evil_poses\.npz: unreadable npz"):
        import_file(path)


# --- native clips ----------------------------------------------------------------------------------
def _rest_clip(T: int = 12, fps: float = 30.0) -> MotionClip:
    joints, rot = canonical_skeleton().rest_pose_world()
    walk = np.stack([np.zeros(T), -np.arange(T) / fps, np.zeros(T)], -1)
    return MotionClip(
        joints[None] + walk[:, None], np.repeat(rot[None], T, 0), fps=fps, name="rest", licence="CC0"
    )


def test_clip_round_trip_and_determinism(tmp_path):
    clip = _rest_clip()
    a, b = clip.save(tmp_path / "a.npz"), clip.save(tmp_path / "b.npz")
    assert a.read_bytes() == b.read_bytes()
    back = MotionClip.load(a)
    np.testing.assert_array_equal(back.joints, clip.joints)
    assert (back.name, back.licence, back.fps) == ("rest", "CC0", 30.0)


def test_clip_save_is_atomic(tmp_path, monkeypatch):
    import egoego_lib.motion.clip as clip_module

    def boom(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(clip_module, "write_npz_deterministic", boom)
    with pytest.raises(RuntimeError):
        _rest_clip().save(tmp_path / "x.npz")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("joints_shape", "message"), [((5, 21, 3), "joints must be"), ((0, 22, 3), "zero-length")]
)
def test_clip_validation(joints_shape, message):
    with pytest.raises(ClipError, match=message):
        MotionClip(np.zeros(joints_shape), np.zeros((joints_shape[0], 22, 3, 3)) + np.eye(3))


def test_native_import_resamples(tmp_path):
    src = _rest_clip(T=25, fps=60.0).save(tmp_path / "in" / "rest60.npz")
    clip, facts = import_file(src)
    assert facts["format"] == "native" and clip.fps == 30 and clip.num_frames == 13
    assert clip.licence == "CC0"
    assert clip.joints[:, :, 2].min() > -0.02 and clip_qa(clip)["foot_on_floor_share"] == 1.0


# --- batch import ------------------------------------------------------------------------------------
def test_batch_import_reports_bad_files_and_writes_index(tmp_path):
    src = tmp_path / "src"
    (src / "sub").mkdir(parents=True)
    write_amass_npz(src / "good_poses.npz")
    _rest_clip().save(src / "sub" / "native.npz")
    (src / "bad.bvh").write_text("HIERARCHY\nROOT Hips\n{\n")
    (src / "README.txt").write_text("not motion")
    out = tmp_path / "out"
    report = import_sources([src], out, ImportOptions(licence="test"), progress=False)
    assert {r["name"] for r in report.imported} == {"src-good", "sub-native"}
    assert [p for p, _ in report.failed] == [str(src / "bad.bvh")]
    assert [p for p, _ in report.skipped] == [str(src / "README.txt")]
    assert sorted(p.name for p in out.iterdir()) == ["index.jsonl", "src-good.npz", "sub-native.npz"]
    rows = read_index(out / "index.jsonl")
    assert {"bone_length_spread_mm", "foot_on_floor_share", "median_head_height_m"} <= set(rows[0]["qa"])
    assert all(r["licence"] == "test" for r in rows if r["name"] == "src-good")


def test_cli_exits_nonzero_when_a_file_fails(tmp_path):
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\n")
    res = subprocess.run(
        [sys.executable, "-m", "egoego_lib.cli", "import", str(bad), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 2  # nothing imported: a user error (1 when some files imported and some failed)
    assert "FAILED" in res.stderr and "bad.bvh" in res.stderr and "error: nothing imported" in res.stderr
    assert "Traceback" not in res.stderr and not (tmp_path / "o").exists()


def test_rest_pose_head_height_matches_skeleton():
    joints, rot = canonical_skeleton().rest_pose_world()
    assert joints[HEAD, 2] == pytest.approx(canonical_skeleton().head_height)
    np.testing.assert_allclose(rot[HEAD], R_WORLD_REST)
