"""From an articulated source (BVH or ASF/AMC) to the 22 SMPL joints: which source joint is which SMPL
joint (a preset dialect, a user's joint map, or recognised by structure), the file's units and up axis,
and the source track that :func:`~egoego_lib.motion.retarget.retarget` puts on the canonical body.

Preset dialects (``reference/MOCAP_FORMATS.md`` section 3), tested tables that are used when every joint
they name is present:

- ``cmu_motionbuilder`` (A): cgspeed CMU "MotionBuilder-friendly", e.g. assimp-testmodels 01_01.bvh;
- ``cmu_3dsmax`` (B): cgspeed CMU "3dsMax-friendly", e.g. bvh11 131_01.bvh;
- ``daz`` (C): DAZ / Second-Life style, e.g. the CMU salsa 60_xx files;
- ``ab_chest`` (D): the Hips/Ab/Chest/.../LeftToes skeleton of assimp's Boxing_Toes.bvh;
- ``smpl``: the SMPL joint names themselves (what ``egoego export --to bvh`` writes).

All of them have a T-pose zero pose in the SMPL model axes. A table entry is a joint name, ``"A|B"`` = the
midpoint of two joints (a virtual joint driven by A's rotation), or ``"X End Site"`` (virtual, driven by
X's rotation). Any other skeleton is recognised by :func:`~egoego_lib.motion.skeleton_map.guess_map`
(hierarchy and fuzzy names) or mapped by a joint-map file. Units come from the body's size (the summed
bone lengths of leg and spine against the canonical body's), the up axis from the head-above-pelvis
direction over the frames, so zero poses that are not a T-pose (e.g. the Reallusion CC rig, whose bones
all point along +y at zero rotation) and Z-up files import too.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np

from egoego_lib.body.skeleton import canonical_skeleton
from egoego_lib.conventions import JOINT_INDEX, JOINT_NAMES, LEFT_LEG, RIGHT_LEG
from egoego_lib.motion.articulated import END_SITE_SUFFIX, Articulated
from egoego_lib.motion.bvh import BVH
from egoego_lib.motion.retarget import SourceTrack, fitted_joints
from egoego_lib.motion.skeleton_map import (
    JointMap,
    Mapped,
    SkeletonError,
    apply_joint_map,
    guess_map,
    read_joint_map,
)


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

PLAUSIBLE_SIZE = (0.55, 1.65)
"""Accepted body size relative to the canonical body (leg + spine chain lengths); covers pre-scaled
small figures (the CMU salsa files are ~1.25 m tall) and tall ones."""


def _required_names(table: dict[str, str]) -> set[str]:
    names: set[str] = set()
    for src in table.values():
        for part in src.split("|"):
            names.add(part.removesuffix(END_SITE_SUFFIX))
    return names


def detect_dialect(names: tuple[str, ...] | BVH | Articulated) -> str | None:
    """The preset dialect whose every joint is present, or None (then the skeleton is recognised by
    structure)."""
    present = set(names if isinstance(names, tuple) else names.names)
    matches = [name for name, table in DIALECTS.items() if _required_names(table) <= present]
    return matches[0] if matches else None


def preset_map(art: Articulated, dialect: str) -> JointMap:
    out: dict[str, Mapped] = {}
    for smpl, entry in DIALECTS[dialect].items():
        parts = entry.split("|")
        idx = [art.index(p) for p in parts]
        driver = art.parents[idx[0]] if entry.endswith(END_SITE_SUFFIX) else idx[0]
        virtual = len(idx) > 1 or entry.endswith(END_SITE_SUFFIX)
        out[smpl] = Mapped(tuple((i, 1.0 / len(idx)) for i in idx), driver, virtual, entry)
    return JointMap(out, f"preset:{dialect}")


def find_joint_map(art: Articulated, joint_map: str | Path | None = None) -> JointMap:
    """A user's joint map if given, else the preset dialect the names match, else the skeleton recognised
    by structure (raises :class:`SkeletonError` with a joint-map template when it cannot be)."""
    if joint_map is not None:
        return apply_joint_map(art, read_joint_map(joint_map), str(joint_map))
    dialect = detect_dialect(art)
    return preset_map(art, dialect) if dialect else guess_map(art)


def _positions(art: Articulated, m: Mapped, positions: np.ndarray) -> np.ndarray:
    return sum(w * positions[..., j, :] for j, w in m.points)


def _canonical_size() -> float:
    skel = canonical_skeleton()
    o = np.linalg.norm(skel.offsets, axis=-1)
    return float(
        skel.leg_length + sum(o[JOINT_INDEX[n]] for n in ("spine1", "spine2", "spine3", "neck", "head"))
    )


def body_size(art: Articulated, jmap: JointMap) -> float:
    """Leg (hip -> knee -> ankle, mean of sides) plus spine (pelvis -> ... -> head) length in file units,
    as median joint distances over the frames (pose-independent for rigid bones)."""
    pos = {n: _positions(art, jmap.joints[n], art.positions) for n in JOINT_NAMES}

    def length(names: list[str]) -> float:
        return float(
            sum(np.median(np.linalg.norm(pos[b] - pos[a], axis=-1)) for a, b in itertools.pairwise(names))
        )

    legs = [length([JOINT_NAMES[i] for i in chain]) for chain in (LEFT_LEG, RIGHT_LEG)]
    return float(np.mean(legs)) + length(["pelvis", "spine1", "spine2", "spine3", "neck", "head"])


def detect_unit(art: Articulated, jmap: JointMap) -> tuple[str, float]:
    """The unit that makes the body's size plausible; returns ``(unit, metres per file unit)``."""
    size = body_size(art, jmap)
    canon = _canonical_size()
    if art.unit_m is not None:
        r = size * art.unit_m / canon
        if not PLAUSIBLE_SIZE[0] <= r <= PLAUSIBLE_SIZE[1]:
            raise SkeletonError(
                f"{art.path}: the declared unit makes the body {r:.2f}x the canonical body's size "
                f"(plausible {PLAUSIBLE_SIZE[0]}-{PLAUSIBLE_SIZE[1]})"
            )
        return "declared", float(art.unit_m)
    fits = {
        u: size * f / canon
        for u, f in UNITS_M.items()
        if PLAUSIBLE_SIZE[0] <= size * f / canon <= PLAUSIBLE_SIZE[1]
    }
    if not fits:
        raise SkeletonError(
            f"{art.path}: cannot detect units: leg + spine length is {size:.3g} file units, implausible in "
            f"{', '.join(UNITS_M)}"
        )
    unit = min(fits, key=lambda u: abs(np.log(fits[u])))
    return unit, UNITS_M[unit]


OWN_DIALECT = "preset:smpl"
"""What ``egoego export --to bvh`` writes: its zero pose is upright and its sides are right by
construction, so the up axis comes from the rest pose and the side check is skipped (an exported
sample's motion may be anything, even a body lying or upside down)."""


def up_axis_rotation(art: Articulated, jmap: JointMap) -> tuple[np.ndarray, str]:
    """``(A, name)``: the signed-permutation rotation from file axes to the z-up world that takes the
    file's up axis (the median head-above-pelvis direction, snapped to an axis) to +z. For
    :data:`OWN_DIALECT` the direction is the rest pose's."""
    poses = art.rest[None] if jmap.method == OWN_DIALECT else art.positions
    d = _positions(art, jmap.joints["head"], poses) - _positions(art, jmap.joints["pelvis"], poses)
    d = np.median(d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-12), axis=0)
    u = int(np.argmax(np.abs(d)))
    up = np.zeros(3)
    up[u] = np.sign(d[u]) or 1.0
    a = np.zeros(3)
    a[(u + 1) % 3 if u != 1 else 0] = 1.0  # world x from file x (y-up) or the next axis
    A = (
        np.outer([1.0, 0.0, 0.0], a)
        + np.outer([0.0, 1.0, 0.0], np.cross(up, a))
        + np.outer([0.0, 0.0, 1.0], up)
    )
    assert np.isclose(np.linalg.det(A), 1.0)
    return A, f"{'+-'[int(up[u] < 0)]}{'xyz'[u]}"


def _check_sides(art: Articulated, positions: np.ndarray) -> None:
    """The left hip must be on the body's left (``up x forward``, forward from the feet)."""
    J = JOINT_INDEX
    fwd = (positions[:, J["left_foot"]] + positions[:, J["right_foot"]]) - (
        positions[:, J["left_ankle"]] + positions[:, J["right_ankle"]]
    )
    fwd[:, 2] = 0.0
    left = np.cross([0.0, 0.0, 1.0], fwd)
    side = ((positions[:, J["left_hip"]] - positions[:, J["right_hip"]]) * left).sum(-1)
    if not np.median(side) > 0:
        raise SkeletonError(
            f"{art.path}: the joints named left are on the body's right (forward taken from the feet): "
            "left and right are swapped in the names or the file is mirrored; give --joint-map"
        )


def source_track(art: Articulated, jmap: JointMap) -> tuple[SourceTrack, dict[str, object]]:
    """The SMPL-joint track of an articulated source in the z-up world, metres; and the facts found."""
    unit, scale = detect_unit(art, jmap)
    A, up = up_axis_rotation(art, jmap)
    T = art.num_frames
    positions = np.zeros((T, 22, 3))
    frames = np.zeros((T, 22, 3, 3))
    rest = np.zeros((22, 3))
    rest_frames = np.zeros((22, 3, 3))
    virtual = np.zeros(22, dtype=bool)
    for j, name in enumerate(JOINT_NAMES):
        m = jmap.joints[name]
        positions[:, j] = _positions(art, m, art.positions)
        rest[j] = _positions(art, m, art.rest)
        frames[:, j] = art.rotations[:, m.driver]
        rest_frames[j] = art.rest_rotations[m.driver]
        virtual[j] = m.virtual
    positions = positions @ A.T * scale
    if jmap.method != OWN_DIALECT:
        _check_sides(art, positions)
    rest = rest @ A.T * scale
    track = SourceTrack(
        positions=positions,
        frames=np.einsum("ij,tkjl->tkil", A, frames),
        rest_positions=rest,
        rest_frames=np.einsum("ij,kjl->kil", A, rest_frames),
        fps=art.fps,
        virtual=virtual,
    )
    canon = canonical_skeleton()
    facts: dict[str, object] = {
        "dialect": jmap.method.removeprefix("preset:") if jmap.method.startswith("preset:") else jmap.method,
        "unit": unit,
        "metres_per_unit": round(scale, 6),
        "up_axis": up,
        "fitted_to_motion": fitted_joints(track),
        "source_head_height_m": round(
            body_size(art, jmap) * scale / _canonical_size() * canon.head_height, 4
        ),
    }
    if not jmap.method.startswith("preset:"):
        facts["joint_map"] = jmap.describe(art)
    return track, facts


def bvh_source_track(bvh: BVH, joint_map: str | Path | None = None) -> tuple[SourceTrack, dict[str, object]]:
    """Map a parsed BVH onto the 22 SMPL joints in the z-up world; returns the track and its facts."""
    art = bvh.articulated()
    return source_track(art, find_joint_map(art, joint_map))
