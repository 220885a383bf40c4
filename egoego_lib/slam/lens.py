"""Lens models of real head-mounted cameras, and undistortion to the pinhole camera the rest of the pipeline
assumes.

Head-mounted cameras are usually wide or fisheye (GoPro, Aria). The pipeline (SLAM, the flow features'
rigid-motion fit, the scene page's camera pyramids) works with pinhole intrinsics, so a distorted video is
**undistorted once, on input** (:func:`undistort_input`): every frame is remapped to a pinhole image of the
same size whose intrinsics (``K_new``) keep the undistorted field of view (``balance`` 0: no black border;
1: the whole image, with black corners). SLAM and HeadNet's flow then see straight lines straight; the
summary records the lens and ``K_new``.

Models (OpenCV's, with COLMAP's names in brackets), given as ``MODEL:c1,c2,...``:

* ``pinhole`` (PINHOLE): no coefficients;
* ``opencv:k1,k2,p1,p2[,k3]`` (OPENCV / FULL_OPENCV's first terms): radial-tangential (Brown-Conrady);
* ``fisheye:k1,k2,k3,k4`` (OPENCV_FISHEYE): the equidistant (Kannala-Brandt) model of ``cv2.fisheye``.

:func:`distort_frames` does the opposite (a pinhole render -> what the lens would record), for tests and for
synthesizing distorted video with known intrinsics (``egoego synth --lens``: :func:`render_fov_for` says how
wide the pinhole render must be).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Literal

import numpy as np
from jaxtyping import Float, UInt8

from egoego_lib.slam.intrinsics import Intrinsics, IntrinsicsError

Array = np.ndarray
LensModel = Literal["pinhole", "opencv", "fisheye"]
_COUNTS: dict[str, tuple[int, ...]] = {"pinhole": (0,), "opencv": (4, 5), "fisheye": (4,)}


@dataclass(frozen=True)
class Lens:
    """A lens model and its distortion coefficients (module docstring)."""

    model: LensModel = "pinhole"
    coeffs: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if self.model not in _COUNTS:
            raise IntrinsicsError(f"lens model must be one of {', '.join(_COUNTS)}, got {self.model!r}")
        if len(self.coeffs) not in _COUNTS[self.model]:
            want = " or ".join(str(n) for n in _COUNTS[self.model])
            raise IntrinsicsError(
                f"a {self.model} lens takes {want} coefficients, got {len(self.coeffs)}: "
                "--lens opencv:k1,k2,p1,p2[,k3] or --lens fisheye:k1,k2,k3,k4"
            )
        if not np.isfinite(self.coeffs).all():
            raise IntrinsicsError(f"lens coefficients must be finite, got {self.coeffs}")

    @property
    def is_pinhole(self) -> bool:
        return self.model == "pinhole" or not any(self.coeffs)

    @property
    def D(self) -> Array:
        """OpenCV's distortion vector."""
        return np.asarray(self.coeffs, dtype=np.float64)

    def spec(self) -> str:
        """``MODEL:c1,...`` (what :meth:`parse` reads)."""
        return (
            self.model
            if not self.coeffs
            else f"{self.model}:" + ",".join(repr(float(c)) for c in self.coeffs)
        )

    @classmethod
    def parse(cls, text: str) -> Lens:
        """From ``--lens`` text: ``pinhole``, ``opencv:k1,k2,p1,p2[,k3]`` or ``fisheye:k1,k2,k3,k4``."""
        model, _, rest = text.strip().partition(":")
        try:
            coeffs = tuple(float(v) for v in rest.replace(" ", "").split(",")) if rest else ()
        except ValueError:
            raise IntrinsicsError(
                f"--lens must be MODEL:c1,c2,... with numbers (e.g. opencv:-0.28,0.07,0,0), got {text!r}"
            ) from None
        return cls(model.lower(), coeffs)  # type: ignore[arg-type]


def _grid(w: int, h: int) -> Array:
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    return np.stack([u, v], axis=-1).reshape(-1, 1, 2)


def _border(w: int, h: int, n: int) -> Array:
    """(4 n, 1, 2) pixels along the image border: top, bottom, left, right edges, ``n`` each."""
    t = np.linspace(0, 1, n)
    return np.concatenate(
        [
            np.stack([t * (w - 1), np.zeros(n)], 1),
            np.stack([t * (w - 1), np.full(n, h - 1.0)], 1),
            np.stack([np.zeros(n), t * (h - 1)], 1),
            np.stack([np.full(n, w - 1.0), t * (h - 1)], 1),
        ]
    ).reshape(-1, 1, 2)


def _undistort_points(px: Array, K: Intrinsics, lens: Lens) -> Array:
    """Distorted pixels (N, 1, 2) -> undistorted normalized coordinates (N, 2)."""
    import cv2

    if lens.model == "fisheye":
        return cv2.fisheye.undistortPoints(px, K.K, lens.D).reshape(-1, 2)
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)  # the default 5 iterations
    return cv2.undistortPoints(px, K.K, lens.D, None, None, None, criteria).reshape(-1, 2)


def _distort_normalized(xy: Array, K: Intrinsics, lens: Lens) -> Array:
    """Undistorted normalized coordinates (N, 2) -> distorted pixels (N, 2)."""
    import cv2

    pts = np.concatenate([xy, np.ones((len(xy), 1))], axis=1).reshape(-1, 1, 3)
    if lens.model == "fisheye":
        out, _ = cv2.fisheye.projectPoints(pts, np.zeros(3), np.zeros(3), K.K, lens.D)
    else:
        out, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), K.K, lens.D)
    return out.reshape(-1, 2)


def undistorted_intrinsics(K: Intrinsics, lens: Lens, balance: float = 0.0) -> Intrinsics:
    """Pinhole intrinsics of the same image size for the undistorted frames: the principal point at the
    centre and a focal length that maps the undistorted image's extent onto the frame (``balance`` 0: the
    largest centred rectangle inside the undistorted image, no black border; 1: all of it)."""
    if not 0.0 <= balance <= 1.0:
        raise IntrinsicsError(f"balance must be in [0, 1], got {balance}")
    if lens.is_pinhole:
        return K
    w, h = K.width, K.height
    # The image border, undistorted: its innermost (balance 0) or outermost (1) extent along each axis.
    n = 64
    border = _border(w, h, n)
    xy = _undistort_points(border, K, lens).reshape(4, n, 2)
    inner = np.array([xy[2, :, 0].max(), xy[0, :, 1].max(), xy[3, :, 0].min(), xy[1, :, 1].min()])
    outer = np.array([xy[2, :, 0].min(), xy[0, :, 1].min(), xy[3, :, 0].max(), xy[1, :, 1].max()])
    x0, y0, x1, y1 = (1 - balance) * inner + balance * outer
    half_x = min(-x0, x1)
    half_y = min(-y0, y1)
    if not (half_x > 0 and half_y > 0):
        raise IntrinsicsError(
            f"the {lens.spec()} lens leaves no image after undistortion: check the coefficients"
        )
    f = min((w / 2.0) / half_x, (h / 2.0) / half_y)  # square pixels
    return Intrinsics(f, f, (w - 1) / 2.0, (h - 1) / 2.0, w, h)


def undistort_maps(K: Intrinsics, lens: Lens, K_new: Intrinsics) -> tuple[Array, Array]:
    """``cv2.remap`` maps: for each pixel of the undistorted (``K_new``) image, where to sample the video."""
    w, h = K_new.width, K_new.height
    px = _grid(w, h).reshape(-1, 2)
    xy = (px - [K_new.cx, K_new.cy]) / [K_new.fx, K_new.fy]
    src = _distort_normalized(xy, K, lens).reshape(h, w, 2).astype(np.float32)
    return src[..., 0], src[..., 1]


def undistort_frames(
    frames: UInt8[Array, "T H W 3"], K: Intrinsics, lens: Lens, balance: float = 0.0
) -> tuple[UInt8[Array, "T H W 3"], Intrinsics]:
    """Remap every frame to the pinhole camera :func:`undistorted_intrinsics` gives; returns it too."""
    import cv2

    if lens.is_pinhole:
        return frames, K
    K_new = undistorted_intrinsics(K, lens, balance)
    mx, my = undistort_maps(K, lens, K_new)
    out = np.empty_like(frames)
    for i, f in enumerate(frames):
        out[i] = cv2.remap(f, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
    return out, K_new


def render_fov_for(K: Intrinsics, lens: Lens, margin: float = 1.02) -> float:
    """Field of view (degrees) of a square, centred pinhole render that holds every ray a ``lens`` camera
    with intrinsics ``K`` records (the undistorted image border's outermost extent, times ``margin``)."""
    if lens.is_pinhole:
        return max(K.fov_y_deg, float(np.degrees(2.0 * np.arctan(K.width / (2.0 * K.fx)))))
    border = _border(K.width, K.height, 64)
    xy = _undistort_points(border, K, lens)
    half = float(np.abs(xy).max()) * margin
    fov = float(np.degrees(2.0 * np.arctan(half)))
    # rays at or past 90 degrees from the axis have no pinhole image: the undistortion does not come back
    back = _distort_normalized(xy, K, lens)
    if not (np.isfinite(fov) and fov < 170.0 and np.abs(back - border.reshape(-1, 2)).max() < 0.5):
        raise IntrinsicsError(
            f"the {lens.spec()} lens is too wide for one pinhole render: its image border has rays at or "
            "past 90 degrees from the axis, or more than 170 degrees across; use a narrower fov or smaller "
            "coefficients"
        )
    return fov


@functools.lru_cache(maxsize=8)
def distortion_maps(K_render: Intrinsics, K: Intrinsics, lens: Lens) -> tuple[Array, Array]:
    """``cv2.remap`` maps: for each pixel of the ``lens`` camera (intrinsics ``K``), where to sample a pinhole
    render with ``K_render`` (the inverse of :func:`undistort_maps`). Computed once per cameras and lens
    (read-only arrays; a dataset's sequences all share them)."""
    w, h = K.width, K.height
    xy = _undistort_points(_grid(w, h), K, lens)
    src = (xy * [K_render.fx, K_render.fy] + [K_render.cx, K_render.cy]).reshape(h, w, 2).astype(np.float32)
    mx, my = np.ascontiguousarray(src[..., 0]), np.ascontiguousarray(src[..., 1])
    mx.setflags(write=False)
    my.setflags(write=False)
    return mx, my


def distort_frames(
    frames: UInt8[Array, "T H W 3"],
    K_render: Intrinsics,
    K: Intrinsics,
    lens: Lens,
) -> UInt8[Array, "T H W 3"]:
    """What a ``lens`` camera with intrinsics ``K`` records, from pinhole renders with ``K_render`` (render
    wide enough that every distorted pixel's ray is inside the render: :func:`render_fov_for`; the maps
    are :func:`distortion_maps`, cached)."""
    import cv2

    mx, my = distortion_maps(K_render, K, lens)
    out = np.empty((len(frames), K.height, K.width, 3), np.uint8)
    for i, f in enumerate(frames):
        out[i] = cv2.remap(f, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
    return out


def distort_depth(depth: Float[Array, "T H W"], maps: tuple[Array, Array]) -> Float[Array, "T H W"]:
    """Depth maps through the same lens as :func:`distort_frames` (nearest sample: depth is not blended
    across edges)."""
    import cv2

    mx, my = maps
    out = np.empty((len(depth), *mx.shape), np.float32)
    for i, d in enumerate(depth):
        out[i] = cv2.remap(
            np.asarray(d, np.float32), mx, my, cv2.INTER_NEAREST, borderMode=cv2.BORDER_REFLECT
        )
    return out


def with_lens_note(K: Intrinsics, lens: Lens, K_new: Intrinsics) -> str:
    """One line for summaries and warnings."""
    return (
        f"{lens.spec()} lens undistorted on input: fx {K.fx:.1f} -> {K_new.fx:.1f} px "
        f"(vertical FOV {K_new.fov_y_deg:.1f} deg after undistortion)"
    )


__all__ = [
    "Lens",
    "distort_depth",
    "distort_frames",
    "distortion_maps",
    "render_fov_for",
    "undistort_frames",
    "undistort_maps",
    "undistorted_intrinsics",
    "with_lens_note",
]
