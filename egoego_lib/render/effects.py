"""What a head-mounted camera records beyond a clean render: motion blur, auto-exposure, sensor noise.

A rendered frame is a pinhole photograph taken in no time with a perfect sensor. A head-mounted camera
at 30 fps is not: its shutter stays open for several milliseconds while the head turns (motion blur),
its auto-exposure follows the brightness of what it looks at with a lag (frames too dark or too bright
after a turn towards a bright wall or a dark corner), and its small sensor adds photon and read noise
that the gain amplifies. Video compression comes on top (``SynthConfig.crf``).

:func:`render_with_effects` applies, per frame and in linear light:

1. **motion blur**: the mean of ``subframes`` renders at camera poses spread over the exposure
   ``[t - exposure, t]`` (poses interpolated between frames: linear in position, spherical in rotation);
   depth is the sharp render at ``t`` (the ground truth stays exact);
2. **auto-exposure**: gain ``g_t = g_{t-1} + a (g*_t - g_{t-1})`` towards ``g*_t = target / mean
   luminance``, ``a = 1 - exp(-dt / ae_time_s)``, clipped to ``[1 / ae_max_gain, ae_max_gain]``, starting
   converged; the image is multiplied by ``g_t`` and clipped (saturation);
3. **sensor noise**: Gaussian with variance ``read_noise² + shot_noise · signal`` (Poisson-Gaussian, in
   linear units of full scale) added after the gain, from the sequence's own random stream.

``CameraEffects.clean()`` switches everything off (the renderer's frames unchanged); the defaults are an
indoor head-mounted camera (1/60 s shutter, a 0.4 s exposure loop, a phone-class sensor).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from jaxtyping import Float, UInt8

from egoego_lib.geometry.rotations import relative_angle
from egoego_lib.geometry.transforms import make_transform
from egoego_lib.motion.resample import resample_linear, resample_rotations

Array = np.ndarray


@dataclass(frozen=True)
class CameraEffects:
    """A head-mounted camera's imperfections (module docstring); each one switches off on its own."""

    exposure_ms: float = 16.0
    """Shutter time (motion blur); 0 = sharp frames. 1/60 s, an indoor egocentric camera at 30 fps."""
    subframes: int = 4
    """Renders averaged over the exposure (>= 2 when ``exposure_ms`` > 0)."""
    auto_exposure: bool = True
    """Gain follows the mean brightness with a lag (over- and under-exposed frames after a change)."""
    ae_target: float = 0.2
    """Mean linear luminance the exposure loop aims at."""
    ae_time_s: float = 0.4
    """Time constant of the exposure loop."""
    ae_max_gain: float = 4.0
    """The gain stays in [1 / ae_max_gain, ae_max_gain]."""
    read_noise: float = 0.01
    """Read-noise standard deviation, linear units of full scale; 0 = off (with ``shot_noise``)."""
    shot_noise: float = 0.003
    """Photon noise: variance ``shot_noise · signal``."""

    def __post_init__(self) -> None:
        if self.exposure_ms < 0:
            raise ValueError(f"exposure_ms must be >= 0, got {self.exposure_ms}")
        if self.exposure_ms > 0 and self.subframes < 2:
            raise ValueError(f"subframes must be >= 2 for motion blur, got {self.subframes}")
        if not 0 < self.ae_target < 1:
            raise ValueError(f"ae_target must be in (0, 1), got {self.ae_target}")
        if self.ae_time_s <= 0:
            raise ValueError(f"ae_time_s must be > 0, got {self.ae_time_s}")
        if self.ae_max_gain < 1:
            raise ValueError(f"ae_max_gain must be >= 1, got {self.ae_max_gain}")
        if self.read_noise < 0 or self.shot_noise < 0:
            raise ValueError(f"noise must be >= 0, got read {self.read_noise}, shot {self.shot_noise}")

    @classmethod
    def clean(cls) -> CameraEffects:
        """No effect at all: the renderer's frames as they are."""
        return cls(exposure_ms=0.0, auto_exposure=False, read_noise=0.0, shot_noise=0.0)

    @property
    def blur(self) -> bool:
        return self.exposure_ms > 0

    @property
    def noise(self) -> bool:
        return self.read_noise > 0 or self.shot_noise > 0

    @property
    def any(self) -> bool:
        return self.blur or self.auto_exposure or self.noise

    def names(self) -> list[str]:
        """The effects switched on, for captions."""
        return [
            n
            for n, on in (("blur", self.blur), ("auto-exposure", self.auto_exposure), ("noise", self.noise))
            if on
        ]


class _Renders(Protocol):
    def iter_render(self, T_world_cam: Array, depth_every: int = 1) -> Iterator[tuple[Array, Array]]: ...


def _srgb_decode(c: Array) -> Array:
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


_TO_LINEAR = _srgb_decode(np.arange(256) / 255.0).astype(np.float32)
_LEVELS = 4096  # linear -> sRGB through a table of this many linear levels (below 1 sRGB step near black)
_c = np.arange(_LEVELS) / (_LEVELS - 1)
_TO_SRGB = np.clip(
    np.rint(255.0 * np.where(_c <= 0.0031308, 12.92 * _c, 1.055 * np.power(_c, 1 / 2.4) - 0.055)), 0, 255
).astype(np.uint8)
del _c


def srgb_to_linear(rgb: UInt8[Array, "*B 3"]) -> Float[Array, "*B 3"]:
    """8-bit sRGB -> linear light in [0, 1] (float32)."""
    return _TO_LINEAR[np.asarray(rgb, dtype=np.uint8)]


def linear_to_srgb(lin: Float[Array, "*B 3"]) -> UInt8[Array, "*B 3"]:
    """Linear light (clipped to [0, 1]) -> 8-bit sRGB."""
    idx = np.clip(np.asarray(lin, dtype=np.float32) * (_LEVELS - 1) + 0.5, 0, _LEVELS - 1).astype(np.int32)
    return _TO_SRGB[idx]


def exposure_poses(
    T_world_cam: Float[Array, "T 4 4"], fps: float, exposure_ms: float, subframes: int
) -> Float[Array, "T S 4 4"]:
    """Camera poses at ``subframes`` times spread evenly over ``[t - exposure, t]`` of each frame (the last one
    is the frame's own pose); interpolated between frames (before frame 0: frame 0's pose)."""
    T_world_cam = np.asarray(T_world_cam, dtype=np.float64)
    n = len(T_world_cam)
    assert T_world_cam.shape == (n, 4, 4), T_world_cam.shape
    span = exposure_ms * 1e-3 * fps  # in frames
    offsets = span * (np.arange(subframes) / max(subframes - 1, 1) - 1.0)  # [-span, 0]
    times = np.clip(np.arange(n)[:, None] + offsets[None, :], 0.0, n - 1).ravel()  # (T * S,)
    R = resample_rotations(T_world_cam[:, None, :3, :3], times)[:, 0]  # slerp between frames
    out = make_transform(R, resample_linear(T_world_cam[:, :3, 3], times)).reshape(n, subframes, 4, 4)
    out[:, -1] = T_world_cam  # exact at t
    return out


_REC709 = np.array([0.2126, 0.7152, 0.0722], np.float32)


def _luminance(lin: Float[Array, "H W 3"]) -> float:
    return float((lin @ _REC709).mean())


class _Sensor:
    """The exposure loop and the noise, frame by frame (state: the current gain)."""

    def __init__(self, effects: CameraEffects, fps: float, rng: np.random.Generator) -> None:
        self.e, self.rng = effects, rng
        self.alpha = 1.0 - np.exp(-1.0 / (fps * effects.ae_time_s))
        self.gain: float | None = None
        self.gains: list[float] = []

    def __call__(self, lin: Float[Array, "H W 3"]) -> UInt8[Array, "H W 3"]:
        e = self.e
        if e.auto_exposure:
            target = float(
                np.clip(e.ae_target / max(_luminance(lin), 1e-4), 1 / e.ae_max_gain, e.ae_max_gain)
            )
            self.gain = target if self.gain is None else self.gain + self.alpha * (target - self.gain)
            lin = lin * np.float32(self.gain)
            self.gains.append(self.gain)
        if e.noise:
            signal = np.clip(lin, 0.0, 1.0)
            sigma = np.sqrt(e.read_noise**2 + e.shot_noise * signal)
            lin = signal + sigma * self.rng.standard_normal(lin.shape, dtype=np.float32)
        return linear_to_srgb(lin)


@dataclass
class EffectsRecord:
    """What the effects did to one sequence (for meta.json and the notebooks)."""

    gains: list[float]
    """The auto-exposure gain of each frame (empty when it is off)."""
    blur_px: list[float]
    """Mean image motion over the exposure of each frame, pixels (0 when blur is off)."""

    def summary(self) -> dict[str, float]:
        g, b = np.asarray(self.gains), np.asarray(self.blur_px)
        return {
            "gain_min": round(float(g.min()), 3) if g.size else 1.0,
            "gain_max": round(float(g.max()), 3) if g.size else 1.0,
            "blur_px_mean": round(float(b.mean()), 2) if b.size else 0.0,
            "blur_px_max": round(float(b.max()), 2) if b.size else 0.0,
        }


def _blur_extent_px(poses: Float[Array, "S 4 4"], focal_px: float, depth_m: float = 2.0) -> float:
    """Image motion over one exposure: the rotation's angle times the focal length plus the translation at
    ``depth_m`` (a rough, scene-independent size of the blur)."""
    angle = float(relative_angle(poses[-1, :3, :3], poses[0, :3, :3]))
    shift = float(np.linalg.norm(poses[-1, :3, 3] - poses[0, :3, 3])) / depth_m
    return focal_px * (angle + shift)


def render_with_effects(
    renderer: _Renders,
    T_world_cam: Float[Array, "T 4 4"],
    fps: float,
    effects: CameraEffects,
    rng: np.random.Generator,
    focal_px: float,
    record: EffectsRecord | None = None,
) -> Iterator[tuple[UInt8[Array, "n H W 3"], Float[Array, "n H W"]]]:
    """Like ``renderer.iter_render``: batches of ``(rgb, depth)`` in frame order, with the effects applied
    (module docstring). Depth is the sharp render at each frame's time. ``record`` collects the gains and
    blur sizes."""
    T_world_cam = np.asarray(T_world_cam, dtype=np.float64)
    if not effects.any:
        yield from renderer.iter_render(T_world_cam)
        return
    S = effects.subframes if effects.blur else 1
    poses = exposure_poses(T_world_cam, fps, effects.exposure_ms, S) if effects.blur else T_world_cam[:, None]
    sensor = _Sensor(effects, fps, rng)
    flat = poses.reshape(-1, 4, 4)
    acc: list[Array] = []
    rgb_out, depth_out = [], []
    for rgb, depth in renderer.iter_render(flat, depth_every=S):
        for k in range(len(rgb)):
            acc.append(srgb_to_linear(rgb[k]))
            if len(acc) == S:
                rgb_out.append(sensor(np.mean(acc, axis=0) if S > 1 else acc[0]))
                depth_out.append(depth[k])  # the last subframe: the frame's own pose
                acc = []
        if rgb_out:
            yield np.stack(rgb_out), np.stack(depth_out)
            rgb_out, depth_out = [], []
    assert not acc, "subframes left over"
    if record is not None:
        record.gains = [round(g, 4) for g in sensor.gains]
        record.blur_px = [round(_blur_extent_px(p, focal_px), 3) for p in poses] if effects.blur else []


__all__ = [
    "CameraEffects",
    "EffectsRecord",
    "exposure_poses",
    "linear_to_srgb",
    "render_with_effects",
    "srgb_to_linear",
]
