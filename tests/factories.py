"""Synthetic inputs for tests: BVH text in a given dialect, DeepMimic frames, AMASS-schema npz files.

They are built from the canonical skeleton so that the expected result of an import is known exactly.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from egoego_lib.body import canonical_skeleton, forward_kinematics
from egoego_lib.conventions import JOINT_NAMES, NUM_JOINTS, PARENTS, R_WORLD_REST
from egoego_lib.geometry.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from egoego_lib.motion.bvh_dialects import DIALECTS, UNITS_M


def random_local_rotations(T: int, seed: int = 0, scale: float = 0.3) -> np.ndarray:
    """(T, 22, 3, 3) smooth random local rotations (sinusoids in axis-angle)."""
    rng = np.random.default_rng(seed)
    amp = rng.normal(scale=scale, size=(NUM_JOINTS, 3))
    freq = rng.uniform(0.5, 2.0, size=(NUM_JOINTS, 3))
    phase = rng.uniform(0, 2 * np.pi, size=(NUM_JOINTS, 3))
    t = np.arange(T)[:, None, None] / 30.0
    return axis_angle_to_matrix(amp * np.sin(2 * np.pi * freq * t + phase))


def canonical_bvh_text(
    dialect: str,
    local_rot_model: np.ndarray,
    root_model: np.ndarray,
    unit: str = "cm",
    fps: float = 30.0,
    body_scale: float = 1.0,
) -> str:
    """A BVH whose skeleton *is* the canonical one (SMPL parents, canonical offsets), named in ``dialect``.

    ``local_rot_model``: (T, 22, 3, 3) local rotations in the model (y-up) frame; ``root_model``: (T, 3)
    pelvis positions in metres, model frame. Written with ZYX channels in ``unit``; ``body_scale``
    scales every bone (and the root trajectory) to make a bigger or smaller subject.
    """
    table = DIALECTS[dialect]
    if any("|" in v or v.endswith(" End Site") for v in table.values()):
        raise ValueError(f"dialect {dialect} has virtual joints; use a plain one for exact tests")
    skel = canonical_skeleton()
    k = 1.0 / UNITS_M[unit]
    offsets = skel.offsets * k * body_scale
    lines = ["HIERARCHY"]

    def emit(j: int, depth: int) -> None:
        pad = "  " * depth
        kind = "ROOT" if PARENTS[j] < 0 else "JOINT"
        off = np.zeros(3) if PARENTS[j] < 0 else offsets[j]
        lines.append(f"{pad}{kind} {table[JOINT_NAMES[j]]}")
        lines.append(pad + "{")
        lines.append(f"{pad}  OFFSET {off[0]:.6f} {off[1]:.6f} {off[2]:.6f}")
        chans = "6 Xposition Yposition Zposition" if PARENTS[j] < 0 else "3"
        lines.append(f"{pad}  CHANNELS {chans} Zrotation Yrotation Xrotation")
        kids = skel.children[j]
        for c in kids:
            emit(c, depth + 1)
        if not kids:
            lines.extend([f"{pad}  End Site", pad + "  {", f"{pad}    OFFSET 0 5.0 0", pad + "  }"])
        lines.append(pad + "}")

    emit(0, 0)
    T = len(local_rot_model)
    lines += ["MOTION", f"Frames: {T}", f"Frame Time: {1.0 / fps:.7f}"]
    from scipy.spatial.transform import Rotation

    order = _dfs_order()
    for t in range(T):
        vals = list(root_model[t] * k * body_scale)
        for j in order:
            vals += list(Rotation.from_matrix(local_rot_model[t, j]).as_euler("ZYX", degrees=True))
        lines.append(" ".join(f"{v:.6f}" for v in vals))
    return "\n".join(lines) + "\n"


def _dfs_order() -> list[int]:
    skel = canonical_skeleton()
    out: list[int] = []

    def visit(j: int) -> None:
        out.append(j)
        for c in skel.children[j]:
            visit(c)

    visit(0)
    return out


def canonical_world_motion(
    local_rot_model: np.ndarray, root_model: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """What a perfect import of :func:`canonical_bvh_text` must produce (before floor/centering):
    joints and global rotations in the z-up world."""
    # Model-frame FK, then the model -> world axis change applied on the left.
    joints_m, glob_m = forward_kinematics(local_rot_model, root_model)
    return joints_m @ R_WORLD_REST.T, np.einsum("ij,tkjl->tkil", R_WORLD_REST, glob_m)


def write_amass_npz(
    path: Path, T: int = 90, fps: float = 60.0, fps_key: str = "mocap_framerate", seed: int = 0
) -> dict:
    """An npz with the AMASS SMPL-H schema (poses (T,156), trans, framerate, betas, gender)."""
    local = random_local_rotations(T, seed, scale=0.2)
    # Stand the body up in a z-up world: AMASS root_orient includes the y-up -> z-up rotation.
    local[:, 0] = R_WORLD_REST @ local[:, 0]
    poses = np.zeros((T, 156))
    poses[:, :66] = matrix_to_axis_angle(local).reshape(T, 66)
    trans = np.stack([np.linspace(0, 1.0, T), np.zeros(T), np.full(T, 0.9)], -1)
    data = {
        "poses": poses,
        "trans": trans,
        fps_key: np.float64(fps),
        "betas": np.zeros(16),
        "gender": np.str_("neutral"),
    }
    np.savez(path, **data)
    return data


# --- rigs of any structure (structural skeleton recognition) ---------------------------------------
def _rot_y_to(v: np.ndarray) -> np.ndarray:
    """The smallest rotation taking +y to the direction of ``v`` (a 180-degree turn about z if opposite)."""
    u = np.array([0.0, 1.0, 0.0])
    v = v / np.linalg.norm(v)
    if np.dot(u, v) < -0.999:
        return np.diag([-1.0, -1.0, 1.0])
    axis = np.cross(u, v)
    angle = np.arctan2(np.linalg.norm(axis), np.dot(u, v))
    return axis_angle_to_matrix(axis / max(np.linalg.norm(axis), 1e-12) * angle)


def rig_bvh_text(
    names: dict[str, str],
    local_rot_model: np.ndarray,
    root_model: np.ndarray,
    *,
    extras: tuple[tuple[str, str, tuple[float, float, float]], ...] = (),
    stick: bool = False,
    unit: str = "cm",
    fps: float = 30.0,
    order: str = "ZYX",
    root_offset: bool = False,
    z_up: bool = False,
    root_name: str | None = None,
    seed: int = 0,
) -> str:
    """A BVH of the canonical body's motion on a rig of another structure.

    ``names``: SMPL joint -> rig joint name; ``extras``: (parent rig joint, name, offset in metres in the
    parent's frame) bones that are not SMPL joints (twist, finger, face bones; they get random rotations
    and do not move the SMPL joints). ``stick``: the rig's zero pose has every single-child bone along +y
    (the Reallusion CC convention: legs point up, arms up) instead of the T-pose. ``root_offset``: the
    root OFFSET carries the rest pelvis height and the position channels are relative to it (CC).
    ``z_up``: the file is Z-up. ``root_name``: an extra root bone above the pelvis (zero offset).
    ``order``: rotation channel order (intrinsic, e.g. ZYX = Zrotation Yrotation Xrotation)."""
    from scipy.spatial.transform import Rotation

    skel = canonical_skeleton()
    k = 1.0 / UNITS_M[unit]
    T = len(local_rot_model)
    _, G = forward_kinematics(local_rot_model, root_model)  # model-frame global rotations (T, 22, 3, 3)
    C = R_WORLD_REST if z_up else np.eye(3)  # model (y-up) -> file axes
    X = np.broadcast_to(np.eye(3), (NUM_JOINTS, 3, 3)).copy()  # rig joint frame = canonical frame @ X
    if stick:
        for j in range(NUM_JOINTS):
            kids = skel.children[j]
            if len(kids) == 1:
                X[j] = _rot_y_to(skel.offsets[kids[0]])
        for j in range(NUM_JOINTS):
            if not skel.children[j] and JOINT_NAMES[j] != "head":
                X[j] = X[PARENTS[j]]
    rng = np.random.default_rng(seed)
    F = C @ G @ X @ C.T  # rig global frames in file axes (T, 22, 3, 3); a Z-up rig's zero pose is rotated too
    # joint records: name -> (parent name, offset in the parent's rig frame (file units), frames (T,3,3))
    joints: dict[str, tuple[str | None, np.ndarray, np.ndarray]] = {}
    order_names: list[str] = []
    if root_name:
        joints[root_name] = (None, np.zeros(3), np.broadcast_to(np.eye(3), (T, 3, 3)))
        order_names.append(root_name)
    for j in _dfs_order():
        p = PARENTS[j]
        parent = names[JOINT_NAMES[p]] if p >= 0 else root_name
        off = np.zeros(3) if p < 0 else C @ X[p].T @ skel.offsets[j] * k
        if p < 0 and root_offset:
            off = C @ np.array([0.0, root_model[:, 1].mean(), 0.0]) * k
        joints[names[JOINT_NAMES[j]]] = (parent, off, F[:, j])
        order_names.append(names[JOINT_NAMES[j]])
    for parent, name, off in extras:
        twist = axis_angle_to_matrix(rng.normal(scale=0.4, size=(T, 3)))
        joints[name] = (parent, C @ np.asarray(off) * k, joints[parent][2] @ twist)
        order_names.append(name)
    children: dict[str | None, list[str]] = {}
    for n in order_names:
        children.setdefault(joints[n][0], []).append(n)
    root_pos = (root_model @ C.T) * k - (joints[order_names[0]][1] if root_offset and not root_name else 0.0)
    lines = ["HIERARCHY"]
    dfs: list[str] = []
    axes = " ".join(f"{a}rotation" for a in order)

    def emit(n: str, depth: int) -> None:
        pad = "  " * depth
        parent, off, _ = joints[n]
        dfs.append(n)
        lines.append(f"{pad}{'ROOT' if parent is None else 'JOINT'} {n}")
        lines.append(pad + "{")
        lines.append(f"{pad}  OFFSET {off[0]:.6f} {off[1]:.6f} {off[2]:.6f}")
        lines.append(
            f"{pad}  CHANNELS {'6 Xposition Yposition Zposition ' if parent is None else '3 '}{axes}"
        )
        for c in children.get(n, []):
            emit(c, depth + 1)
        if not children.get(n):
            lines.extend([f"{pad}  End Site", pad + "  {", f"{pad}    OFFSET 0 3.0 0", pad + "  }"])
        lines.append(pad + "}")

    emit(order_names[0], 0)
    lines += ["MOTION", f"Frames: {T}", f"Frame Time: {1.0 / fps:.7f}"]
    glob = {n: joints[n][2] for n in joints}
    for t in range(T):
        vals: list[float] = []
        for n in dfs:
            parent = joints[n][0]
            local = glob[n][t] if parent is None else glob[parent][t].T @ glob[n][t]
            if parent is None:
                vals += list(root_pos[t])
            vals += list(Rotation.from_matrix(local).as_euler(order, degrees=True))
        lines.append(" ".join(f"{v:.6f}" for v in vals))
    if root_name:  # the pelvis hangs from the extra root: its translation is the root's
        pass
    return "\n".join(lines) + "\n"


CC_NAMES: dict[str, str] = {
    "pelvis": "CC_Base_Hip",
    "left_hip": "CC_Base_L_Thigh",
    "right_hip": "CC_Base_R_Thigh",
    "spine1": "CC_Base_Waist",
    "left_knee": "CC_Base_L_Calf",
    "right_knee": "CC_Base_R_Calf",
    "spine2": "CC_Base_Spine01",
    "left_ankle": "CC_Base_L_Foot",
    "right_ankle": "CC_Base_R_Foot",
    "spine3": "CC_Base_Spine02",
    "left_foot": "CC_Base_L_ToeBase",
    "right_foot": "CC_Base_R_ToeBase",
    "neck": "CC_Base_NeckTwist01",
    "left_collar": "CC_Base_L_Clavicle",
    "right_collar": "CC_Base_R_Clavicle",
    "head": "CC_Base_Head",
    "left_shoulder": "CC_Base_L_Upperarm",
    "right_shoulder": "CC_Base_R_Upperarm",
    "left_elbow": "CC_Base_L_Forearm",
    "right_elbow": "CC_Base_R_Forearm",
    "left_wrist": "CC_Base_L_Hand",
    "right_wrist": "CC_Base_R_Hand",
}
"""The Reallusion Character Creator rig's names (``cmu_iclone_cc/`` in ../shared/mocap_plus)."""
CC_EXTRAS: tuple[tuple[str, str, tuple[float, float, float]], ...] = (
    *tuple(
        e
        for s in ("L", "R")
        for e in (
            (f"CC_Base_{s}_Thigh", f"CC_Base_{s}_ThighTwist01", (0.0, 0.0, 0.0)),
            (f"CC_Base_{s}_Calf", f"CC_Base_{s}_CalfTwist01", (0.0, 0.2, 0.0)),
            (f"CC_Base_{s}_Calf", f"CC_Base_{s}_KneeShareBone", (0.0, 0.0, 0.0)),
            (f"CC_Base_{s}_Foot", f"CC_Base_{s}_ToeBaseShareBone", (0.0, 0.1, 0.0)),
            (f"CC_Base_{s}_ToeBase", f"CC_Base_{s}_BigToe1", (0.02, 0.03, 0.0)),
            (f"CC_Base_{s}_Upperarm", f"CC_Base_{s}_UpperarmTwist01", (0.0, 0.0, 0.0)),
            (f"CC_Base_{s}_Forearm", f"CC_Base_{s}_ForearmTwist01", (0.0, 0.12, 0.0)),
            (f"CC_Base_{s}_Forearm", f"CC_Base_{s}_ElbowShareBone", (0.0, 0.0, 0.0)),
            (f"CC_Base_{s}_Hand", f"CC_Base_{s}_Index1", (0.01, 0.09, 0.0)),
            (f"CC_Base_{s}_Hand", f"CC_Base_{s}_Thumb1", (0.02, 0.03, 0.02)),
            ("CC_Base_Head", f"CC_Base_{s}_Eye", (0.03, 0.07, 0.08)),
            ("CC_Base_Spine02", f"CC_Base_{s}_Breast", (0.08, 0.1, 0.08)),
        )
    ),
    ("CC_Base_Head", "CC_Base_JawRoot", (0.0, 0.0, 0.06)),
    ("CC_Base_Hip", "CC_Base_Pelvis", (0.0, 0.0, 0.0)),
)

CMU_ASF_NAMES: dict[str, str] = {
    "pelvis": "hip",
    "left_hip": "lfemur",
    "right_hip": "rfemur",
    "spine1": "lowerback",
    "left_knee": "ltibia",
    "right_knee": "rtibia",
    "spine2": "upperback",
    "left_ankle": "lfoot",
    "right_ankle": "rfoot",
    "spine3": "thorax",
    "left_foot": "ltoes",
    "right_foot": "rtoes",
    "neck": "lowerneck",
    "left_collar": "lclavicle",
    "right_collar": "rclavicle",
    "head": "head",
    "left_shoulder": "lhumerus",
    "right_shoulder": "rhumerus",
    "left_elbow": "lradius",
    "right_elbow": "rradius",
    "left_wrist": "lwrist",
    "right_wrist": "rwrist",
}
"""The original CMU ASF joint names as many CMU BVH conversions keep them."""
CMU_ASF_EXTRAS: tuple[tuple[str, str, tuple[float, float, float]], ...] = (
    ("lowerneck", "upperneck", (0.0, 0.0, 0.0)),
    ("lwrist", "lhand", (0.05, 0.0, 0.0)),
    ("rwrist", "rhand", (-0.05, 0.0, 0.0)),
    ("lhand", "lfingers", (0.04, 0.0, 0.0)),
    ("lhand", "lthumb", (0.02, 0.0, 0.03)),
    ("rhand", "rfingers", (-0.04, 0.0, 0.0)),
    ("rhand", "rthumb", (-0.02, 0.0, 0.03)),
)


def asf_amc_texts(
    local_rot_model: np.ndarray, root_model: np.ndarray, seed: int = 0, length_scale: float = 0.45
) -> tuple[str, str]:
    """An ASF skeleton and AMC motion (CMU conventions: bones named lfemur, ltibia, ...; each bone starts at
    its SMPL joint; units of 1/length_scale inch; random bone ``axis`` frames) of the canonical body's
    motion. The SMPL collars are not bones (CMU's clavicle runs from the chest to the shoulder)."""
    from scipy.spatial.transform import Rotation

    canonical_skeleton()
    rng = np.random.default_rng(seed)
    unit = 0.0254 / length_scale
    T = len(local_rot_model)
    joints_m, G = forward_kinematics(local_rot_model, root_model)
    rest = canonical_skeleton().rest_joints
    # bone -> (start SMPL joint index, end point in rest (model frame), parent bone)
    names = CMU_ASF_NAMES
    bones: list[tuple[str, int, np.ndarray, str]] = []
    J = {n: i for i, n in enumerate(JOINT_NAMES)}
    for s, side in (("l", "left"), ("r", "right")):
        bones += [
            (f"{s}hipjoint", J["pelvis"], rest[J[f"{side}_hip"]], "root"),
            (f"{s}femur", J[f"{side}_hip"], rest[J[f"{side}_knee"]], f"{s}hipjoint"),
            (f"{s}tibia", J[f"{side}_knee"], rest[J[f"{side}_ankle"]], f"{s}femur"),
            (f"{s}foot", J[f"{side}_ankle"], rest[J[f"{side}_foot"]], f"{s}tibia"),
            (f"{s}toes", J[f"{side}_foot"], rest[J[f"{side}_foot"]] + [0, 0, 0.04], f"{s}foot"),
        ]
    bones += [
        ("lowerback", J["pelvis"], rest[J["spine1"]], "root"),
        ("upperback", J["spine1"], rest[J["spine2"]], "lowerback"),
        ("thorax", J["spine2"], rest[J["spine3"]], "upperback"),
        ("lowerneck", J["spine3"], rest[J["neck"]], "thorax"),
        ("upperneck", J["neck"], rest[J["head"]], "lowerneck"),
        ("head", J["head"], rest[J["head"]] + [0, 0.1, 0], "upperneck"),
    ]
    for s, side in (("l", "left"), ("r", "right")):
        bones += [
            (f"{s}clavicle", J["spine3"], rest[J[f"{side}_shoulder"]], "thorax"),
            (f"{s}humerus", J[f"{side}_shoulder"], rest[J[f"{side}_elbow"]], f"{s}clavicle"),
            (f"{s}radius", J[f"{side}_elbow"], rest[J[f"{side}_wrist"]], f"{s}humerus"),
            (
                f"{s}wrist",
                J[f"{side}_wrist"],
                rest[J[f"{side}_wrist"]] + [0.05 if s == "l" else -0.05, 0, 0],
                f"{s}radius",
            ),
        ]
    del names
    axes = {b[0]: rng.uniform(-40, 40, 3) for b in bones}
    asf = [
        ":version 1.10",
        ":name VICON",
        ":units",
        "  mass 1.0",
        f"  length {length_scale}",
        "  angle deg",
        ":root",
        "   order TX TY TZ RX RY RZ",
        "   axis XYZ",
        "   position 0 0 0",
        "   orientation 0 0 0",
        ":bonedata",
    ]
    for i, (name, start, end, _parent) in enumerate(bones):
        d = end - rest[start]
        length = np.linalg.norm(d)
        a = axes[name]
        asf += [
            "  begin",
            f"     id {i + 1}",
            f"     name {name}",
            f"     direction {d[0] / length:.8f} {d[1] / length:.8f} {d[2] / length:.8f}",
            f"     length {length / unit:.8f}",
            f"     axis {a[0]:.6f} {a[1]:.6f} {a[2]:.6f} XYZ",
            "     dof rx ry rz",
            "  end",
        ]
    asf += [":hierarchy", "  begin"]
    kids: dict[str, list[str]] = {}
    for name, _s, _e, parent in bones:
        kids.setdefault(parent, []).append(name)
    asf += [f"    {p} {' '.join(c)}" for p, c in kids.items()] + ["  end"]

    def xyz(a: np.ndarray) -> np.ndarray:  # extrinsic XYZ (Rz Ry Rx)
        return Rotation.from_euler("xyz", a, degrees=True).as_matrix()

    amc = ["#!OML:ASF", ":FULLY-SPECIFIED", ":DEGREES"]
    glob_of = {b[0]: b[1] for b in bones}
    parent_of = {b[0]: b[3] for b in bones}
    for t in range(T):
        amc.append(str(t + 1))
        r = Rotation.from_matrix(G[t, 0]).as_euler("xyz", degrees=True)
        p = root_model[t] / unit
        amc.append("root " + " ".join(f"{v:.6f}" for v in [*p, *r]))
        for name, start, _e, parent in bones:
            # L_bone = global rotation (relative to the T-pose rest) of the SMPL joint the bone starts at
            Lb = G[t, start]
            Lp = np.eye(3) if parent == "root" else G[t, glob_of[parent]]
            if parent == "root":
                Lp = G[t, 0]
            Cb = xyz(axes[name])
            M = Cb.T @ Lp.T @ Lb @ Cb
            amc.append(
                f"{name} "
                + " ".join(f"{v:.6f}" for v in Rotation.from_matrix(M).as_euler("xyz", degrees=True))
            )
    del parent_of, joints_m
    return "\n".join(asf) + "\n", "\n".join(amc) + "\n"
