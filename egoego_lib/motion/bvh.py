"""A strict BVH reader and forward kinematics in the file's own axes and units.

Errors name the file and the line: a truncated file, a malformed hierarchy, a channel count that does
not match the frame lines, NaN/Inf values. Angles are degrees in the file; channels are applied in
the listed order as intrinsic rotations (``Zrotation Yrotation Xrotation`` -> Rz @ Ry @ Rx).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from egoego_lib.geometry.rotations import euler_to_matrix
from egoego_lib.motion.articulated import END_SITE_SUFFIX, Articulated
from egoego_lib.motion.clip import ClipError

_ROT = {"Xrotation": "X", "Yrotation": "Y", "Zrotation": "Z"}
_POS = {"Xposition": 0, "Yposition": 1, "Zposition": 2}


class BVHError(ClipError):
    """A malformed BVH file."""


@dataclass(frozen=True, eq=False)
class BVH:
    """A parsed BVH file. End sites are joints too, named ``"<parent> End Site"``, with no channels."""

    path: Path
    names: tuple[str, ...]
    parents: tuple[int, ...]
    offsets: np.ndarray
    """(J, 3) rest offsets from the parent, file units."""
    channels: tuple[tuple[str, ...], ...]
    frame_time: float
    motion: np.ndarray
    """(T, C) channel values, file units and degrees."""

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    @property
    def num_frames(self) -> int:
        return int(self.motion.shape[0])

    def index(self, name: str) -> int:
        return self.names.index(name)

    def rest_positions(self) -> np.ndarray:
        """(J, 3) joint positions with every rotation at zero, file units and axes."""
        pos = np.zeros((len(self.names), 3))
        for j, p in enumerate(self.parents):
            pos[j] = self.offsets[j] if p < 0 else pos[p] + self.offsets[j]
        return pos

    def forward_kinematics(self) -> tuple[np.ndarray, np.ndarray]:
        """Global joint positions (T, J, 3) in file units and global rotations (T, J, 3, 3)."""
        T, J = self.num_frames, len(self.names)
        pos = np.zeros((T, J, 3))
        rot = np.zeros((T, J, 3, 3))
        col = 0
        for j, (p, chans) in enumerate(zip(self.parents, self.channels, strict=True)):
            values = self.motion[:, col : col + len(chans)]
            col += len(chans)
            local_t = np.broadcast_to(self.offsets[j], (T, 3)).copy()
            rot_axes = "".join(_ROT[c] for c in chans if c in _ROT)
            rot_cols = [i for i, c in enumerate(chans) if c in _ROT]
            pos_cols = [(i, _POS[c]) for i, c in enumerate(chans) if c in _POS]
            if pos_cols:
                # The root's position channels add to its OFFSET (CMU files have a zero root offset; the
                # Reallusion CC rig keeps the hip height there); other joints' replace it, as exporters
                # that write six channels per joint repeat the offset in them.
                for i, axis in pos_cols:
                    local_t[:, axis] = values[:, i] + (self.offsets[j, axis] if p < 0 else 0.0)
            local_R = (
                euler_to_matrix(rot_axes, np.deg2rad(values[:, rot_cols]))
                if rot_axes
                else np.broadcast_to(np.eye(3), (T, 3, 3))
            )
            if p < 0:
                pos[:, j], rot[:, j] = local_t, local_R
            else:
                pos[:, j] = pos[:, p] + np.einsum("tij,tj->ti", rot[:, p], local_t)
                rot[:, j] = rot[:, p] @ local_R
        return pos, rot

    def articulated(self) -> Articulated:
        """The skeleton and its motion by forward kinematics, file axes and units."""
        pos, rot = self.forward_kinematics()
        J = len(self.names)
        return Articulated(
            path=self.path,
            names=self.names,
            parents=self.parents,
            rest=self.rest_positions(),
            rest_rotations=np.broadcast_to(np.eye(3), (J, 3, 3)).copy(),
            positions=pos,
            rotations=rot,
            fps=self.fps,
            format="bvh",
        )


class _Tokens:
    def __init__(self, path: Path, text: str):
        self.path = path
        self.items: list[tuple[str, int]] = []
        for lineno, line in enumerate(text.splitlines(), 1):
            self.items.extend((tok, lineno) for tok in line.split())
        self.i = 0

    def error(self, msg: str) -> BVHError:
        line = self.items[min(self.i, len(self.items) - 1)][1] if self.items else 0
        return BVHError(f"{self.path}: line {line}: {msg}")

    def next(self, what: str) -> str:
        if self.i >= len(self.items):
            raise BVHError(f"{self.path}: unexpected end of file while reading {what} (truncated?)")
        tok = self.items[self.i][0]
        self.i += 1
        return tok

    def expect(self, word: str) -> None:
        tok = self.next(repr(word))
        if tok != word:
            self.i -= 1
            raise self.error(f"expected {word!r}, found {tok!r}")

    def number(self, what: str) -> float:
        tok = self.next(what)
        try:
            return float(tok)
        except ValueError:
            self.i -= 1
            raise self.error(f"expected a number for {what}, found {tok!r}") from None


def read_bvh(path: str | Path) -> BVH:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8", errors="strict")
    except (OSError, UnicodeDecodeError) as e:
        raise BVHError(f"{path}: unreadable ({e.__class__.__name__}: {e})") from e
    tk = _Tokens(path, text)
    if not tk.items or tk.items[0][0] != "HIERARCHY":
        raise BVHError(f"{path}: not a BVH file (no HIERARCHY header)")
    tk.next("HIERARCHY")
    names: list[str] = []
    parents: list[int] = []
    offsets: list[tuple[float, float, float]] = []
    channels: list[tuple[str, ...]] = []

    def joint(parent: int, kind: str) -> None:
        if kind == "End":
            tk.expect("Site")
            name = names[parent] + END_SITE_SUFFIX
        else:
            name = tk.next("joint name")
            if name in names:
                raise tk.error(f"duplicate joint name {name!r}")
        tk.expect("{")
        tk.expect("OFFSET")
        off = (tk.number("OFFSET x"), tk.number("OFFSET y"), tk.number("OFFSET z"))
        chans: tuple[str, ...] = ()
        if kind != "End":
            tk.expect("CHANNELS")
            n = tk.number("channel count")
            if n != int(n) or not 0 <= n <= 6:
                raise tk.error(f"bad channel count {n}")
            chans = tuple(tk.next("channel") for _ in range(int(n)))
            bad = [c for c in chans if c not in _ROT and c not in _POS]
            if bad:
                raise tk.error(f"unknown channel {bad[0]!r} in joint {name!r}")
        me = len(names)
        names.append(name)
        parents.append(parent)
        offsets.append(off)
        channels.append(chans)
        while True:
            tok = tk.next("'}' or a child joint")
            if tok == "}":
                return
            if tok in ("JOINT", "End"):
                if kind == "End":
                    raise tk.error("an End Site cannot have children")
                joint(me, tok)
            else:
                tk.i -= 1
                raise tk.error(f"expected JOINT, End Site or '}}', found {tok!r}")

    tk.expect("ROOT")
    joint(-1, "ROOT")
    if tk.next("MOTION") != "MOTION":
        tk.i -= 1
        raise tk.error("expected MOTION after the hierarchy (only one ROOT is supported)")
    tk.expect("Frames:")
    n_frames = tk.number("Frames")
    tk.expect("Frame")
    tk.expect("Time:")
    frame_time = tk.number("Frame Time")
    if n_frames != int(n_frames) or n_frames < 1:
        raise BVHError(f"{path}: Frames must be a positive integer, got {n_frames:g} (zero-length clip)")
    if not np.isfinite(frame_time) or frame_time <= 0:
        raise BVHError(f"{path}: Frame Time must be positive, got {frame_time}")
    n_chan = sum(len(c) for c in channels)
    motion = _motion_lines(path, tk.items[tk.i :], int(n_frames), n_chan)
    return BVH(
        path=path,
        names=tuple(names),
        parents=tuple(parents),
        offsets=np.array(offsets, dtype=np.float64),
        channels=tuple(channels),
        frame_time=frame_time,
        motion=motion,
    )


def _motion_lines(path: Path, items: list[tuple[str, int]], n_frames: int, n_chan: int) -> np.ndarray:
    """(n_frames, n_chan) values, one frame per line, each line checked on its own.

    Reading MOTION as one stream of numbers would let a line 3 values short and a later line 3 values
    long cancel out and import silently with a joint moved; so every line must hold exactly ``n_chan``
    values and an error names the line.
    """
    lines: list[tuple[int, list[str]]] = []
    for tok, lineno in items:
        if lines and lines[-1][0] == lineno:
            lines[-1][1].append(tok)
        else:
            lines.append((lineno, [tok]))
    rows: list[list[float]] = []
    for k, (lineno, toks) in enumerate(lines):
        if k >= n_frames:
            bad = [ln for ln, t in lines[k:] if len(t) != n_chan]
            if bad:
                raise BVHError(
                    f"{path}: line {bad[0]}: {len(lines) - n_frames} line(s) after the {n_frames} declared frames, "
                    f"not all with {n_chan} values: remove them or fix the Frames: count"
                )
            # Some exporters write a frame more than they declare (assimp's Boxing_Toes.bvh); keep the
            # declared ones.
            warnings.warn(
                f"{path}: {len(lines) - n_frames} frame(s) beyond the declared {n_frames} were ignored",
                stacklevel=3,
            )
            break
        if len(toks) != n_chan:
            if k == len(lines) - 1 and len(toks) < n_chan:
                raise BVHError(
                    f"{path}: truncated: line {lineno} (frame {k}) has {len(toks)} of {n_chan} values and the header "
                    f"declares {n_frames} frames: re-export the file"
                )
            raise BVHError(
                f"{path}: line {lineno}: frame {k} has {len(toks)} values, expected {n_chan} (one per channel, one "
                "frame per line): the line is corrupt; re-export the file"
            )
        try:
            row = [float(t) for t in toks]
        except ValueError:
            bad_tok = next(t for t in toks if not _is_float(t))
            raise BVHError(f"{path}: line {lineno}: non-numeric value {bad_tok!r} in frame {k}") from None
        if not all(np.isfinite(row)):
            raise BVHError(f"{path}: line {lineno}: NaN or Inf in frame {k}")
        rows.append(row)
    if len(rows) < n_frames:
        raise BVHError(
            f"{path}: truncated: header declares {n_frames} frames of {n_chan} channels, found {len(rows)} frame "
            "lines: re-export the file or fix the Frames: count"
        )
    return np.array(rows, dtype=np.float64).reshape(n_frames, n_chan)


def _is_float(tok: str) -> bool:
    try:
        float(tok)
    except ValueError:
        return False
    return True
