"""Recognising a source skeleton by its hierarchy and fuzzy joint names, and mapping it onto SMPL-22.

No list of known rigs: every joint name is read as a side (left/right/none) and a body part
(``hips, upleg, leg, foot, toe, spine, chest, neck, head, collar, shoulder, upperarm, forearm, hand``, or
an extra bone: twist, share, finger, face, other), and the hierarchy decides the rest:

- the head is the one ``head`` joint; each hand and foot the first ``hand`` / ``foot`` joint of its side;
- the **pelvis** is the lowest common ancestor of the head and both feet, the **chest** (SMPL spine3)
  the lowest common ancestor of the head and both hands;
- spine1 and spine2 lie on the pelvis -> chest chain and the neck on the chest -> head chain at the SMPL
  body's fractions of those chains' lengths: at a source joint that sits there, otherwise a point on the
  chain (virtual);
- along each arm (chest -> hand) the collar, upper arm and forearm, along each leg (pelvis -> foot) the
  thigh and shin are the joints named so (``shoulder`` is a collar when the arm has an upper-arm bone
  after it, else the upper arm); missing ones come from the chain's order; a missing collar is the
  midpoint of chest and shoulder (virtual), a missing toe the foot's end site (virtual).

Extra bones (twist, share, finger, face, breast, buttock, hip-joint bones) are never chosen, so rigs with
100 bones map like rigs with 20. What cannot be guessed can be given as a joint map (YAML,
``source joint: smpl joint``); an unknown skeleton's error prints the map it would need.
"""

from __future__ import annotations

import itertools
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from egoego_lib.body.skeleton import canonical_skeleton
from egoego_lib.conventions import JOINT_INDEX, JOINT_NAMES
from egoego_lib.motion.articulated import END_SITE_SUFFIX, Articulated
from egoego_lib.motion.clip import ClipError


class SkeletonError(ClipError):
    """A skeleton that cannot be mapped onto SMPL-22 (the message says what is missing and how to fix it)."""


# --- names -------------------------------------------------------------------------------------
_PREFIXES = ("cc_base_", "mixamorig:", "mixamorig_", "mixamorig", "bip01_", "bip001_", "rl_", "def-", "def_")
_EXTRA_PREFIXES: dict[str, tuple[str, ...]] = {
    "twist": ("twist", "roll"),
    "share": ("share", "helper", "corrective"),
    "finger": (
        "finger",
        "thumb",
        "index",
        "middle",
        "mid",
        "ring",
        "pinky",
        "pinkie",
        "little",
        "carpal",
        "metacarpal",
        "big",
    ),
    "face": (
        "eye",
        "jaw",
        "tongue",
        "teeth",
        "tooth",
        "brow",
        "lip",
        "cheek",
        "nose",
        "ear",
        "facial",
        "face",
        "chin",
        "lid",
        "mouth",
    ),
    "other": ("breast", "buttock", "nub", "end", "top", "site", "tail", "prop", "weapon"),
}
"""Extra bones: a name with a token starting with one of these is never mapped."""
# Body parts, most specific first: the first part one of whose words occurs in the compacted name (or,
# for the short words, equals it) wins.
_PARTS: tuple[tuple[str, tuple[str, ...], tuple[str, ...]], ...] = (
    ("forearm", ("forearm", "lowerarm", "elbow", "radius", "ulna"), ()),
    ("upperarm", ("upperarm", "humerus", "shldr"), ()),
    ("collar", ("collar", "clavicle"), ("clav",)),
    ("shoulder", ("shoulder",), ()),
    ("hand", ("hand", "wrist", "palm"), ()),
    ("toe", ("toebase", "toes", "toe"), ()),
    ("foot", ("foot", "ankle"), ()),
    ("upleg", ("upleg", "upperleg", "thigh", "femur"), ()),
    ("leg", ("lowerleg", "shin", "calf", "knee", "tibia", "leg"), ()),
    ("arm", ("arm",), ()),
    ("neck", ("neck",), ()),
    ("head", ("head",), ()),
    ("chest", ("upperback", "chest", "thorax", "ribcage"), ()),
    ("spine", ("lowerback", "abdomen", "waist", "spine", "torso"), ("ab",)),
    ("hips", ("hips", "hip", "pelvis", "root"), ()),
)
_GLUED_SIDE_WORDS = (
    *tuple(w for _, ws, _e in _PARTS for w in ws),
    "hipjoint",
    "buttock",
    "fingers",
    "thumb",
    "hand",
)


def _tokens(name: str) -> list[str]:
    n = name.strip()
    low = n.lower()
    for p in _PREFIXES:
        if low.startswith(p):
            n = n[len(p) :]
            break
    n = re.sub(r"([a-z0-9])([A-Z])", r"\1 \2", n)  # camelCase
    n = re.sub(r"([A-Z]+)([A-Z][a-z])", r"\1 \2", n)  # LHip -> L Hip
    return [t for t in re.split(r"[^A-Za-z]+", n.lower()) if t]


def _side(tokens: list[str]) -> tuple[str | None, list[str]]:
    """Left/right from a token (``Left``, ``L``, ``_r``) or a glued CMU prefix (``lfemur``, ``rhipjoint``)."""
    for i, t in enumerate(tokens):
        if t in ("left", "l"):
            return "left", tokens[:i] + tokens[i + 1 :]
        if t in ("right", "r"):
            return "right", tokens[:i] + tokens[i + 1 :]
    if tokens and tokens[0][:1] in ("l", "r") and tokens[0][1:].startswith(_GLUED_SIDE_WORDS):
        return ("left" if tokens[0][0] == "l" else "right"), [tokens[0][1:], *tokens[1:]]
    return None, tokens


def classify(name: str) -> tuple[str | None, str]:
    """``(side, part)`` of a joint name: side ``"left"``, ``"right"`` or None; part a body part
    (``hips, upleg, leg, foot, toe, spine, chest, neck, head, collar, shoulder, upperarm, arm, forearm,
    hand``), an extra bone (``twist, share, finger, face, other``), or ``unknown`` (a name that says nothing;
    such joints still count in the chains)."""
    if name.endswith(END_SITE_SUFFIX):
        return None, "other"
    side, rest = _side(_tokens(name))
    compact = "".join(rest)
    if not compact:
        return side, "other"
    if "hipjoint" in compact or "buttock" in compact:
        return side, "other"  # the pelvis-to-hip pseudo bones of CMU (LHipJoint) and DAZ (rButtock)
    for extra, prefixes in _EXTRA_PREFIXES.items():
        if any(t.startswith(prefixes) for t in rest):
            return side, extra
    for part, words, exact in _PARTS:
        if any(w in compact for w in words) or compact in exact:
            if part == "hips" and side is not None:
                return side, "upleg"  # LeftHip / rHip: the thigh (3dsMax and Ab-Chest dialects)
            return side, part
    return side, "unknown"


# --- the map -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Mapped:
    """Where an SMPL joint is in the source: a weighted sum of source joints, and the source joint whose
    rotation carries the bones leaving it."""

    points: tuple[tuple[int, float], ...]
    driver: int
    virtual: bool
    how: str
    """Human-readable origin, e.g. ``joint 'LeftUpLeg'`` or ``0.37 of 'Hips' -> 'Spine'``."""


@dataclass(frozen=True)
class JointMap:
    joints: dict[str, Mapped]
    """SMPL joint name -> source."""
    method: str
    """``preset:<dialect>``, ``structure`` (guessed) or ``joint-map:<file>``."""

    def __post_init__(self) -> None:
        missing = [n for n in JOINT_NAMES if n not in self.joints]
        assert not missing, missing

    def describe(self, art: Articulated) -> dict[str, str]:
        return {n: self.joints[n].how for n in JOINT_NAMES}


def _joint(art: Articulated, j: int) -> Mapped:
    return Mapped(((j, 1.0),), j, False, f"joint {art.names[j]!r}")


def _on_chain(art: Articulated, chain: list[int], fraction: float, snap: float = 0.08) -> Mapped:
    """The point ``fraction`` of the way along a chain of joints (by length); a source joint within
    ``snap`` (of the chain length) of it is used as it is."""
    seg = np.array([art.bone_length(a, b) for a, b in itertools.pairwise(chain)])
    total = float(seg.sum())
    if total <= 0:
        return _joint(art, chain[0])
    cum = np.concatenate([[0.0], np.cumsum(seg)]) / total
    near = int(np.argmin(np.abs(cum[1:-1] - fraction))) + 1 if len(chain) > 2 else None
    if near is not None and abs(cum[near] - fraction) <= snap and seg[near - 1] > 0:
        return _joint(art, chain[near])
    k = int(np.clip(np.searchsorted(cum, fraction, side="right") - 1, 0, len(seg) - 1))
    while seg[k] <= 0 and k + 1 < len(seg):
        k += 1
    u = float(np.clip((fraction - cum[k]) / max(seg[k] / total, 1e-12), 0.0, 1.0))
    a, b = chain[k], chain[k + 1]
    return Mapped(
        ((a, 1.0 - u), (b, u)), a, True, f"{u:.2f} of {art.names[a]!r} -> {art.names[b]!r} (virtual)"
    )


def _smpl_fractions() -> dict[str, float]:
    """Where spine1/spine2 sit on the pelvis -> spine3 chain and the neck on spine3 -> head (by length)."""
    o = np.linalg.norm(canonical_skeleton().offsets, axis=-1)
    J = JOINT_INDEX
    low = o[J["spine1"]] + o[J["spine2"]] + o[J["spine3"]]
    return {
        "spine1": float(o[J["spine1"]] / low),
        "spine2": float((o[J["spine1"]] + o[J["spine2"]]) / low),
        "neck": float(o[J["neck"]] / (o[J["neck"]] + o[J["head"]])),
    }


def _single(art: Articulated, joints: list[int], what: str, template: str) -> int:
    """The first of ``joints`` (closest to the root); several on different branches are an error."""
    if not joints:
        raise SkeletonError(
            f"{art.path}: no {what} found in the skeleton; give --joint-map FILE, e.g. this one filled in:\n{template}"
        )
    first = min(joints, key=lambda j: len(art.ancestors(j)))
    others = [j for j in joints if j != first and first not in art.ancestors(j)]
    if others:
        names = ", ".join(repr(art.names[j]) for j in [first, *others])
        raise SkeletonError(
            f"{art.path}: ambiguous skeleton: more than one {what} ({names}); give --joint-map.\n{template}"
        )
    return first


def _pick(
    art: Articulated, chain: list[int], part: str, classes: dict[int, tuple[str | None, str]]
) -> int | None:
    hits = [j for j in chain if classes[j][1] == part]
    return hits[0] if hits else None


def guess_map(art: Articulated) -> JointMap:
    """Map a source skeleton onto SMPL-22 by its names and hierarchy (module docstring); raises
    :class:`SkeletonError` with the joint-map template it would need."""
    classes = {j: classify(n) for j, n in enumerate(art.names)}
    template = joint_map_template(art, classes)

    def of(side: str | None, part: str) -> list[int]:
        return [j for j, (s, p) in classes.items() if p == part and (side is None or s == side)]

    head = _single(art, of(None, "head"), "head", template)
    feet = {s: _single(art, of(s, "foot"), f"{s} foot (leg chain)", template) for s in ("left", "right")}
    hands = {s: _single(art, of(s, "hand"), f"{s} hand (arm chain)", template) for s in ("left", "right")}
    pelvis = art.lowest_common_ancestor([head, feet["left"], feet["right"]])
    chest = art.lowest_common_ancestor([head, hands["left"], hands["right"]])
    if chest == pelvis or pelvis not in art.ancestors(chest):
        raise SkeletonError(
            f"{art.path}: the arms do not branch from a spine above the legs "
            f"(pelvis {art.names[pelvis]!r}, arm branch {art.names[chest]!r}); give --joint-map.\n{template}"
        )
    out: dict[str, Mapped] = {
        "pelvis": _joint(art, pelvis),
        "spine3": _joint(art, chest),
        "head": _joint(art, head),
    }
    # Where the neck and arms really branch: the chest joint, or the common start of its branches when
    # they start elsewhere (CMU ASF: the clavicles and the neck start at the thorax bone's end).
    branch = chest
    firsts = [art.chain(chest, x)[1] for x in (head, hands["left"], hands["right"])]
    size = art.chain_length(art.chain(chest, head))
    if (
        all(art.bone_length(firsts[0], f) < 0.02 * size for f in firsts[1:])
        and art.bone_length(chest, firsts[0]) > 0.02 * size
    ):
        branch = firsts[0]
        out["spine3"] = Mapped(
            ((branch, 1.0),), chest, False, f"joint {art.names[branch]!r} (where neck and arms branch)"
        )
    frac = _smpl_fractions()
    low = art.chain(pelvis, branch)
    out["spine1"] = _on_chain(art, low, frac["spine1"])
    out["spine2"] = _on_chain(art, low, frac["spine2"])
    upper = art.chain(branch, head)
    necks = [j for j in upper[1:-1] if classes[j][1] == "neck" and art.bone_length(branch, j) > 0]
    if necks:
        seg = art.chain_length(upper)
        pos = {j: art.chain_length(art.chain(branch, j)) / max(seg, 1e-12) for j in necks}
        best = min(necks, key=lambda j: abs(pos[j] - frac["neck"]))
        out["neck"] = _joint(art, best) if 0.15 <= pos[best] < 1.0 else _on_chain(art, upper, frac["neck"])
    else:
        out["neck"] = _on_chain(art, upper, frac["neck"])

    for side in ("left", "right"):
        arm = [j for j in art.chain(chest, hands[side])[1:] if classes[j][1] not in _EXTRAS]
        upperarm = _pick(art, arm, "upperarm", classes) or _pick(art, arm, "arm", classes)
        forearm = _pick(art, arm, "forearm", classes)
        collar = _pick(art, arm, "collar", classes)
        shoulder = _pick(art, arm, "shoulder", classes)
        if upperarm is None and shoulder is not None:
            upperarm, shoulder = shoulder, None
        if (
            collar is None
            and shoulder is not None
            and upperarm is not None
            and arm.index(shoulder) < arm.index(upperarm)
        ):
            collar = shoulder
        named = [j for j in (collar, upperarm, forearm) if j is not None]
        if (
            upperarm is None or forearm is None
        ):  # fall back on the chain's order: ..., upper arm, forearm, hand
            if len(arm) < 3:
                raise SkeletonError(
                    f"{art.path}: the {side} arm chain {[art.names[j] for j in arm]} is too short for "
                    f"shoulder, elbow and wrist; give --joint-map.\n{template}"
                )
            upperarm, forearm = arm[-3], arm[-2]
            collar = arm[-4] if len(arm) >= 4 and collar is None else collar
        del named
        hand = hands[side]
        out[f"{side}_shoulder"] = _joint(art, upperarm)
        out[f"{side}_elbow"] = _joint(art, forearm)
        out[f"{side}_wrist"] = _joint(art, hand)
        span = art.bone_length(branch, upperarm)
        if (
            collar is not None
            and min(art.bone_length(collar, upperarm), art.bone_length(branch, collar)) > 0.1 * span
        ):
            out[f"{side}_collar"] = _joint(art, collar)
        else:  # no collar, or one that starts where the chest branches (CMU's clavicle): halfway
            out[f"{side}_collar"] = Mapped(
                ((branch, 0.5), (upperarm, 0.5)),
                collar if collar is not None else chest,
                True,
                f"midpoint of {art.names[branch]!r} and {art.names[upperarm]!r} (virtual)",
            )

        leg = [j for j in art.chain(pelvis, feet[side])[1:] if classes[j][1] not in _EXTRAS]
        thigh = _pick(art, leg, "upleg", classes)
        shin = _pick(art, leg, "leg", classes)
        if thigh is None or shin is None or leg.index(thigh) > leg.index(shin):
            if len(leg) < 3:
                raise SkeletonError(
                    f"{art.path}: the {side} leg chain {[art.names[j] for j in leg]} is too short for hip, "
                    f"knee and ankle; give --joint-map.\n{template}"
                )
            thigh, shin = leg[-3], leg[-2]
        foot = feet[side]
        out[f"{side}_hip"] = _joint(art, thigh)
        out[f"{side}_knee"] = _joint(art, shin)
        out[f"{side}_ankle"] = _joint(art, foot)
        out[f"{side}_foot"] = _toe(art, foot, classes, side, template)
    return JointMap(out, "structure")


_EXTRAS = ("twist", "share", "finger", "face", "other")


def _toe(art: Articulated, foot: int, classes, side: str, template: str) -> Mapped:
    """The toe below a foot: a ``toe`` joint of the foot's subtree, else its only real child, else its end site."""
    below = [j for j in range(foot + 1, len(art.names)) if foot in art.ancestors(j)]
    toes = [j for j in below if classes[j][1] == "toe" and art.bone_length(foot, j) > 0]
    if toes:
        return _joint(art, min(toes, key=lambda j: len(art.ancestors(j))))
    kids = [k for k in art.children[foot] if classes[k][1] not in ("twist", "share", "finger", "face")]
    real = [k for k in kids if not art.names[k].endswith(END_SITE_SUFFIX) and art.bone_length(foot, k) > 0]
    if len(real) == 1:
        return _joint(art, real[0])
    ends = [k for k in art.children[foot] if art.names[k].endswith(END_SITE_SUFFIX)]
    if ends and art.bone_length(foot, ends[0]) > 0:
        return Mapped(((ends[0], 1.0),), foot, True, f"{art.names[ends[0]]!r} (virtual)")
    raise SkeletonError(
        f"{art.path}: no toe below the {side} foot {art.names[foot]!r}; give --joint-map.\n{template}"
    )


def joint_map_template(art: Articulated, classes: dict[int, tuple[str | None, str]] | None = None) -> str:
    """A YAML joint map to fill in: every source joint that is not an extra bone, with a guess or ``?``."""
    classes = classes or {j: classify(n) for j, n in enumerate(art.names)}
    guess = {
        ("left", "upleg"): "left_hip",
        ("right", "upleg"): "right_hip",
        ("left", "leg"): "left_knee",
        ("right", "leg"): "right_knee",
        ("left", "foot"): "left_ankle",
        ("right", "foot"): "right_ankle",
        ("left", "toe"): "left_foot",
        ("right", "toe"): "right_foot",
        ("left", "collar"): "left_collar",
        ("right", "collar"): "right_collar",
        ("left", "upperarm"): "left_shoulder",
        ("right", "upperarm"): "right_shoulder",
        ("left", "forearm"): "left_elbow",
        ("right", "forearm"): "right_elbow",
        ("left", "hand"): "left_wrist",
        ("right", "hand"): "right_wrist",
        (None, "head"): "head",
        (None, "neck"): "neck",
        (None, "hips"): "pelvis",
    }
    lines = [
        "# joint map for egoego import --joint-map FILE: source joint -> SMPL-22 joint",
        f"# SMPL joints: {', '.join(JOINT_NAMES)}",
        "# delete the lines of joints that have no SMPL counterpart; unmapped spine, neck, collar and toe",
        "# joints are placed on their chains (virtual)",
    ]
    for j, name in enumerate(art.names):
        side, part = classes[j]
        if part in _EXTRAS:
            continue
        lines.append(f"{_yaml_key(name)}: {guess.get((side, part), '?')}")
    return "\n".join(lines)


def _yaml_key(name: str) -> str:
    return name if re.fullmatch(r"[A-Za-z_][A-Za-z0-9_.-]*", name) else repr(name)


# --- user joint maps -----------------------------------------------------------------------------
def read_joint_map(path: str | Path) -> dict[str, str]:
    """A YAML ``source joint: smpl joint`` file, checked for unknown SMPL names and duplicates."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, UnicodeDecodeError) as e:
        raise SkeletonError(f"{path}: unreadable joint map ({e})") from e
    except yaml.YAMLError as e:
        raise SkeletonError(f"{path}: not valid YAML ({e})") from e
    if not isinstance(data, dict) or not data:
        raise SkeletonError(f"{path}: a joint map is a YAML mapping 'source joint: smpl joint'")
    out: dict[str, str] = {}
    seen: dict[str, str] = {}
    for src, dst in data.items():
        src, dst = str(src), str(dst)
        if dst not in JOINT_INDEX:
            raise SkeletonError(
                f"{path}: {src!r} maps to {dst!r}, not an SMPL joint ({', '.join(JOINT_NAMES)})"
            )
        if dst in seen:
            raise SkeletonError(f"{path}: {dst!r} is given twice ({seen[dst]!r} and {src!r})")
        seen[dst] = src
        out[src] = dst
    return out


def apply_joint_map(art: Articulated, mapping: dict[str, str], source: str) -> JointMap:
    """A joint map from a user's ``source -> smpl`` table; SMPL joints it leaves out are placed on their
    chains as :func:`guess_map` does (virtual), from the named ones."""
    missing_src = [s for s in mapping if s not in art.names]
    if missing_src:
        raise SkeletonError(
            f"{source}: joints {missing_src} are not in {art.path} (its joints: {', '.join(art.names[:40])}"
            f"{' ...' if len(art.names) > 40 else ''})"
        )
    out = {dst: _joint(art, art.index(src)) for src, dst in mapping.items()}
    need = ("pelvis", "head", "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle")
    need += (
        "spine3",
        "left_shoulder",
        "right_shoulder",
        "left_elbow",
        "right_elbow",
        "left_wrist",
        "right_wrist",
    )
    lacking = [n for n in need if n not in out]
    if lacking:
        raise SkeletonError(f"{source}: the joint map must name {lacking} (they cannot be placed on a chain)")
    src = {n: out[n].driver for n in out}
    frac = _smpl_fractions()
    for name in ("spine1", "spine2"):
        if name not in out:
            out[name] = _on_chain(art, art.chain(src["pelvis"], src["spine3"]), frac[name])
    if "neck" not in out:
        out["neck"] = _on_chain(art, art.chain(src["spine3"], src["head"]), frac["neck"])
    for side in ("left", "right"):
        if f"{side}_collar" not in out:
            c, s = src["spine3"], src[f"{side}_shoulder"]
            out[f"{side}_collar"] = Mapped(((c, 0.5), (s, 0.5)), c, True, "midpoint (virtual)")
        if f"{side}_foot" not in out:
            out[f"{side}_foot"] = _toe(
                art, src[f"{side}_ankle"], {j: classify(n) for j, n in enumerate(art.names)}, side, ""
            )
    return JointMap(out, f"joint-map:{source}")
