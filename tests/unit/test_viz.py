"""egoego_lib.viz: skeleton videos (gif/mp4), the trajectory plot, and the serverless meshcat HTML export."""

from __future__ import annotations

import base64
import json
import re
import socket
import subprocess

import imageio_ffmpeg
import numpy as np
import pytest
import umsgpack
import zmq
from hypothesis import given, settings
from hypothesis import strategies as st
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from PIL import Image

from egoego_lib.body import canonical_skeleton
from egoego_lib.conventions import HEAD, NUM_JOINTS, PARENTS
from egoego_lib.geometry.rotations import quat_to_matrix
from egoego_lib.motion.clip import MotionClip
from egoego_lib.viz import (
    MeshcatRecorder,
    animate_clips,
    meshcat_html,
    plot_skeleton,
    plot_trajectories,
    skeleton_animation_html,
    skeleton_scene,
)
from egoego_lib.viz.meshcat_html import bone_poses, pack_command, viewer_js

T = 20
NUM_BONES = NUM_JOINTS - 1


def walking_clip(num_frames: int = T, speed: float = 1.0) -> MotionClip:
    """The canonical rest pose carried along +y at ``speed`` m/s."""
    joints, rotations = canonical_skeleton().rest_pose_world()
    shift = np.zeros((num_frames, 1, 3))
    shift[:, 0, 1] = speed * np.arange(num_frames) / 30.0
    return MotionClip(
        joints=joints[None] + shift, rotations=np.broadcast_to(rotations, (num_frames, 22, 3, 3)), name="walk"
    )


@pytest.fixture(scope="module")
def clip() -> MotionClip:
    return walking_clip()


@pytest.fixture(scope="module")
def perturbed(clip: MotionClip) -> np.ndarray:
    """A 'prediction': the clip 25 cm to the side (so both stay visible) and a wobble that changes bone lengths."""
    rng = np.random.default_rng(0)
    wobble = 0.03 * np.sin(np.arange(T) / 4.0)[:, None, None] * rng.normal(size=(1, NUM_JOINTS, 3))
    return clip.joints + np.array([0.25, 0.0, 0.0]) + wobble


# --- matplotlib videos ---------------------------------------------------------------------------
def _blue_centroid(frame: np.ndarray) -> np.ndarray:
    """Image centroid of the pixels in the ground-truth colour (#1f77b4)."""
    r, g, b = (frame[..., k].astype(int) for k in range(3))
    rows, cols = np.nonzero((b > 120) & (b > r + 60) & (g < b))
    assert len(rows) > 50, "the ground-truth skeleton is not drawn"
    return np.array([rows.mean(), cols.mean()])


@pytest.mark.parametrize("stride", [1, 3])
def test_gif_has_one_frame_per_drawn_frame_and_shows_motion(tmp_path, clip, perturbed, stride):
    out = animate_clips(
        [clip, perturbed],
        ["ground truth", "prediction"],
        tmp_path / "walk.gif",
        stride=stride,
        trail_joint=None,
    )
    assert out == tmp_path / "walk.gif" and out.stat().st_size > 5_000
    assert [p.name for p in tmp_path.iterdir()] == ["walk.gif"], "no partial file may be left behind"
    with Image.open(out) as gif:
        assert gif.n_frames == len(range(0, T, stride))
        assert gif.size == (320, 320)
        first = np.asarray(gif.convert("RGB"))
        gif.seek(gif.n_frames - 1)
        last = np.asarray(gif.convert("RGB"))
    shift = np.linalg.norm(_blue_centroid(last) - _blue_centroid(first))
    assert shift > 3.0, f"the ground-truth skeleton moved only {shift:.1f} px over {T} frames"


def test_mp4_is_h264_with_every_frame(tmp_path, clip):
    out = animate_clips([clip], None, tmp_path / "walk.mp4", title="walk", view="follow", progress=False)
    data = out.read_bytes()
    assert len(data) > 2_000 and data[4:8] == b"ftyp", "not an MP4 container"
    frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(out))
    assert frames == T and seconds == pytest.approx(T / 30.0, abs=0.05)


def test_animate_rejects_unknown_suffix_and_bad_arrays(tmp_path, clip):
    with pytest.raises(ValueError, match=r"\.avi"):
        animate_clips([clip], None, tmp_path / "walk.avi")
    with pytest.raises(ValueError, match=r"clips\[0\]"):
        animate_clips([np.zeros((T, 21, 3))], None, tmp_path / "walk.gif")
    with pytest.raises(ValueError, match="labels"):
        animate_clips([clip], ["a", "b"], tmp_path / "walk.gif")
    assert not list(tmp_path.iterdir()), "a rejected call must not leave files behind"


def test_plot_skeleton_draws_every_bone_with_equal_aspect(clip):
    fig = Figure()
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(projection="3d")
    artists = plot_skeleton(ax, clip.joints[0], "red")
    segments = np.asarray(artists.bones._segments3d)  # the 3D segments (get_segments() is the 2D projection)
    assert segments.shape == (NUM_BONES, 2, 3)
    children = [j for j, p in enumerate(PARENTS) if p >= 0]
    np.testing.assert_allclose(segments[:, 1], clip.joints[0, children], atol=1e-6)
    np.testing.assert_allclose(np.stack(artists.joints.get_data_3d(), axis=-1), clip.joints[0], atol=1e-6)
    extents = np.array([np.ptp(ax.get_xlim()), np.ptp(ax.get_ylim()), np.ptp(ax.get_zlim())])
    aspect = np.asarray(ax.get_box_aspect())
    np.testing.assert_allclose(aspect / aspect.max(), extents / extents.max(), rtol=1e-6)
    assert ax.get_zlim()[0] <= 0.0, "the floor (z = 0) must be in view"


def test_plot_trajectories_draws_one_line_per_path():
    t = np.linspace(0, 1, 50)[:, None]
    paths = {
        "gt": np.hstack([t, t**2, 1.6 + 0 * t]),
        "est": np.hstack([t, t, 1.6 + 0 * t]),
        "x": np.zeros((5, 3)),
    }
    fig = plot_trajectories(None, paths, title="head")
    (ax,) = fig.axes
    assert len(ax.lines) == 3
    assert [line.get_label() for line in ax.lines] == ["gt", "est", "x"]
    np.testing.assert_allclose(ax.lines[1].get_ydata(), t[:, 0])
    other = Figure()
    own_ax = other.add_subplot()
    assert plot_trajectories(own_ax, {"only": paths["gt"]}) is other
    with pytest.raises(ValueError, match="'bad'"):
        plot_trajectories(None, {"bad": np.zeros((5, 2))})


# --- meshcat HTML ----------------------------------------------------------------------------------
def _replayed_commands(html: str) -> list[dict]:
    match = re.search(
        r'<script type="application/json" id="egoego-meshcat-commands">(.*?)</script>', html, re.S
    )
    assert match, "the page has no recorded commands"
    return [umsgpack.unpackb(base64.b64decode(b)) for b in json.loads(match.group(1))]


@pytest.fixture(scope="module")
def html_page(tmp_path_factory, clip, perturbed):
    out = tmp_path_factory.mktemp("html") / "walk.html"
    camera = clip.head_position + np.array([0.0, -0.1, 0.08])
    path = skeleton_animation_html(
        [clip, perturbed],
        ["ground truth", "prediction"],
        out,
        camera_path=camera,
        extra_lines={"pelvis": clip.joints[:, 0]},
    )
    assert path == out
    return out.read_text(encoding="utf-8")


def test_html_inlines_the_viewer_and_replays_commands(html_page, clip):
    assert viewer_js() in html_page, "main.min.js is not inlined verbatim"
    assert "new MeshCat.Viewer(" in html_page and "handle_command_bytearray" in html_page
    commands = _replayed_commands(html_page)
    objects = [c["path"] for c in commands if c["type"] == "set_object"]
    for name in ("ground_truth", "prediction"):
        assert sum(f"/egoego/{name}/bones/" in p for p in objects) == NUM_BONES
        assert sum(f"/egoego/{name}/joints/" in p for p in objects) == NUM_JOINTS
    assert any(p.endswith("camera_path/line") for p in objects) and any(
        p.endswith("lines/pelvis") for p in objects
    )
    assert any(p.endswith("floor/box") for p in objects) and any(p.endswith("floor/grid") for p in objects)
    for c in commands:
        if c["type"] == "set_object":
            for material in c["object"]["materials"]:
                assert material.get("side") in (0, 1, 2), f"{c['path']}: material side not set"
    (animation,) = [c for c in commands if c["type"] == "set_animation"]
    assert animation is commands[-1], "the animation must be set after the objects it drives"
    clips = {a["path"]: a["clip"] for a in animation["animations"]}
    assert len(clips) == 2 * (NUM_BONES + NUM_JOINTS) + 1  # + the moving camera marker
    head = clips[f"/meshcat/egoego/ground_truth/joints/{HEAD:02d}"]
    (position,) = head["tracks"]
    assert position["name"] == ".position" and len(position["keys"]) == T
    np.testing.assert_allclose([k["value"] for k in position["keys"]], clip.head_position, atol=1e-5)
    tracks = {t["name"] for t in clips["/meshcat/egoego/prediction/bones/15"]["tracks"]}
    assert tracks == {".position", ".quaternion", ".scale"}, "a non-rigid clip needs a scale track"
    tracks = {t["name"] for t in clips["/meshcat/egoego/ground_truth/bones/15"]["tracks"]}
    assert tracks == {".position", ".quaternion"}, "a rigid clip needs no scale track"


def test_html_loads_nothing_from_the_network(html_page):
    loads = (
        r"""(?:src|href|action|poster)\s*=\s*["']?\s*(?:https?:)?//|url\(\s*["']?\s*(?:https?:)?//|@import"""
    )
    assert not re.search(loads, html_page, re.I), "the page references an external resource"
    urls = set(re.findall(r"https?://[^\s\"'<>)]+", html_page))
    # The only URL in the inlined three.js is the XHTML namespace of document.createElementNS: not a load.
    assert urls <= {"http://www.w3.org/1999/xhtml"}, f"unexpected URLs: {urls}"
    ours = html_page.replace(viewer_js(), "")
    assert "http" not in ours and "fetch(" not in ours, "the page's own markup must not fetch anything"


def test_html_size_is_viewer_plus_compact_commands(html_page):
    viewer = len(viewer_js().encode())
    size = len(html_page.encode())
    # 2 clips x 20 frames: the viewer (~0.85 MB) plus a few hundred kB of commands.
    assert viewer < size < viewer + 400_000, f"{size} bytes"


def test_keyframe_stride_thins_the_animation(clip):
    rec = skeleton_scene([clip], None, keyframe_stride=4)
    (animation,) = [c for c in rec.commands() if c["type"] == "set_animation"]
    keys = animation["animations"][0]["clip"]["tracks"][0]["keys"]
    assert [k["time"] for k in keys] == [0, 4, 8, 12, 16, 19], "every 4th frame and the last"


def test_shorter_clips_hold_their_last_frame(clip):
    rec = skeleton_scene([clip, clip.joints[:8]], ["long", "short"])
    (animation,) = [c for c in rec.commands() if c["type"] == "set_animation"]
    lengths = {len(t["keys"]) for a in animation["animations"] for t in a["clip"]["tracks"]}
    assert lengths == {T}, "every track must span the longest clip, or looping drifts the clips apart"
    head = next(a for a in animation["animations"] if a["path"].endswith(f"short/joints/{HEAD:02d}"))
    np.testing.assert_allclose(
        head["clip"]["tracks"][0]["keys"][-1]["value"], clip.joints[7, HEAD], atol=1e-5
    )


def test_no_server_process_or_port(monkeypatch, clip, tmp_path):
    def refuse(*args, **kwargs):
        raise AssertionError("the serverless export tried to start a process or open a port")

    class NoWindow:
        def __init__(self, *args, **kwargs):
            refuse()

    monkeypatch.setattr("meshcat.visualizer.ViewerWindow", NoWindow)
    monkeypatch.setattr("meshcat.visualizer.start_zmq_server_as_subprocess", refuse)
    monkeypatch.setattr(subprocess.Popen, "__init__", refuse)
    monkeypatch.setattr(socket.socket, "bind", refuse)
    monkeypatch.setattr(socket.socket, "connect", refuse)
    monkeypatch.setattr(zmq.Socket, "bind", refuse)
    monkeypatch.setattr(zmq.Socket, "connect", refuse)
    rec = skeleton_scene([clip], None)
    assert rec.vis.window is rec and rec.vis["any/path"].window is rec
    out = rec.export_html(tmp_path / "x.html")
    assert out.stat().st_size > len(viewer_js())
    assert rec.vis.static_html() == rec.to_html(), "static_html() must work without a server"


def test_recorder_keeps_commands_in_order():
    rec = MeshcatRecorder()
    rec.vis["a"].set_transform(np.eye(4))
    rec.vis["a"].set_property("visible", False)
    rec.vis["a"].delete()
    assert [c["type"] for c in rec.commands()] == ["set_transform", "set_property", "delete"]
    assert [c["path"] for c in rec.commands()] == ["/meshcat/a"] * 3
    with pytest.raises(ValueError, match=r"\.png"):
        rec.export_html("shot.png")


def test_commands_pack_to_meshcat_own_bytes(monkeypatch, clip, perturbed):
    """The C packer writes what meshcat's umsgpack writes, for every command of a full scene (geometry
    with typed arrays, transforms, properties, the animation) and in both float precisions."""
    seen = []

    def recording(lowered, single_precision=True):
        packed = pack_command(lowered, single_precision)
        seen.append((lowered, single_precision, packed))
        return packed

    monkeypatch.setattr(meshcat_html, "pack_command", recording)
    camera = np.tile(np.eye(4), (clip.num_frames, 1, 1))
    camera[:, :3, 3] = clip.head_position
    points = np.random.default_rng(0).normal(size=(50, 3))
    skeleton_scene([clip, perturbed], ["a", "b"], camera_poses=camera, points=points)
    MeshcatRecorder(single_precision=False).vis["x"].set_transform(np.eye(4) * 0.1)
    kinds = {lowered["type"] for lowered, _, _ in seen}
    assert {"set_object", "set_transform", "set_animation"} <= kinds, kinds
    assert {single for _, single, _ in seen} == {True, False}
    for lowered, single, packed in seen:
        options = {"force_float_precision": "single"} if single else {}
        assert packed == umsgpack.packb(lowered, **options), lowered["type"]
    mixed = {"f": [0.1, -2.5, 1e30], "i": [0, -1, 2**40, -(2**40)], "s": "x", "n": None, "t": True}
    assert pack_command(mixed, False) == umsgpack.packb(mixed)
    with pytest.raises(TypeError, match="set"):
        pack_command({"x": {1, 2}})


@settings(max_examples=25, deadline=None, database=None)  # no .hypothesis folder in the repo
@given(st.integers(0, 2**32 - 1))
def test_bone_cylinders_span_parent_to_child(seed):
    """A unit y-axis cylinder posed by bone_poses ends exactly at the bone's parent and child joints."""
    rng = np.random.default_rng(seed)
    joints = rng.normal(size=(3, NUM_JOINTS, 3))
    joints[1, 5] = joints[1, 2] - [0.0, 0.4, 0.0]  # a bone along -y: the half-turn case
    mid, quat_xyzw, length = bone_poses(joints)
    R = quat_to_matrix(np.roll(quat_xyzw, 1, axis=-1))
    half = np.einsum("tbij,j->tbi", R, [0.0, 0.5, 0.0]) * length[..., None]
    children = [j for j, p in enumerate(PARENTS) if p >= 0]
    parents = [p for p in PARENTS if p >= 0]
    np.testing.assert_allclose(mid + half, joints[:, children], atol=1e-9)
    np.testing.assert_allclose(mid - half, joints[:, parents], atol=1e-9)
