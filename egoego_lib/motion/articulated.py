"""An articulated motion in its source's own terms: joint names, a hierarchy, and per-frame global joint
positions and rotations in the file's axes and units. BVH and ASF/AMC readers both produce one, so that
recognising the skeleton (:mod:`egoego_lib.motion.skeleton_map`), finding units and axes and mapping onto
the SMPL joints (:mod:`egoego_lib.motion.bvh_dialects`) is written once for every format.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
from jaxtyping import Float

Array = np.ndarray
END_SITE_SUFFIX = " End Site"
"""End sites (bone tips without a joint of their own) are joints named ``"<parent> End Site"``."""


@dataclass(frozen=True, eq=False)
class Articulated:
    """A source skeleton and its motion, file axes and units."""

    path: Path
    names: tuple[str, ...]
    parents: tuple[int, ...]
    """Parent index per joint (-1 for the root); parents come before their children."""
    rest: Float[Array, "J 3"]
    """Joint positions with every rotation at zero (the file's zero pose; not always a T-pose)."""
    rest_rotations: Float[Array, "J 3 3"]
    """Global joint rotations in the zero pose (identity for BVH; ASF bones carry their axis)."""
    positions: Float[Array, "T J 3"]
    """Global joint positions per frame."""
    rotations: Float[Array, "T J 3 3"]
    """Global joint rotations per frame (``v_file = R @ v_joint``)."""
    fps: float
    format: str
    """``bvh`` or ``asf``."""
    unit_m: float | None = None
    """Metres per file unit when the file declares it (ASF); None: detect from the body's size."""

    def __post_init__(self) -> None:
        J = len(self.names)
        T = self.positions.shape[0]
        assert len(self.parents) == J and self.rest.shape == (J, 3), (J, self.rest.shape)
        assert self.positions.shape == (T, J, 3) and self.rotations.shape == (T, J, 3, 3)
        assert all(p < j for j, p in enumerate(self.parents)), "parents must come before children"

    @property
    def num_frames(self) -> int:
        return int(self.positions.shape[0])

    def index(self, name: str) -> int:
        return self.names.index(name)

    @cached_property
    def children(self) -> tuple[tuple[int, ...], ...]:
        kids: list[list[int]] = [[] for _ in self.names]
        for j, p in enumerate(self.parents):
            if p >= 0:
                kids[p].append(j)
        return tuple(tuple(k) for k in kids)

    def ancestors(self, j: int) -> list[int]:
        """``j`` and its ancestors up to the root, ``j`` first."""
        out = [j]
        while self.parents[out[-1]] >= 0:
            out.append(self.parents[out[-1]])
        return out

    def chain(self, a: int, b: int) -> list[int]:
        """Joints from ancestor ``a`` down to ``b`` (both included). Raises if ``a`` is not above ``b``."""
        up = self.ancestors(b)
        if a not in up:
            raise ValueError(f"{self.names[a]!r} is not an ancestor of {self.names[b]!r}")
        return up[: up.index(a) + 1][::-1]

    def lowest_common_ancestor(self, joints: list[int]) -> int:
        common = set(self.ancestors(joints[0]))
        for j in joints[1:]:
            common &= set(self.ancestors(j))
        return max(common)  # parents come first, so the deepest common ancestor has the largest index

    def bone_length(self, a: int, b: int) -> float:
        """Median distance between two joints over the frames (the zero pose can be degenerate)."""
        return float(np.median(np.linalg.norm(self.positions[:, a] - self.positions[:, b], axis=-1)))

    def chain_length(self, joints: list[int]) -> float:
        return sum(self.bone_length(a, b) for a, b in itertools.pairwise(joints))
