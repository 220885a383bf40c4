"""Floor height and foot contacts.

The floor is the **lowest sustained contact level**: every joint that rests on something (speed under
:data:`STATIC_SPEED`) proposes a floor at its height minus its clearance (the toe's is HuMoR's 1 cm, the
official AMASS recipe's convention). The feet's floor is the lowest height band (:data:`BAND` wide) that
holds static toe proposals worth :data:`MIN_SECONDS`; the rest of the body (knees, hands,
pelvis, back, head) decides only where it rests clearly lower than the feet (lying with the feet up). A
toe dipping below the floor for a few frames, a jump, a flip or a handstand do not move the floor, and
lying on the ground does not lift it. Capture floors that are tilted by a degree or two (seen in CMU
takes) are levelled first (:func:`floor_tilt`).
"""

from __future__ import annotations

import numpy as np
from jaxtyping import Float

from egoego_lib.conventions import (
    ANKLE_HEIGHT_THRESHOLD,
    JOINT_INDEX,
    LEFT_ANKLE,
    LEFT_TOE,
    RIGHT_ANKLE,
    RIGHT_TOE,
    TOE_HEIGHT_THRESHOLD,
)

STATIC_SPEED = 0.3
"""m/s; a joint slower than this is resting (HuMoR's static toe: 0.005 m/frame at 60 fps)."""
BAND = 0.02
"""Metres; width of the height band that counts as one contact level."""
MIN_SECONDS = 0.25
"""A contact level needs static proposals worth this long (HuMoR's terrain-cluster size); less is a
transient dip, not a floor."""
FLOOR_MARGIN = 0.01
"""Metres; a static toe sits this far above the floor (HuMoR / the official AMASS recipe)."""
CLEARANCE_M: dict[str, float] = {
    "left_foot": FLOOR_MARGIN,
    "right_foot": FLOOR_MARGIN,
    "left_ankle": 0.06,
    "right_ankle": 0.06,
    "left_knee": 0.03,
    "right_knee": 0.03,
    "left_wrist": 0.01,
    "right_wrist": 0.01,
    "left_elbow": 0.02,
    "right_elbow": 0.02,
    "pelvis": 0.05,
    "spine1": 0.05,
    "spine2": 0.05,
    "spine3": 0.05,
    "head": 0.05,
}
"""Height of a joint above the floor when it rests on it, as far as this module assumes it (the
canonical body's ankle sits 5.6 cm above its toe; the others are lower bounds, so that they pull the
floor down only when they are really lower than the feet)."""


FOOT_JOINTS_FLOOR = ("left_foot", "right_foot")
"""The feet's level comes from the toes (HuMoR); ankles sit at different heights in different rigs."""
LYING_MARGIN = 0.03
"""Metres; the rest of the body decides the floor only when it rests this far below the feet's level."""


def _proposals(joints: Float[np.ndarray, "T 22 3"], names) -> Float[np.ndarray, "T K"]:
    idx = [JOINT_INDEX[n] for n in names]
    return joints[:, idx, 2] - np.array([CLEARANCE_M[n] for n in names])


def floor_candidates(
    joints: Float[np.ndarray, "T 22 3"], fps: float, names=tuple(CLEARANCE_M)
) -> tuple[Float[np.ndarray, " N"], np.ndarray]:
    """Floor heights proposed by resting joints (of ``names``) and the frame of each proposal."""
    idx = [JOINT_INDEX[n] for n in names]
    z = _proposals(joints, names)
    if len(joints) < 2:
        return z.ravel(), np.repeat(np.arange(len(joints)), len(idx))
    speed = np.linalg.norm(np.diff(joints[:, idx], axis=0), axis=-1) * fps
    speed = np.concatenate([speed, speed[-1:]], 0)
    static = speed < STATIC_SPEED
    frames = np.broadcast_to(np.arange(len(joints))[:, None], static.shape)
    return z[static], frames[static]


def _lowest_band(heights: np.ndarray, frames: np.ndarray, need: int) -> float | None:
    """Median of the lowest :data:`BAND`-wide band holding proposals of ``need`` distinct frames."""
    order = np.argsort(heights)
    h, f = heights[order], frames[order]
    hi = np.searchsorted(h, h + BAND, side="right")
    for i in range(len(h)):
        if hi[i] - i >= need and len(np.unique(f[i : hi[i]])) >= need:
            return float(np.median(h[i : hi[i]]))
    return None


def estimate_floor_height(joints: Float[np.ndarray, "T 22 3"], fps: float) -> float:
    """Floor z (metres), module docstring: the feet's lowest sustained contact level (static toes, a band with contacts worth :data:`MIN_SECONDS` or 10 % of a short clip's frames; without one,
    e.g. a sprint or a clip in mid-air, the 5th percentile of the lowest foot proposal per frame); the
    rest of the body's level instead where it rests :data:`LYING_MARGIN` lower (lying with the feet up)."""
    need = max(3, min(int(np.ceil(MIN_SECONDS * fps)), int(np.ceil(0.1 * len(joints)))))
    feet = _lowest_band(*floor_candidates(joints, fps, FOOT_JOINTS_FLOOR), need)
    if feet is None:
        feet = float(np.percentile(_proposals(joints, FOOT_JOINTS_FLOOR).min(1), 5))
    others = tuple(n for n in CLEARANCE_M if n not in FOOT_JOINTS_FLOOR and "ankle" not in n)
    body = _lowest_band(*floor_candidates(joints, fps, others), need)
    return body if body is not None and body < feet - LYING_MARGIN else feet


def foot_contacts(joints: Float[np.ndarray, "T 22 3"], floor_height: float = 0.0) -> np.ndarray:
    """(T, 4) bool: ankle/toe near the floor, joints 7, 10, 8, 11 (ankle < 8 cm, toe < 4 cm)."""
    h = joints[:, [LEFT_ANKLE, LEFT_TOE, RIGHT_ANKLE, RIGHT_TOE], 2] - floor_height
    thr = np.array(
        [ANKLE_HEIGHT_THRESHOLD, TOE_HEIGHT_THRESHOLD, ANKLE_HEIGHT_THRESHOLD, TOE_HEIGHT_THRESHOLD]
    )
    return h < thr


TILT_CELL_M = 0.5
"""Metres; the floor's height is estimated per horizontal cell of this size to fit its slope."""
MIN_TILT_SPAN_M = 1.5
"""A slope is only fitted from contacts spread over at least this distance."""
MIN_TILT_DEG = 0.5
MAX_TILT_DEG = 2.5
"""Slopes under MIN_TILT_DEG are left alone; over MAX_TILT_DEG (real capture floors seen here tilt by up
to ~1.5 degrees) they are not a tilted capture floor but
terrain (stairs, a ramp) and are left alone too."""


def floor_tilt(joints: Float[np.ndarray, "T 22 3"], fps: float) -> tuple[Float[np.ndarray, "3"], float]:
    """The floor's unit normal and its tilt from vertical (degrees), from the lowest sustained contact
    level in each :data:`TILT_CELL_M` cell the body rests in (a least-squares plane through those local
    floors, weighted by their contact counts). ``([0, 0, 1], 0.0)`` when the contacts do not span
    :data:`MIN_TILT_SPAN_M`."""
    up = np.array([0.0, 0.0, 1.0])
    idx = [JOINT_INDEX[n] for n in CLEARANCE_M]
    if len(joints) < 3:
        return up, 0.0
    z = _proposals(joints, tuple(CLEARANCE_M))
    speed = np.linalg.norm(np.diff(joints[:, idx], axis=0), axis=-1) * fps
    static = np.concatenate([speed, speed[-1:]], 0) < STATIC_SPEED
    xy = joints[:, idx, :2][static]
    h = z[static]
    if len(h) < 10:
        return up, 0.0
    cells: dict[tuple[int, int], list[int]] = {}
    for i, key in enumerate(map(tuple, np.floor(xy / TILT_CELL_M).astype(int))):
        cells.setdefault(key, []).append(i)
    pts, wts = [], []
    for members in cells.values():
        if len(members) < 3:
            continue
        hh = np.sort(h[members])
        hi = np.searchsorted(hh, hh + BAND, side="right")
        k = int(np.argmax(hi - np.arange(len(hh)) >= 3)) if (hi - np.arange(len(hh)) >= 3).any() else 0
        band = hh[k : hi[k]]
        pts.append([*xy[members].mean(0), float(np.median(band))])
        wts.append(len(band))
    if len(pts) < 3:
        return up, 0.0
    P, w0 = np.asarray(pts), np.asarray(wts, dtype=np.float64)
    # Slopes only along directions the contacts span: a walk along a line says nothing about the
    # floor's slope across it.
    centre = np.average(P[:, :2], axis=0, weights=w0)
    _, _, Vt = np.linalg.svd((P[:, :2] - centre) * w0[:, None] ** 0.5, full_matrices=False)
    uv = (P[:, :2] - centre) @ Vt.T
    spans = uv.max(0) - uv.min(0)
    keep = [k for k in range(2) if spans[k] >= MIN_TILT_SPAN_M]
    if not keep:
        return up, 0.0
    A = np.concatenate([uv[:, keep], np.ones((len(P), 1))], 1)
    w = w0.copy()
    for _ in range(3):  # reweighted: cells off the plane (a step, a bad local floor) count less
        coef, *_ = np.linalg.lstsq(A * w[:, None] ** 0.5, P[:, 2] * w**0.5, rcond=None)
        res = np.abs(A @ coef - P[:, 2])
        w = w0 / (1.0 + (res / 0.02) ** 2)
    grad_uv = np.zeros(2)
    grad_uv[keep] = coef[: len(keep)]
    grad = Vt.T @ grad_uv  # dz/dx, dz/dy
    n = np.array([-grad[0], -grad[1], 1.0])
    n /= np.linalg.norm(n)
    return n, float(np.degrees(np.arccos(np.clip(n[2], -1.0, 1.0))))
