"""CMU's own motion-capture files: an Acclaim skeleton (``.asf``) and its motion (``.amc``).

A bone has a rest ``direction`` and ``length`` in global axes, a local ``axis`` frame (Euler angles and
their order) and up to three rotational ``dof`` whose values each AMC frame gives. Forward kinematics (the
CMU viewer's): the bone's rotation relative to the rest pose is ``L = L_parent C M C⁻¹`` with ``C`` the
axis rotation and ``M`` the dof rotation, and the bone ends at ``start + length · L · direction``. The
:class:`~egoego_lib.motion.articulated.Articulated` it becomes has one joint per bone at the bone's start
(so ``lfemur`` is the hip, ``ltibia`` the knee), the bone's frame ``L C`` as its rotation, and an end site
at the tip of every leaf bone. Euler orders are extrinsic as written (``XYZ``: about X first).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from egoego_lib.geometry.rotations import euler_to_matrix
from egoego_lib.motion.articulated import END_SITE_SUFFIX, Articulated
from egoego_lib.motion.clip import ClipError

AMC_FPS = 120.0
"""CMU AMC files do not state their rate; the CMU database captures at 120 fps."""
INCH_M = 0.0254


class ASFError(ClipError):
    """A malformed ASF or AMC file."""


@dataclass
class _Bone:
    name: str
    direction: np.ndarray = field(default_factory=lambda: np.zeros(3))
    length: float = 0.0
    axis: np.ndarray = field(default_factory=lambda: np.zeros(3))
    axis_order: str = "XYZ"
    dof: tuple[str, ...] = ()


@dataclass(frozen=True)
class ASF:
    path: Path
    bones: dict[str, _Bone]
    parent: dict[str, str]
    """Bone -> parent bone (``root`` for the first level)."""
    root_order: tuple[str, ...]
    root_axis_order: str
    root_position: np.ndarray
    root_orientation: np.ndarray
    length_scale: float
    degrees: bool

    @property
    def unit_m(self) -> float:
        """Metres per file unit: CMU's ``length 0.45`` means units of 1/0.45 inch (0.056444 m)."""
        return INCH_M / self.length_scale


def _euler(angles: np.ndarray, order: str, degrees: bool) -> np.ndarray:
    """Extrinsic rotation about ``order[0]`` first, then ``order[1]``, ``order[2]`` (angles in that order)."""
    a = np.asarray(angles, dtype=np.float64)
    a = np.deg2rad(a) if degrees else a
    # extrinsic "XYZ" = intrinsic "ZYX" with the angles reversed (Rz Ry Rx)
    return euler_to_matrix(order[::-1].upper(), a[..., ::-1])


def _lines(path: Path) -> list[tuple[int, str]]:
    try:
        text = path.read_text(encoding="utf-8", errors="strict")
    except (OSError, UnicodeDecodeError) as e:
        raise ASFError(f"{path}: unreadable ({e.__class__.__name__}: {e})") from e
    out = []
    for i, line in enumerate(text.splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if line:
            out.append((i, line))
    return out


def _floats(path: Path, lineno: int, words: list[str], n: int, what: str) -> np.ndarray:
    try:
        vals = np.array([float(w) for w in words[:n]])
    except ValueError:
        raise ASFError(f"{path}: line {lineno}: expected {n} numbers for {what}, got {words}") from None
    if len(vals) != n:
        raise ASFError(f"{path}: line {lineno}: expected {n} numbers for {what}, got {words}")
    return vals


def read_asf(path: str | Path) -> ASF:
    path = Path(path)
    lines = _lines(path)
    section = ""
    bones: dict[str, _Bone] = {}
    parent: dict[str, str] = {}
    root_order: tuple[str, ...] = ("TX", "TY", "TZ", "RX", "RY", "RZ")
    root_axis = "XYZ"
    root_pos = np.zeros(3)
    root_ori = np.zeros(3)
    length_scale, degrees = 1.0, True
    bone: _Bone | None = None
    for lineno, line in lines:
        words = line.split()
        key = words[0].lower()
        if key.startswith(":"):
            section = key
            continue
        if section == ":units":
            if key == "length":
                length_scale = float(_floats(path, lineno, words[1:], 1, "length")[0])
            elif key == "angle":
                degrees = words[1].lower().startswith("deg")
        elif section == ":root":
            if key == "order":
                root_order = tuple(w.upper() for w in words[1:])
            elif key == "axis":
                root_axis = words[1].upper()
            elif key == "position":
                root_pos = _floats(path, lineno, words[1:], 3, "root position")
            elif key == "orientation":
                root_ori = _floats(path, lineno, words[1:], 3, "root orientation")
        elif section == ":bonedata":
            if key == "begin":
                bone = _Bone(name="")
            elif key == "end":
                if bone is None or not bone.name:
                    raise ASFError(f"{path}: line {lineno}: a bone without a name")
                bones[bone.name] = bone
                bone = None
            elif bone is not None:
                if key == "name":
                    bone.name = words[1]
                elif key == "direction":
                    bone.direction = _floats(path, lineno, words[1:], 3, "direction")
                elif key == "length":
                    bone.length = float(_floats(path, lineno, words[1:], 1, "length")[0])
                elif key == "axis":
                    bone.axis = _floats(path, lineno, words[1:], 3, "axis")
                    bone.axis_order = words[4].upper() if len(words) > 4 else "XYZ"
                elif key == "dof":
                    bone.dof = tuple(w.lower() for w in words[1:])
        elif section == ":hierarchy":
            if key in ("begin", "end"):
                continue
            for child in words[1:]:
                if child in parent:
                    raise ASFError(f"{path}: line {lineno}: bone {child!r} has two parents")
                parent[child] = words[0]
    if not bones:
        raise ASFError(f"{path}: no :bonedata (not an ASF skeleton?)")
    unknown = sorted(
        {b for b in parent if b not in bones} | {p for p in parent.values() if p != "root" and p not in bones}
    )
    if unknown:
        raise ASFError(f"{path}: :hierarchy names bones that :bonedata does not define: {unknown}")
    orphans = sorted(b for b in bones if b not in parent)
    if orphans:
        raise ASFError(f"{path}: bones {orphans} are not in the :hierarchy")
    for b in bones.values():
        bad = [d for d in b.dof if d not in ("rx", "ry", "rz")]
        if bad:
            raise ASFError(f"{path}: bone {b.name!r}: unsupported dof {bad} (rotations rx, ry, rz only)")
    return ASF(path, bones, parent, root_order, root_axis, root_pos, root_ori, length_scale, degrees)


def read_amc(path: str | Path, asf: ASF) -> dict[str, np.ndarray]:
    """Per bone (and ``root``) a (T, n_dof) array of the AMC values."""
    path = Path(path)
    lines = _lines(path)
    frames: list[dict[str, np.ndarray]] = []
    widths = {"root": len(asf.root_order), **{n: len(b.dof) for n, b in asf.bones.items()}}
    for lineno, line in lines:
        words = line.split()
        if words[0].startswith(":"):
            continue
        if len(words) == 1 and words[0].isdigit():
            if frames and int(words[0]) != len(frames) + 1:
                raise ASFError(f"{path}: line {lineno}: frame {words[0]} follows frame {len(frames)}")
            frames.append({})
            continue
        if not frames:
            raise ASFError(f"{path}: line {lineno}: values before the first frame number")
        name = words[0]
        if name not in widths:
            raise ASFError(f"{path}: line {lineno}: bone {name!r} is not in the skeleton {asf.path.name}")
        frames[-1][name] = _floats(path, lineno, words[1:], widths[name], f"bone {name!r}")
        if len(words) - 1 != widths[name]:
            raise ASFError(
                f"{path}: line {lineno}: bone {name!r} has {len(words) - 1} values, expected {widths[name]}"
            )
    if not frames:
        raise ASFError(f"{path}: no frames (zero-length clip)")
    out: dict[str, np.ndarray] = {}
    for name, w in widths.items():
        rows = [f.get(name) for f in frames]
        missing = [i + 1 for i, r in enumerate(rows) if r is None and w > 0]
        if missing:
            raise ASFError(f"{path}: frame {missing[0]} has no values for bone {name!r}")
        out[name] = np.array([r if r is not None else np.zeros(0) for r in rows], dtype=np.float64).reshape(
            len(rows), w
        )
    vals = np.concatenate([v for v in out.values() if v.size], axis=1)
    if not np.isfinite(vals).all():
        raise ASFError(f"{path}: NaN or Inf in frame {int(np.argwhere(~np.isfinite(vals))[0, 0]) + 1}")
    return out


def asf_articulated(
    asf: ASF, motion: dict[str, np.ndarray], amc_path: Path, fps: float = AMC_FPS
) -> Articulated:
    """Forward kinematics of an AMC motion on its ASF skeleton (module docstring)."""
    order: list[str] = ["root"]
    for name in order:  # breadth-first: parents before children
        order.extend(c for c, p in asf.parent.items() if p == name)
    missing = [b for b in asf.bones if b not in order]
    if missing:
        raise ASFError(f"{asf.path}: bones {missing} do not hang from the root")
    T = len(motion["root"])
    root_vals = motion["root"]
    trans = np.zeros((T, 3))
    rot_vals = np.zeros((T, 3))
    rot_axes = ""
    for i, ch in enumerate(asf.root_order):
        if ch.startswith("T"):
            trans[:, "XYZ".index(ch[1])] = root_vals[:, i]
        else:
            rot_vals[:, len(rot_axes)] = root_vals[:, i]
            rot_axes += ch[1]
    C_root = _euler(asf.root_orientation, asf.root_axis_order, asf.degrees)
    M_root = _euler(rot_vals[:, : len(rot_axes)], rot_axes, asf.degrees) if rot_axes else np.eye(3)
    L = {"root": C_root @ M_root @ C_root.T}
    start = {"root": trans + asf.root_position}
    end = {"root": start["root"]}
    frame = {"root": L["root"] @ C_root}
    rest_start, rest_end = {"root": asf.root_position.copy()}, {"root": asf.root_position.copy()}
    rest_frame = {"root": C_root}
    for name in order[1:]:
        b, p = asf.bones[name], asf.parent[name]
        C = _euler(b.axis, b.axis_order, asf.degrees)
        if b.dof:
            vals = motion[name]
            M = _euler(vals, "".join(d[1] for d in b.dof), asf.degrees)
        else:
            M = np.broadcast_to(np.eye(3), (T, 3, 3))
        L[name] = L[p] @ C @ M @ C.T
        start[name] = end[p]
        end[name] = start[name] + b.length * np.einsum("tij,j->ti", L[name], b.direction)
        frame[name] = L[name] @ C
        rest_start[name] = rest_end[p]
        rest_end[name] = rest_start[name] + b.length * b.direction
        rest_frame[name] = C
    names: list[str] = []
    parents: list[int] = []
    pos, rot, rest, rest_rot = [], [], [], []
    index: dict[str, int] = {}
    for name in order:
        index[name] = len(names)
        names.append(name)
        parents.append(-1 if name == "root" else index[asf.parent[name]])
        pos.append(start[name])
        rot.append(np.broadcast_to(frame[name], (T, 3, 3)))
        rest.append(rest_start[name])
        rest_rot.append(rest_frame[name])
    for name in order[1:]:  # tips of leaf bones
        if not any(p == name for p in asf.parent.values()):
            names.append(name + END_SITE_SUFFIX)
            parents.append(index[name])
            pos.append(end[name])
            rot.append(np.broadcast_to(frame[name], (T, 3, 3)))
            rest.append(rest_end[name])
            rest_rot.append(rest_frame[name])
    return Articulated(
        path=amc_path,
        names=tuple(names),
        parents=tuple(parents),
        rest=np.stack(rest),
        rest_rotations=np.stack(rest_rot),
        positions=np.stack(pos, 1),
        rotations=np.stack(rot, 1).copy(),
        fps=fps,
        format="asf",
        unit_m=asf.unit_m,
    )


def find_asf(amc: Path) -> Path:
    """The skeleton of an AMC file: ``<subject>.asf`` beside it (CMU: ``07_01.amc`` -> ``07.asf``), or the
    only ASF in its folder."""
    folder = amc.parent
    subject = amc.stem.split("_")[0]
    for cand in (folder / f"{subject}.asf", folder / f"{amc.stem}.asf"):
        if cand.is_file():
            return cand
    asfs = sorted(folder.glob("*.asf"))
    if len(asfs) == 1:
        return asfs[0]
    raise ASFError(
        f"{amc}: no skeleton file: expected {subject}.asf beside it"
        + (f" (found {len(asfs)} .asf files, none named so)" if asfs else "")
    )


def read_asf_amc(amc: str | Path, asf: str | Path | None = None, fps: float = AMC_FPS) -> Articulated:
    amc = Path(amc)
    skeleton = read_asf(asf if asf is not None else find_asf(amc))
    return asf_articulated(skeleton, read_amc(amc, skeleton), amc, fps)
