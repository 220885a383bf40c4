"""Floor height and foot contacts (the HuMoR / official AMASS recipe, on joints)."""

from __future__ import annotations

import numpy as np
from jaxtyping import Float

from egoego_lib.conventions import (
    ANKLE_HEIGHT_THRESHOLD,
    LEFT_ANKLE,
    LEFT_TOE,
    RIGHT_ANKLE,
    RIGHT_TOE,
    TOE_HEIGHT_THRESHOLD,
)

STATIC_TOE_SPEED = 0.3
"""m/s; a toe slower than this counts as static (HuMoR: 0.005 m/frame at 60 fps)."""
CLUSTER_EPS = 0.005
"""Metres; 1-D DBSCAN radius on static toe heights (HuMoR)."""
CLUSTER_MIN_SECONDS = 0.25
"""A floor cluster needs static toe samples worth at least this long (HuMoR's terrain-cluster size);
smaller clusters are transient dips (a toe brushing low while swinging), not a floor."""
FLOOR_MARGIN = 0.01
"""Metres; the floor is put this far below the lowest static-toe cluster (HuMoR)."""


def _clusters_1d(values: np.ndarray, eps: float, min_samples: int) -> list[np.ndarray]:
    """Runs of sorted values with gaps <= eps and at least min_samples members (1-D DBSCAN)."""
    v = np.sort(values)
    breaks = np.flatnonzero(np.diff(v) > eps) + 1
    return [c for c in np.split(v, breaks) if len(c) >= min_samples]


def estimate_floor_height(joints: Float[np.ndarray, "T 22 3"], fps: float) -> float:
    """Floor z (metres) from static toes: the lowest cluster's median minus 1 cm.

    Falls back to the lowest toe height when no toe is ever static (e.g. a clip in mid-air).
    """
    toes = joints[:, [LEFT_TOE, RIGHT_TOE]]
    z = toes[..., 2]
    if len(joints) >= 2:
        speed = np.linalg.norm(np.diff(toes, axis=0), axis=-1) * fps
        static = z[:-1][speed < STATIC_TOE_SPEED]
        clusters = _clusters_1d(static, CLUSTER_EPS, max(3, int(np.ceil(CLUSTER_MIN_SECONDS * fps))))
        if clusters:
            return float(np.median(clusters[0]) - FLOOR_MARGIN)
    return float(z.min())


def foot_contacts(joints: Float[np.ndarray, "T 22 3"], floor_height: float = 0.0) -> np.ndarray:
    """(T, 4) bool: ankle/toe near the floor, joints 7, 10, 8, 11 (ankle < 8 cm, toe < 4 cm)."""
    h = joints[:, [LEFT_ANKLE, LEFT_TOE, RIGHT_ANKLE, RIGHT_TOE], 2] - floor_height
    thr = np.array(
        [ANKLE_HEIGHT_THRESHOLD, TOE_HEIGHT_THRESHOLD, ANKLE_HEIGHT_THRESHOLD, TOE_HEIGHT_THRESHOLD]
    )
    return h < thr
