"""Pinhole intrinsics of a video: from ``fx,fy,cx,cy``, from a vertical field of view, or camera.json.

Pixel coordinates are OpenCV's (:mod:`egoego_lib.render.camera`): the centre of pixel (row r, column
c) is at ``(u, v) = (c, r)``, so a centred principal point is ``((W - 1) / 2, (H - 1) / 2)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from jaxtyping import Float

Array = np.ndarray


class IntrinsicsError(ValueError):
    """Missing or malformed intrinsics; the message says which flag or field to fix."""


@dataclass(frozen=True)
class Intrinsics:
    """A pinhole camera without distortion."""

    fx: float
    """Focal length along x, pixels."""
    fy: float
    """Focal length along y, pixels."""
    cx: float
    """Principal point x, pixels (OpenCV: pixel centres at integers)."""
    cy: float
    """Principal point y, pixels."""
    width: int
    """Image width, pixels."""
    height: int
    """Image height, pixels."""

    def __post_init__(self) -> None:
        if not (self.fx > 0 and self.fy > 0 and np.isfinite([self.fx, self.fy, self.cx, self.cy]).all()):
            raise IntrinsicsError(
                f"focal lengths must be positive and finite, got fx={self.fx}, fy={self.fy}"
            )
        if self.width < 2 or self.height < 2:
            raise IntrinsicsError(f"image size must be at least 2x2, got {self.width}x{self.height}")
        # The image covers [-0.5, W - 0.5] x [-0.5, H - 0.5] (pixel centres at integers). A principal point
        # outside it is a unit or order mistake (cx,cy given in another image size, or fx,fy,cx,cy swapped)
        # that SLAM would only report later as a generic failure.
        if not (-0.5 <= self.cx <= self.width - 0.5 and -0.5 <= self.cy <= self.height - 0.5):
            raise IntrinsicsError(
                f"principal point cx={self.cx:g}, cy={self.cy:g} is outside the {self.width}x{self.height} "
                "image: pass --intrinsics fx,fy,cx,cy in pixels of this video (the centre is about "
                f"{(self.width - 1) / 2:g},{(self.height - 1) / 2:g}), or --fov DEG"
            )

    @property
    def K(self) -> Float[Array, "3 3"]:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def fov_y_deg(self) -> float:
        return float(np.degrees(2.0 * np.arctan(self.height / (2.0 * self.fy))))

    def params(self) -> str:
        """``"fx,fy,cx,cy"``: COLMAP's PINHOLE parameter string (and the ``--intrinsics`` syntax)."""
        return ",".join(repr(float(v)) for v in (self.fx, self.fy, self.cx, self.cy))

    def resized(self, width: int, height: int) -> Intrinsics:
        """The intrinsics of the same camera after resizing the image to ``width`` x ``height``."""
        sx, sy = width / self.width, height / self.height
        return Intrinsics(
            self.fx * sx,
            self.fy * sy,
            (self.cx + 0.5) * sx - 0.5,
            (self.cy + 0.5) * sy - 0.5,
            int(width),
            int(height),
        )

    @classmethod
    def parse(cls, text: str, width: int, height: int) -> Intrinsics:
        """From ``"fx,fy,cx,cy"`` (pixels), as given to ``--intrinsics``."""
        try:
            values = [float(v) for v in text.replace(" ", "").split(",")]
        except ValueError:
            values = []
        if len(values) != 4:
            raise IntrinsicsError(f"--intrinsics must be four numbers 'fx,fy,cx,cy' in pixels, got {text!r}")
        return cls(*values, width=int(width), height=int(height))

    @classmethod
    def from_fov(cls, fov_y_deg: float, width: int, height: int) -> Intrinsics:
        """Square pixels, vertical field of view ``fov_y_deg``, principal point at the image centre."""
        if not 1.0 < fov_y_deg < 179.0:
            raise IntrinsicsError(
                f"--fov must be a vertical field of view in (1, 179) degrees, got {fov_y_deg}"
            )
        f = (height / 2.0) / np.tan(np.radians(fov_y_deg) / 2.0)
        return cls(f, f, (width - 1) / 2.0, (height - 1) / 2.0, int(width), int(height))

    @classmethod
    def from_camera_json(cls, data: dict[str, Any], source: str = "camera.json") -> Intrinsics:
        """From a sequence's camera.json (``fx``, ``fy``, ``cx``, ``cy``, ``width``, ``height``, or ``K``)."""
        try:
            w, h = int(data["width"]), int(data["height"])
            if all(k in data for k in ("fx", "fy", "cx", "cy")):
                return cls(float(data["fx"]), float(data["fy"]), float(data["cx"]), float(data["cy"]), w, h)
            K = np.asarray(data["K"], dtype=np.float64)
            return cls(K[0, 0], K[1, 1], K[0, 2], K[1, 2], w, h)
        except (KeyError, IndexError, TypeError, ValueError) as e:
            raise IntrinsicsError(
                f"{source}: needs width, height and fx, fy, cx, cy (or K); problem: {e!r}"
            ) from None


def resolve_intrinsics(
    width: int,
    height: int,
    intrinsics: str | None = None,
    fov: float | None = None,
    from_file: Intrinsics | None = None,
    source: str = "the input",
) -> Intrinsics:
    """Pick the intrinsics: ``--intrinsics`` over ``--fov`` over the file's; error if none."""
    if intrinsics is not None and fov is not None:
        raise IntrinsicsError("pass --intrinsics or --fov, not both")
    if intrinsics is not None:
        return Intrinsics.parse(intrinsics, width, height)
    if fov is not None:
        return Intrinsics.from_fov(fov, width, height)
    if from_file is not None:
        if (from_file.width, from_file.height) != (width, height):
            return from_file.resized(width, height)
        return from_file
    raise IntrinsicsError(
        f"{source} has no camera intrinsics: pass --intrinsics fx,fy,cx,cy (pixels) or --fov DEG "
        "(vertical field of view, principal point at the centre)"
    )
