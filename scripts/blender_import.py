"""Runs inside Blender (``blender -b --factory-startup -P scripts/blender_import.py -- DIR [--render]``).

``DIR`` holds ``motion.bvh`` (centimetres), ``motion.glb`` and ``expected.json`` (what
``scripts/blender_check.py`` wrote: world positions of a few joints at a few frames, metres, z up).
Needs Debian's ``python3-numpy`` besides ``blender`` (its glTF importer imports numpy).
Imports each file with Blender's own importers at their default axes (BVH: forward -Z, up Y; glTF: Y up),
evaluates the armature at those frames and compares each joint's world position. Writes
``DIR/blender_result.json``; exits 1 if any error exceeds the tolerance. With ``--render``, also renders
the GLB's body at the middle frame to ``DIR/blender_glb.png`` (Cycles on the CPU).
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import bpy  # pyright: ignore[reportMissingImports]
from mathutils import Vector  # pyright: ignore[reportMissingImports]

TOLERANCE_MM = 1.0


def _patch_bvh_addon() -> None:
    """Debian's Blender 3.4 runs on Python 3.11, whose ``open`` no longer takes mode ``"rU"``, which the
    bundled BVH importer still passes (fixed upstream in Blender 3.5); give its module an ``open`` that
    drops the ``U``. A no-op on Blenders whose importer is fixed."""
    import builtins

    import io_anim_bvh.import_bvh as import_bvh  # pyright: ignore[reportMissingImports]

    def open_compat(file, mode="r", *args, **kwargs):
        return builtins.open(file, mode.replace("U", ""), *args, **kwargs)

    import_bvh.open = open_compat


def _patch_numpy_for_gltf_addon() -> None:
    """Blender 3.4's glTF importer uses ``np.bool``, which numpy 1.24 (Debian's) removed; restore the alias
    (it was the builtin ``bool``). A no-op where numpy still has it or the importer no longer needs it."""
    import numpy as np

    if "bool" not in np.__dict__:
        np.bool = bool  # pyright: ignore[reportAttributeAccessIssue]


def _reset() -> None:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.context.scene.render.fps = 30
    bpy.context.scene.render.fps_base = 1.0


def _armature():
    arms = [o for o in bpy.context.scene.objects if o.type == "ARMATURE"]
    if len(arms) != 1:
        raise SystemExit(f"expected one armature, found {[o.name for o in arms]}")
    return arms[0]


def _positions(arm, joints: list[str], frame: float) -> dict[str, list[float]]:
    whole = math.floor(frame)
    bpy.context.scene.frame_set(whole, subframe=frame - whole)
    out = {}
    for name in joints:
        pb = arm.pose.bones[name]
        out[name] = list(arm.matrix_world @ Vector(pb.head))
    return out


def _compare(label: str, arm, expected: dict, first_frame: float) -> list[dict]:
    rows = []
    for i, f in enumerate(expected["frames"]):
        got = _positions(arm, expected["joints"], first_frame + f)
        for name in expected["joints"]:
            want = expected["positions"][i][name]
            err = math.dist(got[name], want) * 1000.0
            rows.append({"file": label, "frame": f, "joint": name, "blender_m": got[name], "error_mm": err})
            print(
                f"{label:4s} frame {f:4d} {name:12s} blender {_fmt(got[name])}  expected {_fmt(want)}  {err:.4f} mm"
            )
    return rows


def _fmt(v) -> str:
    return "(" + ", ".join(f"{x:+.4f}" for x in v) + ")"


def _render(path: Path, frame: float) -> None:
    scene = bpy.context.scene
    scene.frame_set(int(frame))
    meshes = [o for o in scene.objects if o.type == "MESH"]
    for m in meshes:
        mat = m.active_material
        if mat is not None and mat.use_nodes:  # show the vertex colours (left blue, right red)
            nodes, links = mat.node_tree.nodes, mat.node_tree.links
            bsdf = next(n for n in nodes if n.type == "BSDF_PRINCIPLED")
            attr = nodes.new("ShaderNodeVertexColor")
            attr.layer_name = "Col" if "Col" in m.data.color_attributes else m.data.color_attributes[0].name
            links.new(attr.outputs["Color"], bsdf.inputs["Base Color"])
    arm = _armature()
    target = arm.matrix_world @ Vector(arm.pose.bones["spine2"].head)
    bpy.ops.mesh.primitive_plane_add(size=6.0, location=(target.x, target.y, 0.0))  # the floor, z = 0
    cam_data = bpy.data.cameras.new("cam")
    cam = bpy.data.objects.new("cam", cam_data)
    scene.collection.objects.link(cam)
    cam.location = target + Vector((2.2, -3.2, 0.6))
    cam.rotation_euler = (target - cam.location).to_track_quat("-Z", "Y").to_euler()
    scene.camera = cam
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", type="SUN"))
    sun.rotation_euler = (0.6, 0.2, 0.8)
    scene.collection.objects.link(sun)
    world = bpy.data.worlds.new("w")
    world.color = (0.6, 0.65, 0.7)
    scene.world = world
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 16
    scene.cycles.use_denoising = False  # Debian builds Blender without OpenImageDenoise
    scene.render.resolution_x = scene.render.resolution_y = 480
    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    print(f"rendered {path}")


def main() -> int:
    argv = sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else []
    folder = Path(argv[0])
    expected = json.loads((folder / "expected.json").read_text())
    rows: list[dict] = []
    _reset()
    _patch_bvh_addon()
    bpy.ops.import_anim.bvh(
        filepath=str(folder / "motion.bvh"), global_scale=0.01, frame_start=1, rotate_mode="NATIVE"
    )
    rows += _compare("bvh", _armature(), expected, first_frame=1)
    _reset()
    _patch_numpy_for_gltf_addon()
    bpy.ops.import_scene.gltf(filepath=str(folder / "motion.glb"))
    arm = _armature()
    action = arm.animation_data.action
    start = float(action.frame_range[0])
    print(
        f"glb: action {action.name!r}, frames {tuple(action.frame_range)}, scene fps {bpy.context.scene.render.fps}"
    )
    rows += _compare("glb", arm, expected, first_frame=start)
    worst = max(r["error_mm"] for r in rows)
    result = {
        "blender": bpy.app.version_string,
        "max_error_mm": worst,
        "tolerance_mm": TOLERANCE_MM,
        "rows": rows,
    }
    (folder / "blender_result.json").write_text(json.dumps(result, indent=1))
    print(f"Blender {bpy.app.version_string}: max error {worst:.4f} mm over {len(rows)} joint positions")
    if "--render" in argv:
        _render(folder / "blender_glb.png", start + expected["frames"][1])
    return 0 if worst <= TOLERANCE_MM else 1


if __name__ == "__main__":
    sys.exit(main())
