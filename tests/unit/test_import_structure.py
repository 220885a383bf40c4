"""Skeletons recognised by structure and fuzzy names (any rig, any zero pose, Z-up files), user joint maps,
CMU ASF/AMC, and the errors for skeletons that cannot be mapped."""

from __future__ import annotations

import numpy as np
import pytest

from egoego_lib.conventions import JOINT_INDEX, JOINT_NAMES, PARENTS
from egoego_lib.geometry.rotations import relative_angle
from egoego_lib.motion.asf import ASFError, read_asf_amc
from egoego_lib.motion.bvh import read_bvh
from egoego_lib.motion.bvh_dialects import (
    DIALECTS,
    bvh_source_track,
    detect_dialect,
    find_joint_map,
    source_track,
)
from egoego_lib.motion.importer import ImportOptions, import_file
from egoego_lib.motion.retarget import retarget
from egoego_lib.motion.skeleton_map import SkeletonError, classify, guess_map
from tests.factories import (
    CC_EXTRAS,
    CC_NAMES,
    CMU_ASF_EXTRAS,
    CMU_ASF_NAMES,
    asf_amc_texts,
    canonical_bvh_text,
    canonical_world_motion,
    random_local_rotations,
    rig_bvh_text,
)

T = 40


@pytest.fixture
def motion():
    local = random_local_rotations(T, seed=5)
    root = np.stack([np.linspace(0, 1.0, T), np.full(T, 0.93), 0.1 * np.sin(np.arange(T) / 6)], -1)
    return local, root


@pytest.mark.parametrize(
    ("name", "want"),
    [
        ("LeftUpLeg", ("left", "upleg")),
        ("RightLeg", ("right", "leg")),
        ("LeftHip", ("left", "upleg")),
        ("LHipJoint", ("left", "other")),
        ("Hips", (None, "hips")),
        ("hip", (None, "hips")),
        ("rButtock", ("right", "other")),
        ("lThigh", ("left", "upleg")),
        ("rShin", ("right", "leg")),
        ("rShldr", ("right", "upperarm")),
        ("LeftShoulder", ("left", "shoulder")),
        ("LeftForeArm", ("left", "forearm")),
        ("LeftToeBase", ("left", "toe")),
        ("leftEye", ("left", "face")),
        ("LeftFingerBase", ("left", "finger")),
        ("lfemur", ("left", "upleg")),
        ("rtibia", ("right", "leg")),
        ("lhumerus", ("left", "upperarm")),
        ("rradius", ("right", "forearm")),
        ("lwrist", ("left", "hand")),
        ("lclavicle", ("left", "collar")),
        ("lowerback", (None, "spine")),
        ("upperback", (None, "chest")),
        ("thorax", (None, "chest")),
        ("lowerneck", (None, "neck")),
        ("Chest2", (None, "chest")),
        ("Ab", (None, "spine")),
        ("CC_Base_L_Thigh", ("left", "upleg")),
        ("CC_Base_R_Calf", ("right", "leg")),
        ("CC_Base_L_ToeBaseShareBone", ("left", "share")),
        ("CC_Base_L_PinkyToe1", ("left", "finger")),
        ("CC_Base_NeckTwist01", (None, "twist")),
        ("CC_Base_L_UpperarmTwist01", ("left", "twist")),
        ("CC_Base_JawRoot", (None, "face")),
        ("CC_Base_R_Breast", ("right", "other")),
        ("CC_Base_Waist", (None, "spine")),
        ("mixamorig:LeftUpLeg", ("left", "upleg")),
        ("thigh.L", ("left", "upleg")),
        ("Calf_R", ("right", "leg")),
        ("HeadTop_End", (None, "other")),
    ],
)
def test_joint_names_are_read_fuzzily(name, want):
    assert classify(name) == want


@pytest.mark.parametrize("dialect", sorted(DIALECTS))
def test_structure_guess_agrees_with_every_preset(tmp_path, motion, dialect):
    """The four tested presets are what recognition by structure finds too (spine2 may be interpolated)."""
    local, root = motion
    table = DIALECTS[dialect]
    names = {k: v for k, v in table.items() if "|" not in v and "End Site" not in v}
    if len(names) < len(table):  # presets with virtual joints: write the canonical body with their names
        names = {**{k: f"{k}_j" for k in table}, **names}
    path = tmp_path / "clip.bvh"
    path.write_text(rig_bvh_text(names, local, root))
    art = read_bvh(path).articulated()
    guessed = guess_map(art).describe(art)
    for smpl, src in names.items():
        if smpl in ("spine1", "spine2", "neck") and src.endswith("_j"):
            continue
        assert guessed[smpl] == f"joint {src!r}", (smpl, guessed[smpl])


@pytest.mark.parametrize("order", ["ZYX", "XYZ", "YZX"])
@pytest.mark.parametrize("z_up", [False, True])
def test_reallusion_cc_rig_stick_zero_pose_imports_exactly(tmp_path, motion, order, z_up):
    """CC rig: 100 bones with twist/share/finger/face/breast bones, every single-child bone along +y at zero
    rotation (legs point up), the hip height in the root OFFSET; any rotation order; Y- or Z-up."""
    local, root = motion
    path = tmp_path / "cc.bvh"
    path.write_text(
        rig_bvh_text(
            CC_NAMES, local, root, extras=CC_EXTRAS, stick=True, order=order, root_offset=True, z_up=z_up
        )
    )
    track, facts = bvh_source_track(read_bvh(path))
    assert facts["dialect"] == "structure" and facts["unit"] == "cm"
    assert facts["up_axis"] == ("+z" if z_up else "+y")
    assert set(facts["fitted_to_motion"]) == {"left_hip", "right_hip", "left_knee", "right_knee"}
    joints, rot, scale = retarget(track)
    want_j, want_r = canonical_world_motion(local, root)
    assert scale == pytest.approx(1.0, abs=1e-6)
    np.testing.assert_allclose(joints, want_j, atol=1e-4)
    err = np.degrees(relative_angle(rot, want_r)).max(0)
    fitted = [JOINT_INDEX[n] for n in facts["fitted_to_motion"]]
    others = [j for j in range(22) if j not in fitted]
    assert err[others].max() < 0.2, dict(zip(JOINT_NAMES, err.round(3), strict=True))
    assert err[fitted].max() < 10.0  # the twist of a flipped bone comes from the motion's average


def test_extra_root_bone_above_the_pelvis(tmp_path, motion):
    local, root = motion
    path = tmp_path / "cc_root.bvh"
    path.write_text(
        rig_bvh_text(CC_NAMES, local, root, extras=CC_EXTRAS, stick=True, root_name="RL_BoneRoot")
    )
    joints, _, _ = retarget(bvh_source_track(read_bvh(path))[0])
    np.testing.assert_allclose(joints, canonical_world_motion(local, root)[0], atol=1e-4)


def test_cmu_asf_joint_names_in_a_bvh(tmp_path, motion):
    local, root = motion
    path = tmp_path / "asfnames.bvh"
    path.write_text(rig_bvh_text(CMU_ASF_NAMES, local, root, extras=CMU_ASF_EXTRAS, unit="cmu"))
    track, facts = bvh_source_track(read_bvh(path))
    assert facts["dialect"] == "structure" and facts["unit"] == "cmu"
    assert (
        facts["joint_map"]["neck"] == "joint 'lowerneck'"
        and facts["joint_map"]["left_wrist"] == "joint 'lwrist'"
    )
    joints, rot, _ = retarget(track)
    want_j, want_r = canonical_world_motion(local, root)
    np.testing.assert_allclose(joints, want_j, atol=1e-4)
    np.testing.assert_allclose(rot, want_r, atol=1e-4)


def test_renamed_knee_is_found_by_its_place_in_the_chain(tmp_path, motion):
    local, root = motion
    path = tmp_path / "alien.bvh"
    path.write_text(canonical_bvh_text("cmu_3dsmax", local, root).replace("LeftKnee", "LeftTentacle"))
    art = read_bvh(path).articulated()
    assert detect_dialect(art) is None
    assert guess_map(art).describe(art)["left_knee"] == "joint 'LeftTentacle'"


# --- joint maps and skeletons that cannot be mapped --------------------------------------------------
def _numbered(local, root) -> str:
    return rig_bvh_text({n: f"J{i:02d}" for i, n in enumerate(JOINT_NAMES)}, local, root)


def test_unknown_skeleton_error_prints_the_joint_map_it_needs(tmp_path, motion):
    path = tmp_path / "numbered.bvh"
    path.write_text(_numbered(*motion))
    with pytest.raises(SkeletonError, match=r"numbered\.bvh: no head found") as err:
        import_file(path)
    msg = str(err.value)
    assert "--joint-map" in msg and "J00: ?" in msg and "J15: ?" in msg


def test_joint_map_file_imports_an_unknown_skeleton(tmp_path, motion):
    local, root = motion
    path = tmp_path / "numbered.bvh"
    path.write_text(_numbered(local, root))
    jm = tmp_path / "map.yaml"
    jm.write_text(
        "".join(f"J{i:02d}: {n}\n" for i, n in enumerate(JOINT_NAMES) if n not in ("spine2", "neck"))
    )
    art = read_bvh(path).articulated()
    jmap = find_joint_map(art, jm)
    assert jmap.method == f"joint-map:{jm}"
    # the joints the map leaves out are found on their chains
    assert jmap.joints["spine2"].how == "joint 'J06'" and jmap.joints["neck"].how == "joint 'J12'"
    clip, facts = import_file(path, ImportOptions(joint_map=jm))
    assert facts["dialect"].startswith("joint-map:") and clip.num_frames >= T - 1


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("J00: pelvis\nJ99: head\n", r"joints \['J99'\] are not in"),
        ("J00: pelvis\nJ01: hips\n", r"'J01' maps to 'hips', not an SMPL joint"),
        ("J00: pelvis\nJ01: pelvis\n", r"'pelvis' is given twice"),
        ("J00: pelvis\nJ15: head\n", r"must name \["),
        ("- J00\n", r"a YAML mapping"),
        ("J00: [pelvis\n", r"not valid YAML"),
    ],
)
def test_bad_joint_maps(tmp_path, motion, text, message):
    path = tmp_path / "numbered.bvh"
    path.write_text(_numbered(*motion))
    jm = tmp_path / "map.yaml"
    jm.write_text(text)
    with pytest.raises(SkeletonError, match=message):
        import_file(path, ImportOptions(joint_map=jm))


def test_skeleton_with_two_heads(tmp_path, motion):
    path = tmp_path / "two_heads.bvh"
    extras = (("CC_Base_Hip", "Head2", (0.3, 0.3, 0.0)),)
    path.write_text(rig_bvh_text(CC_NAMES, *motion, extras=extras).replace("Head2", "SecondHead"))
    with pytest.raises(SkeletonError, match=r"more than one head \('SecondHead', 'CC_Base_Head'\)"):
        import_file(path)


def test_skeleton_without_legs(tmp_path, motion):
    names = dict(DIALECTS["cmu_motionbuilder"])
    for side in ("Left", "Right"):  # the legs renamed to nothing a leg is called
        for part in ("UpLeg", "Leg", "Foot", "ToeBase"):
            names = {k: (f"{side}Stump{part[:2]}" if v == f"{side}{part}" else v) for k, v in names.items()}
    path = tmp_path / "nolegs.bvh"
    path.write_text(rig_bvh_text(names, *motion))
    with pytest.raises(SkeletonError, match=r"no left foot"):
        import_file(path)


def test_mirrored_file_is_refused(tmp_path, motion):
    table = {
        k: v.replace("Left", "TMP").replace("Right", "Left").replace("TMP", "Right")
        for k, v in DIALECTS["cmu_3dsmax"].items()
    }
    path = tmp_path / "mirrored.bvh"
    path.write_text(rig_bvh_text(table, *motion))
    art = read_bvh(path).articulated()
    with pytest.raises(SkeletonError, match="left and right are swapped"):
        source_track(art, guess_map(art))


# --- ASF/AMC -----------------------------------------------------------------------------------
def test_asf_amc_imports_on_the_canonical_body(tmp_path, motion):
    local, root = motion
    local = local.copy()
    local[:, [JOINT_INDEX["left_collar"], JOINT_INDEX["right_collar"]]] = np.eye(3)  # CMU has no collar joint
    asf, amc = asf_amc_texts(local, root)
    (tmp_path / "07.asf").write_text(asf)
    (tmp_path / "07_01.amc").write_text(amc)
    art = read_asf_amc(tmp_path / "07_01.amc")
    assert art.unit_m == pytest.approx(0.056444, rel=1e-4) and art.num_frames == T
    clip, facts = import_file(tmp_path / "07_01.amc", ImportOptions(amc_fps=30.0, center_xy=False))
    assert facts["format"] == "asf" and facts["unit"] == "declared" and facts["dialect"] == "structure"
    want_j, _ = canonical_world_motion(local, root)
    got = clip.joints - clip.joints[:, :1]
    want = want_j - want_j[:, :1]
    lower = [
        JOINT_INDEX[n]
        for n in JOINT_NAMES
        if any(k in n for k in ("hip", "knee", "ankle", "foot", "spine1", "spine2"))
    ]
    np.testing.assert_allclose(got[:, lower], want[:, lower], atol=1e-4)  # exact below the chest
    assert np.linalg.norm(got - want, axis=-1).mean() < 0.03  # collars are virtual: the chest leans a little


@pytest.mark.parametrize(
    ("mutate", "target", "message"),
    [
        (lambda s: s.replace(":bonedata", ":bonedatx"), "asf", "no :bonedata"),
        (
            lambda s: s.replace("    root lhipjoint", "    root lhipjoint ghost"),
            "asf",
            "does not define: \\['ghost'\\]",
        ),
        (lambda s: s.replace("dof rx ry rz", "dof rx ry tz", 1), "asf", "unsupported dof"),
        (lambda s: s.replace("\nlfemur ", "\nlfemurx ", 1), "amc", "bone 'lfemurx' is not in the skeleton"),
        (lambda s: s.replace("\n2\n", "\n3\n", 1), "amc", "frame 3 follows frame 1"),
        (lambda s: s.split("\n4\n")[0].rsplit("\n", 1)[0] + "\n", "amc", "has no values for bone"),
    ],
)
def test_bad_asf_amc(tmp_path, motion, mutate, target, message):
    asf, amc = asf_amc_texts(*motion)
    if target == "asf":
        asf = mutate(asf)
    else:
        amc = mutate(amc)
    (tmp_path / "07.asf").write_text(asf)
    (tmp_path / "07_01.amc").write_text(amc)
    with pytest.raises(ASFError, match=message):
        read_asf_amc(tmp_path / "07_01.amc")


def test_amc_without_skeleton(tmp_path, motion):
    _, amc = asf_amc_texts(*motion)
    (tmp_path / "09_01.amc").write_text(amc)
    with pytest.raises(ASFError, match=r"09_01\.amc: no skeleton file: expected 09\.asf"):
        import_file(tmp_path / "09_01.amc")


def test_parents_cover_smpl():
    assert len(PARENTS) == 22
