"""BVH skeleton dialects (joint-name tables onto SMPL-22), unit detection and the BVH -> source track step.

Dialects (``reference/MOCAP_FORMATS.md`` section 3):

- ``cmu_motionbuilder`` (A): cgspeed CMU "MotionBuilder-friendly", e.g. assimp-testmodels 01_01.bvh;
- ``cmu_3dsmax`` (B): cgspeed CMU "3dsMax-friendly", e.g. bvh11 131_01.bvh;
- ``daz`` (C): DAZ / Second-Life style, e.g. the CMU salsa 60_xx files;
- ``ab_chest`` (D): the Hips/Ab/Chest/.../LeftToes skeleton of assimp's Boxing_Toes.bvh;
- ``smpl``: the SMPL joint names themselves (what ``egoego export --to bvh`` writes).

All four are y up, subject's left = +x, facing +z in the rest pose: the SMPL model axes. A table entry
is a joint name, ``"A|B"`` = the midpoint of two joints (a virtual joint driven by A's rotation), or
``"X End Site"`` (virtual, driven by X's rotation).
"""

from __future__ import annotations

import numpy as np

from egoego_lib.conventions import JOINT_NAMES, R_WORLD_REST
from egoego_lib.motion.bvh import BVH, END_SITE_SUFFIX, BVHError
from egoego_lib.motion.retarget import SourceTrack


def _sided(table: dict[str, str]) -> dict[str, str]:
    """Expand ``{L}``/``{l}``/``{Side}`` placeholders into left and right entries."""
    out: dict[str, str] = {}
    for smpl, src in table.items():
        if "{" not in smpl:
            out[smpl] = src
            continue
        for side, up, low in (("left", "Left", "l"), ("right", "Right", "r")):
            fill = {"side": side, "Side": up, "s": low, "S": up[0]}
            out[smpl.format(**fill)] = src.format(**fill)
    return out


DIALECTS: dict[str, dict[str, str]] = {
    "cmu_motionbuilder": _sided(
        {
            "pelvis": "Hips",
            "{side}_hip": "{Side}UpLeg",
            "{side}_knee": "{Side}Leg",
            "{side}_ankle": "{Side}Foot",
            "{side}_foot": "{Side}ToeBase",
            "spine1": "LowerBack",
            "spine2": "Spine",
            "spine3": "Spine1",
            "neck": "Neck1",
            "head": "Head",
            "{side}_collar": "{Side}Shoulder",
            "{side}_shoulder": "{Side}Arm",
            "{side}_elbow": "{Side}ForeArm",
            "{side}_wrist": "{Side}Hand",
        }
    ),
    "cmu_3dsmax": _sided(
        {
            "pelvis": "Hips",
            "{side}_hip": "{Side}Hip",
            "{side}_knee": "{Side}Knee",
            "{side}_ankle": "{Side}Ankle",
            "{side}_foot": "{Side}Toe",
            "spine1": "lowerback",
            "spine2": "Chest",
            "spine3": "Chest2",
            "neck": "Neck",
            "head": "Head",
            "{side}_collar": "{Side}Collar",
            "{side}_shoulder": "{Side}Shoulder",
            "{side}_elbow": "{Side}Elbow",
            "{side}_wrist": "{Side}Wrist",
        }
    ),
    "daz": _sided(
        {
            "pelvis": "hip",
            "{side}_hip": "{s}Thigh",
            "{side}_knee": "{s}Shin",
            "{side}_ankle": "{s}Foot",
            "{side}_foot": "{s}Foot" + END_SITE_SUFFIX,
            "spine1": "abdomen",
            "spine2": "abdomen|chest",
            "spine3": "chest",
            "neck": "neck",
            "head": "head",
            "{side}_collar": "{s}Collar",
            "{side}_shoulder": "{s}Shldr",
            "{side}_elbow": "{s}ForeArm",
            "{side}_wrist": "{s}Hand",
        }
    ),
    "ab_chest": _sided(
        {
            "pelvis": "Hips",
            "{side}_hip": "{Side}Hip",
            "{side}_knee": "{Side}Knee",
            "{side}_ankle": "{Side}Ankle",
            "{side}_foot": "{Side}Toes",
            "spine1": "Ab",
            "spine2": "Ab|Chest",
            "spine3": "Chest",
            "neck": "Neck",
            "head": "Head",
            "{side}_collar": "{Side}Collar",
            "{side}_shoulder": "{Side}Shoulder",
            "{side}_elbow": "{Side}Elbow",
            "{side}_wrist": "{Side}Wrist",
        }
    ),
    "smpl": {name: name for name in JOINT_NAMES},
}
assert all(set(t) == set(JOINT_NAMES) for t in DIALECTS.values())

UNITS_M: dict[str, float] = {"m": 1.0, "cm": 0.01, "inch": 0.0254, "cmu": 0.056444}
"""Metres per file unit. ``cmu`` is the CMU FAQ factor for cgspeed BVH files."""
PLAUSIBLE_HEAD_HEIGHT_M = (0.8, 2.4)
"""Rest head-joint height above the toes for any figure we accept, metres (covers pre-scaled small figures)."""
TYPICAL_HEAD_HEIGHT_M = 1.45


def _required_names(table: dict[str, str]) -> set[str]:
    names: set[str] = set()
    for src in table.values():
        for part in src.split("|"):
            names.add(part.removesuffix(END_SITE_SUFFIX))
    return names


def detect_dialect(bvh: BVH) -> str:
    present = set(bvh.names)
    matches = [name for name, table in DIALECTS.items() if _required_names(table) <= present]
    if not matches:
        best = max(DIALECTS, key=lambda n: len(_required_names(DIALECTS[n]) & present))
        missing = sorted(_required_names(DIALECTS[best]) - present)
        raise BVHError(
            f"{bvh.path}: unknown skeleton (closest dialect {best!r} lacks joints {missing[:6]}); "
            f"known dialects: {', '.join(DIALECTS)}"
        )
    return matches[0]


def _source_index(bvh: BVH, entry: str) -> tuple[list[int], int]:
    """Joint indices whose mean is the position, and the index whose rotation drives the bone."""
    parts = entry.split("|")
    idx = [bvh.index(p) for p in parts]
    driver = idx[0]
    if entry.endswith(END_SITE_SUFFIX):
        driver = bvh.parents[idx[0]]
    return idx, driver


def detect_unit(bvh: BVH, table: dict[str, str]) -> tuple[str, float]:
    """The unit that makes the rest head-joint height plausible; returns ``(unit, head_height_m)``."""
    rest = bvh.rest_positions()
    head = rest[_source_index(bvh, table["head"])[0]].mean(0)[1]
    toes = min(rest[_source_index(bvh, table[t])[0]].mean(0)[1] for t in ("left_foot", "right_foot"))
    h = head - toes
    fits = {
        u: h * f
        for u, f in UNITS_M.items()
        if PLAUSIBLE_HEAD_HEIGHT_M[0] <= h * f <= PLAUSIBLE_HEAD_HEIGHT_M[1]
    }
    if not fits:
        raise BVHError(
            f"{bvh.path}: cannot detect units: rest head height is {h:.3g} file units, implausible in "
            f"{', '.join(UNITS_M)}"
        )
    unit = min(fits, key=lambda u: abs(fits[u] - TYPICAL_HEAD_HEIGHT_M))
    return unit, float(fits[unit])


def bvh_source_track(bvh: BVH) -> tuple[SourceTrack, dict[str, object]]:
    """Map a parsed BVH onto the 22 SMPL joints in the z-up world; returns the track and its facts."""
    dialect = detect_dialect(bvh)
    table = DIALECTS[dialect]
    unit, head_height = detect_unit(bvh, table)
    scale = UNITS_M[unit]
    pos_file, rot_file = bvh.forward_kinematics()
    rest_file = bvh.rest_positions()
    T = bvh.num_frames
    positions = np.zeros((T, 22, 3))
    frames = np.zeros((T, 22, 3, 3))
    rest = np.zeros((22, 3))
    virtual = np.zeros(22, dtype=bool)
    for j, name in enumerate(JOINT_NAMES):
        idx, driver = _source_index(bvh, table[name])
        positions[:, j] = pos_file[:, idx].mean(1)
        rest[j] = rest_file[idx].mean(0)
        frames[:, j] = rot_file[:, driver]
        virtual[j] = len(idx) > 1 or table[name].endswith(END_SITE_SUFFIX)
    left, right = JOINT_NAMES.index("left_hip"), JOINT_NAMES.index("right_hip")
    if not rest[left, 0] > rest[right, 0]:
        raise BVHError(f"{bvh.path}: rest pose is not in the expected axes (subject's left should be +x)")
    A = R_WORLD_REST
    track = SourceTrack(
        positions=positions @ A.T * scale,
        frames=np.einsum("ij,tkjl->tkil", A, frames),
        rest_positions=rest @ A.T * scale,
        rest_frames=np.broadcast_to(A, (22, 3, 3)).copy(),
        fps=bvh.fps,
        virtual=virtual,
    )
    return track, {"dialect": dialect, "unit": unit, "source_head_height_m": round(head_height, 4)}
