"""`egoego export`: BVH, glTF binary, AMASS npz and CSV, each read back by our importers and by readers
no one here wrote (bvhio's forward kinematics, pygltflib, trimesh, the csv module), plus bad input."""

from __future__ import annotations

import csv
import os
import warnings

import numpy as np
import pygltflib
import pytest
import trimesh

from egoego_lib import atomic
from egoego_lib.body import canonical_skeleton, forward_kinematics
from egoego_lib.cli import main
from egoego_lib.conventions import JOINT_NAMES, NUM_JOINTS, R_WORLD_REST
from egoego_lib.export import (
    FORMATS,
    ExportError,
    ExportOptions,
    export_clip,
    export_command,
    export_file,
    export_name,
    load_motion,
    read_glb_joints,
    round_trip,
)
from egoego_lib.export.common import depth_first_order, fk_joints, local_rotations_file
from egoego_lib.geometry.rotations import matrix_to_axis_angle, matrix_to_quat, quat_to_matrix
from egoego_lib.motion import MotionClip
from egoego_lib.paths import DATA_TINY
from egoego_lib.pipeline.infer import save_body_samples
from egoego_lib.pipeline.stage2 import BodySamples
from tests.factories import random_local_rotations

with warnings.catch_warnings():  # bvhio 1.5.4 imports PyGLM as `glm`, which PyGLM says will be deprecated
    warnings.simplefilter("ignore", PendingDeprecationWarning)
    import bvhio

T = 45
A = R_WORLD_REST


def synthetic_clip(T: int = T, seed: int = 0, origin=(2.0, -1.5, 0.3), name: str = "synthetic") -> MotionClip:
    """An upright, walking, FK-consistent clip away from the origin and off the floor (so the importer's
    centring and floor shift are not no-ops)."""
    local = random_local_rotations(T, seed=seed, scale=0.35)
    local[:, 0] = A @ local[:, 0]
    root = np.stack([np.linspace(0, 1.5, T), 0.2 * np.sin(np.arange(T) / 7), np.full(T, 0.9)], -1)
    joints, rot = forward_kinematics(local, root + np.asarray(origin))
    return MotionClip(joints=joints, rotations=rot, name=name, source="test", licence="CC0")


@pytest.fixture(scope="module")
def walk() -> MotionClip:
    """A real capture: data_tiny's DeepMimic walk (10 s, 304 frames)."""
    return MotionClip.load(DATA_TINY / "clips" / "humanoid3d_walk.npz")


# --- round trips through our own importers -------------------------------------------------------------
@pytest.mark.parametrize(("unit", "order"), [("cm", "ZYX"), ("m", "ZYX"), ("cm", "ZXY"), ("m", "XYZ")])
def test_bvh_round_trips_through_our_importer(tmp_path, unit, order):
    clip = synthetic_clip()
    path = export_clip(clip, "bvh", tmp_path / "c.bvh", ExportOptions(unit=unit, euler_order=order)).path
    rt = round_trip(clip, path, "bvh")
    assert rt.joint_error_mm < 0.01 and rt.rotation_error_deg is not None and rt.rotation_error_deg < 1e-3
    # the importer's documented normalization moved it: frame-0 pelvis x, y to the origin, the floor to 0
    assert rt.normalization_m[:2] == pytest.approx((-clip.joints[0, 0, 0], -clip.joints[0, 0, 1]), abs=1e-6)
    assert rt.normalization_m[2] < -0.1  # the clip floats about 0.3 m up


@pytest.mark.parametrize("fmt", FORMATS)
def test_real_clip_round_trips_in_every_format(tmp_path, walk, fmt):
    rt = round_trip(walk, export_clip(walk, fmt, tmp_path / export_name("walk", fmt)).path, fmt)
    assert rt.frames == walk.num_frames and rt.joint_error_mm < 0.01, rt


def test_amass_layout_and_round_trip(tmp_path):
    clip = synthetic_clip()
    path = export_clip(clip, "amass", tmp_path / "c_poses.npz").path
    with np.load(path, allow_pickle=False) as d:
        assert d["poses"].shape == (T, 156) and not d["poses"][:, 66:].any()
        assert d["trans"].shape == (T, 3) and d["betas"].shape == (16,) and not d["betas"].any()
        assert float(d["mocap_framerate"]) == 30.0 and str(d["gender"]) == "neutral"
        # rest-pose and root-offset conventions: SMPL local axis-angle, root orient carries model -> world,
        # pelvis = trans + the unrotated rest pelvis
        local = clip.local_rotations()
        np.testing.assert_allclose(d["poses"][:, :66], matrix_to_axis_angle(local).reshape(T, 66), atol=1e-6)
        np.testing.assert_allclose(
            d["trans"] + canonical_skeleton().rest_joints[0], clip.joints[:, 0], atol=1e-6
        )
    rt = round_trip(clip, path, "amass")
    assert rt.joint_error_mm < 0.01 and rt.rotation_error_deg is not None and rt.rotation_error_deg < 1e-3


def test_standing_rest_pose_is_smpl_root_orient_and_zero_body_pose(tmp_path):
    joints, rot = canonical_skeleton().rest_pose_world()
    clip = MotionClip(joints=joints[None], rotations=rot[None])
    with np.load(export_clip(clip, "amass", tmp_path / "rest_poses.npz").path) as d:
        np.testing.assert_allclose(d["poses"][0, :3], [np.pi / 2, 0, 0], atol=1e-6)  # 90 deg about x
        assert np.abs(d["poses"][0, 3:]).max() < 1e-6
    np.testing.assert_allclose(
        local_rotations_file(clip)[0], np.broadcast_to(np.eye(3), (22, 3, 3)), atol=1e-6
    )


# --- BVH by an independent parser: bvhio's forward kinematics ----------------------------------------------
@pytest.mark.parametrize(("unit", "order"), [("cm", "ZYX"), ("m", "ZXY")])
def test_bvh_read_by_bvhio(tmp_path, unit, order):
    clip = synthetic_clip(seed=4)
    path = export_clip(clip, "bvh", tmp_path / "c.bvh", ExportOptions(unit=unit, euler_order=order)).path
    container = bvhio.readAsBvh(str(path))
    assert container.FrameCount == T and container.FrameTime == pytest.approx(1 / 30, abs=1e-9)
    root = bvhio.readAsHierarchy(str(path))
    layout = root.layout()
    assert [j.Name for j, _, _ in layout] == [JOINT_NAMES[j] for j in depth_first_order()]
    scale = {"cm": 0.01, "m": 1.0}[unit]
    want = fk_joints(clip)
    for t in range(T):
        root.loadPose(t)
        world = {j.Name: np.array(j.PositionWorld, dtype=np.float64) for j, _, _ in layout}
        got = np.array([world[n] for n in JOINT_NAMES]) * scale @ A.T  # file (Y up) -> our z-up world
        np.testing.assert_allclose(got, want[t], atol=1e-5)


# --- glTF by pygltflib (and trimesh) -----------------------------------------------------------------------
def _accessor(gltf: pygltflib.GLTF2, index: int) -> np.ndarray:
    acc = gltf.accessors[index]
    view = gltf.bufferViews[acc.bufferView]
    width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}[acc.type]
    dtype = {5126: "<f4", 5121: "u1", 5123: "<u2", 5125: "<u4"}[acc.componentType]
    blob = gltf.binary_blob()
    start = (view.byteOffset or 0) + (acc.byteOffset or 0)
    return np.frombuffer(blob, dtype=dtype, count=acc.count * width, offset=start).reshape(acc.count, width)


def test_glb_read_by_pygltflib(tmp_path):
    clip = synthetic_clip(seed=5)
    path = export_clip(clip, "glb", tmp_path / "c.glb").path
    gltf = pygltflib.GLTF2().load(str(path))
    assert gltf.asset.version == "2.0"
    assert [n.name for n in gltf.nodes] == [*JOINT_NAMES, "body"]  # 22 joints + the skinned mesh node
    (anim,) = gltf.animations
    assert len(anim.channels) == NUM_JOINTS + 1  # a rotation per joint + the pelvis translation
    times = _accessor(gltf, anim.samplers[0].input)[:, 0]
    assert len(times) == T and times[-1] == pytest.approx((T - 1) / 30, abs=1e-6)
    tracks = {}
    for ch in anim.channels:
        s = anim.samplers[ch.sampler]
        assert s.interpolation == "LINEAR" and s.input == anim.samplers[0].input
        tracks[(ch.target.node, ch.target.path)] = _accessor(gltf, s.output).astype(np.float64)
    # keyframe values: pelvis translation = world pelvis in Y-up axes; rotations = local quaternions
    np.testing.assert_allclose(tracks[(0, "translation")] @ A.T, clip.joints[:, 0], atol=1e-6)
    elbow = JOINT_NAMES.index("left_elbow")
    q = tracks[(elbow, "rotation")]
    R_local = quat_to_matrix(np.concatenate([q[:, 3:], q[:, :3]], 1))
    want_local = clip.rotations[:, 16].swapaxes(-1, -2).astype(np.float64) @ clip.rotations[:, elbow]
    np.testing.assert_allclose(R_local, want_local, atol=1e-5)
    # FK over the nodes as pygltflib reads them reproduces the joints
    world_R, world_p = {}, {}
    parent = {c: i for i, n in enumerate(gltf.nodes) for c in (n.children or [])}
    for j in range(NUM_JOINTS):
        q = tracks[(j, "rotation")]
        R = quat_to_matrix(np.concatenate([q[:, 3:], q[:, :3]], 1))
        t = tracks.get((j, "translation"), np.broadcast_to(gltf.nodes[j].translation, (T, 3)))
        if j in parent:
            p = parent[j]
            world_R[j], world_p[j] = world_R[p] @ R, world_p[p] + np.einsum("tij,tj->ti", world_R[p], t)
        else:
            world_R[j], world_p[j] = R, t
    got = np.stack([world_p[j] for j in range(NUM_JOINTS)], 1) @ A.T
    np.testing.assert_allclose(got, fk_joints(clip), atol=1e-5)
    # the skin: every joint, rest-pose inverse binds, rigid weights
    (skin,) = gltf.skins
    assert skin.joints == list(range(NUM_JOINTS))
    ibm = _accessor(gltf, skin.inverseBindMatrices).reshape(NUM_JOINTS, 4, 4).swapaxes(-1, -2)
    np.testing.assert_allclose(ibm[:, :3, 3], -canonical_skeleton().rest_joints, atol=1e-6)
    prim = gltf.meshes[0].primitives[0]
    assert _accessor(gltf, prim.attributes.JOINTS_0).max() < NUM_JOINTS
    np.testing.assert_allclose(_accessor(gltf, prim.attributes.WEIGHTS_0).sum(1), 1.0)
    # and our own reader agrees (it is what notebook 00 reports)
    np.testing.assert_allclose(read_glb_joints(path), fk_joints(clip), atol=1e-5)


def test_glb_skeleton_only_and_trimesh_reads_the_body(tmp_path, walk):
    bare = export_clip(walk, "glb", tmp_path / "bare.glb", ExportOptions(mesh="none")).path
    gltf = pygltflib.GLTF2().load(str(bare))
    assert len(gltf.nodes) == NUM_JOINTS and not gltf.skins and not gltf.meshes
    body = export_clip(walk, "glb", tmp_path / "body.glb").path
    scene = trimesh.load(str(body))
    (mesh,) = scene.geometry.values()
    rest = canonical_skeleton().rest_joints
    assert mesh.bounds[1, 1] - mesh.bounds[0, 1] == pytest.approx(
        rest[15, 1] + 0.225 - (rest[10, 1] - 0.04), abs=0.02
    )  # rest body from the toe capsule's bottom to the top of the head capsule, Y up


# --- CSV by the csv module ---------------------------------------------------------------------------------
def test_csv_read_by_the_csv_module(tmp_path):
    clip = synthetic_clip()
    path = export_clip(clip, "csv", tmp_path / "c.csv").path
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == T and list(rows[0])[:5] == ["frame", "time_s", "pelvis_x", "pelvis_y", "pelvis_z"]
    assert float(rows[-1]["time_s"]) == pytest.approx((T - 1) / 30, abs=1e-6)
    head = np.array([[float(r[f"head_{a}"]) for a in "xyz"] for r in rows])
    np.testing.assert_allclose(head, clip.joints[:, 15], atol=1e-6)


# --- inputs: body.npz, several samples --------------------------------------------------------------------
def test_body_npz_every_sample_or_one(tmp_path):
    clips = [synthetic_clip(seed=s) for s in (1, 2)]
    body = BodySamples(
        np.stack([c.joints for c in clips]).astype(np.float64),
        np.stack([c.rotations for c in clips]).astype(np.float64),
        "ddim",
    )
    src = save_body_samples(tmp_path / "run" / "body.npz", body, seed=0, run="r")
    assert [c.name for c in load_motion(src)] == ["run sample 0", "run sample 1"]
    results = export_file(src, "amass", tmp_path / "walk_poses.npz")
    assert [r.path.name for r in results] == ["walk_sample0_poses.npz", "walk_sample1_poses.npz"]
    for clip, r in zip(clips, results, strict=True):
        assert round_trip(clip, r.path, "amass").joint_error_mm < 0.01
    (one,) = export_file(src, "bvh", tmp_path / "one.bvh", sample=1)
    assert one.path.name == "one.bvh" and round_trip(clips[1], one.path, "bvh").joint_error_mm < 0.01
    with pytest.raises(ExportError, match="holds 2 sample"):
        export_file(src, "bvh", tmp_path / "x.bvh", sample=2)


def test_fk_inconsistent_clip_warns(tmp_path):
    clip = synthetic_clip()
    moved = MotionClip(
        joints=clip.joints + np.array([0, 0, 0.01]) * (np.arange(22) > 0)[:, None], rotations=clip.rotations
    )
    with pytest.warns(UserWarning, match="differ from FK"):
        r = export_clip(moved, "bvh", tmp_path / "m.bvh")
    assert r.fk_residual_mm == pytest.approx(10.0, abs=0.01)


# --- bad input: a clear error and no file -----------------------------------------------------------------
def _save_raw(path, joints, rotations):
    """A native-clip npz written without MotionClip's checks (as a buggy tool might)."""
    np.savez(
        path,
        joints=joints,
        rotations=rotations,
        fps=np.float64(30),
        name=np.str_("bad"),
        source=np.str_(""),
        licence=np.str_(""),
        virtual=np.zeros(22, bool),
    )
    return path


def _sheared(clip: MotionClip) -> np.ndarray:
    rot = clip.rotations.copy()
    shear = np.array([[1.0, 0.3, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])  # det 1, not a rotation
    rot[7, 4] = rot[7, 4] @ shear
    return rot


@pytest.mark.parametrize("fmt", FORMATS)
@pytest.mark.parametrize("problem", ["nan", "shear", "empty"])
def test_bad_clip_is_an_error_and_writes_nothing(tmp_path, capsys, fmt, problem):
    clip = synthetic_clip()
    joints, rot = clip.joints.copy(), clip.rotations.copy()
    if problem == "nan":
        joints[3, 5, 1] = np.nan
    elif problem == "shear":
        rot = _sheared(clip)
    else:
        joints, rot = joints[:0], rot[:0]
    src = _save_raw(tmp_path / "bad.npz", joints, rot)
    out = tmp_path / "out" / export_name("bad_out", fmt)
    assert export_command(src, fmt, out) == 2  # pyright: ignore[reportArgumentType]
    err = capsys.readouterr().err
    expected = {
        "nan": "NaN",
        "shear": "rotations\\[7, 4\\] \\(left_knee, frame 7\\) is not a rotation",
        "empty": "zero-length",
    }
    assert err.startswith("error: ") and str(src) in err
    import re

    assert re.search(expected[problem], err), err
    assert not out.parent.exists() or not any(out.parent.iterdir())


def test_sheared_matrix_in_memory_is_refused(tmp_path):
    clip = synthetic_clip()
    bad = MotionClip(joints=clip.joints, rotations=_sheared(clip))  # det 1 passes the clip's own check
    with pytest.raises(ExportError, match="orthonormalize"):
        export_clip(bad, "glb", tmp_path / "bad.glb")
    assert not list(tmp_path.iterdir())


def test_unknown_format_and_wrong_suffix(tmp_path, capsys):
    src = DATA_TINY / "clips" / "humanoid3d_walk.npz"
    with pytest.raises(ExportError, match="unknown export format 'fbx'; choose one of bvh, glb, amass, csv"):
        export_clip(MotionClip.load(src), "fbx", tmp_path / "x.fbx")
    with pytest.raises(SystemExit) as e:
        main(["export", str(src), "--to", "fbx", "--out", str(tmp_path / "x.fbx")])
    assert e.value.code == 2
    assert export_command(src, "glb", tmp_path / "x.bvh") == 2
    assert "a glb file must end in .glb" in capsys.readouterr().err
    not_npz = tmp_path / "notes.txt"
    not_npz.write_text("hello")
    assert export_command(not_npz, "csv", tmp_path / "x.csv") == 2
    assert "not an .npz file" in capsys.readouterr().err
    assert not [p for p in tmp_path.iterdir() if p.name != "notes.txt"]


@pytest.mark.parametrize("fmt", FORMATS)
def test_existing_output_is_never_half_overwritten(tmp_path, monkeypatch, fmt):
    """A crash before the final rename (here: os.replace failing) leaves the old file whole and no temp."""
    out = tmp_path / export_name("old", fmt)
    out.write_bytes(b"previous version")

    def crash(src, dst):
        raise OSError("simulated crash before the rename")

    monkeypatch.setattr(atomic.os, "replace", crash)
    assert export_command(DATA_TINY / "clips" / "humanoid3d_walk.npz", fmt, out) == 2  # pyright: ignore[reportArgumentType]
    monkeypatch.undo()
    assert out.read_bytes() == b"previous version"
    assert sorted(os.listdir(tmp_path)) == [out.name]


def test_cli_export_writes_the_file(tmp_path, capsys):
    out = tmp_path / "walk.glb"
    with pytest.raises(SystemExit) as e:
        main(["export", str(DATA_TINY / "clips" / "humanoid3d_walk.npz"), "--to", "glb", "--out", str(out)])
    assert e.value.code == 0 and out.is_file()
    assert "304 frames at 30 fps" in capsys.readouterr().out


def test_quaternion_tracks_are_sign_continuous(tmp_path, walk):
    from egoego_lib.export.gltf import local_quaternions_xyzw

    q = local_quaternions_xyzw(walk)
    assert (np.sum(q[1:] * q[:-1], axis=-1) >= 0).all()
    wxyz = matrix_to_quat(local_rotations_file(walk))
    same = np.abs(np.sum(np.concatenate([q[..., 3:], q[..., :3]], -1) * wxyz, -1))
    np.testing.assert_allclose(same, 1.0, atol=1e-6)  # each key is still the same rotation (up to sign)
