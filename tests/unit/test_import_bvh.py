"""BVH parsing, dialect and unit detection, retargeting exactness, and bad-input errors."""

from __future__ import annotations

import numpy as np
import pytest

from egoego_lib.body import canonical_skeleton
from egoego_lib.motion.bvh import BVHError, read_bvh
from egoego_lib.motion.bvh_dialects import DIALECTS, bvh_source_track
from egoego_lib.motion.clip import ClipError
from egoego_lib.motion.importer import ImportOptions, import_file
from egoego_lib.motion.retarget import retarget
from tests.factories import canonical_bvh_text, canonical_world_motion, random_local_rotations

T = 36
PLAIN_DIALECTS = [d for d, t in DIALECTS.items() if not any("|" in v or "End Site" in v for v in t.values())]


@pytest.fixture
def motion():
    local = random_local_rotations(T, seed=3)
    root = np.stack([np.linspace(0, 1.2, T), np.full(T, 0.95), 0.1 * np.sin(np.arange(T) / 5)], -1)
    return local, root


@pytest.mark.parametrize("dialect", PLAIN_DIALECTS)
@pytest.mark.parametrize("unit", ["m", "cm", "inch", "cmu"])
def test_canonical_skeleton_bvh_retargets_exactly(tmp_path, motion, dialect, unit):
    local, root = motion
    path = tmp_path / "clip.bvh"
    path.write_text(canonical_bvh_text(dialect, local, root, unit=unit))
    track, facts = bvh_source_track(read_bvh(path))
    assert facts["dialect"] == dialect and facts["unit"] == unit
    joints, rot, scale = retarget(track)
    want_j, want_r = canonical_world_motion(local, root)
    assert scale == pytest.approx(1.0, abs=1e-6)
    np.testing.assert_allclose(joints, want_j, atol=1e-5)
    np.testing.assert_allclose(rot, want_r, atol=1e-5)


def test_bigger_subject_is_scaled_by_leg_length(tmp_path, motion):
    local, root = motion
    path = tmp_path / "big.bvh"
    path.write_text(canonical_bvh_text("cmu_3dsmax", local, root, unit="cm", body_scale=1.2))
    joints, rot, scale = retarget(bvh_source_track(read_bvh(path))[0])
    want_j, want_r = canonical_world_motion(local, root)
    assert scale == pytest.approx(1 / 1.2, rel=1e-6)
    # Same pose on the canonical body, root trajectory scaled back to canonical size.
    np.testing.assert_allclose(joints, want_j, atol=1e-5)
    np.testing.assert_allclose(rot, want_r, atol=1e-5)


def test_import_file_resamples_floors_and_centres(tmp_path, motion):
    local, root = motion
    path = tmp_path / "clip.bvh"
    path.write_text(canonical_bvh_text("cmu_motionbuilder", local, root, unit="cm", fps=60.0))
    clip, facts = import_file(path, ImportOptions())
    assert clip.fps == 30 and clip.num_frames == (T - 1) // 2 + 1
    assert facts["source_fps"] == pytest.approx(60.0, rel=1e-5)
    assert clip.joints[0, 0, :2] == pytest.approx([0.0, 0.0], abs=1e-6)
    assert clip.fk_residual() < 1e-5
    # Every other source frame survives unchanged up to the floor/centring translation.
    want_j, _ = canonical_world_motion(local, root)
    rel = clip.joints - clip.joints[:, :1]
    np.testing.assert_allclose(rel, (want_j - want_j[:, :1])[::2], atol=1e-4)


def test_bone_lengths_are_canonical_after_import(tmp_path, motion):
    local, root = motion
    path = tmp_path / "big.bvh"
    path.write_text(canonical_bvh_text("cmu_3dsmax", local, root, body_scale=0.8))
    clip, _ = import_file(path)
    skel = canonical_skeleton()
    for j, p in enumerate(skel.parents):
        if p >= 0:
            lengths = np.linalg.norm(clip.joints[:, j] - clip.joints[:, p], axis=-1)
            np.testing.assert_allclose(lengths, skel.bone_lengths[j], atol=1e-5)


# --- bad input -------------------------------------------------------------------------------
def _good_text(motion) -> str:
    local, root = motion
    return canonical_bvh_text("cmu_3dsmax", local, root)


def test_truncated_bvh_names_file_and_problem(tmp_path, motion):
    text = _good_text(motion)
    path = tmp_path / "cut.bvh"
    path.write_text(text[: int(len(text) * 0.8)])
    with pytest.raises(BVHError, match=r"cut\.bvh: truncated"):
        read_bvh(path)


def test_truncated_hierarchy(tmp_path, motion):
    text = _good_text(motion)
    path = tmp_path / "cut.bvh"
    path.write_text(text[: text.index("MOTION") // 2])
    with pytest.raises(BVHError, match=r"cut\.bvh: .*(end of file|truncated)"):
        read_bvh(path)


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda s: s.replace("HIERARCHY", "HIERARCHX", 1), "not a BVH file"),
        (lambda s: s.replace("Zrotation", "Wrotation", 1), "unknown channel 'Wrotation'"),
        (lambda s: s.replace("OFFSET", "OFFSETT", 2), "expected 'OFFSET'"),
        (lambda s: s.replace("Frames: 36", "Frames: 0"), "zero-length"),
        (lambda s: s.replace("Frame Time: ", "Frame Time: -"), "Frame Time must be positive"),
    ],
)
def test_malformed_bvh(tmp_path, motion, mutate, message):
    path = tmp_path / "bad.bvh"
    path.write_text(mutate(_good_text(motion)))
    with pytest.raises(BVHError, match=message):
        read_bvh(path)


def test_nan_in_motion(tmp_path, motion):
    lines = _good_text(motion).splitlines()
    lines[-3] = "nan " + lines[-3].split(" ", 1)[1]
    path = tmp_path / "nan.bvh"
    path.write_text("\n".join(lines))
    with pytest.raises(BVHError, match=r"nan\.bvh: line \d+: NaN or Inf in frame"):
        read_bvh(path)


def _motion_line_numbers(text: str) -> list[int]:
    lines = text.splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.startswith("Frame Time:")) + 1
    return list(range(start, len(lines)))


def test_unbalanced_motion_lines_name_the_line(tmp_path, motion):
    """One line 3 values short and a later one 3 long: as one stream of numbers they cancel out."""
    lines = _good_text(motion).splitlines()
    idx = _motion_line_numbers("\n".join(lines))
    short, long = idx[5], idx[9]
    moved = lines[short].split()
    lines[short] = " ".join(moved[:-3])
    lines[long] = lines[long] + " " + " ".join(moved[-3:])
    path = tmp_path / "shifted.bvh"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(
        BVHError, match=rf"shifted\.bvh: line {short + 1}: frame 5 has \d+ values, expected \d+"
    ):
        read_bvh(path)


@pytest.mark.parametrize("delta", [-3, 2])
def test_one_bad_line_in_the_middle(tmp_path, motion, delta):
    lines = _good_text(motion).splitlines()
    k = _motion_line_numbers("\n".join(lines))[7]
    toks = lines[k].split()
    lines[k] = " ".join(toks[:delta] if delta < 0 else toks + ["0"] * delta)
    path = tmp_path / "bad.bvh"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(BVHError, match=rf"bad\.bvh: line {k + 1}: frame 7 has {len(toks) + delta} values"):
        read_bvh(path)


def test_implausible_units(tmp_path, motion):
    local, root = motion
    path = tmp_path / "tiny.bvh"
    path.write_text(canonical_bvh_text("cmu_3dsmax", local, root, unit="m", body_scale=0.01))
    with pytest.raises(ClipError, match="cannot detect units"):
        import_file(path)


def test_unreadable_file(tmp_path):
    path = tmp_path / "binary.bvh"
    path.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(ClipError, match=r"binary\.bvh"):
        import_file(path)


def test_extra_declared_frame_is_tolerated_with_warning(tmp_path, motion):
    lines = _good_text(motion).splitlines()
    path = tmp_path / "extra.bvh"
    path.write_text("\n".join([*lines, lines[-1]]))
    with pytest.warns(UserWarning, match="beyond the declared 36"):
        bvh = read_bvh(path)
    assert bvh.num_frames == T
