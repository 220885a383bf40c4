"""Simulated monocular SLAM: ground-truth poses in, SLAM-like poses out (no images).

For training GravityNet at scale and for fast tests. The model, per sequence:

1. **Drift** (accumulates like visual odometry): each ground-truth increment
   ``ΔT_i = inv(T_{i-1}) T_i`` (in the body frame) gets a small random rotation
   (``rotation_drift_deg`` per frame, per axis), a translation offset (``translation_drift`` metres
   per frame, per axis) and a slowly wandering scale (``log s`` does a random walk with
   ``scale_drift`` per frame), and the perturbed increments are chained from the first pose.
2. **Jitter** (does not accumulate): per-frame white noise on orientation (``rotation_noise_deg``)
   and position (``translation_noise`` metres).
3. **Gauge**: the whole track is mapped by an unknown similarity, ``p_slam = s R p + t`` and
   ``R_slam = R R_world``, with R uniform on SO(3) (``random_rotation``), ``s`` log-uniform in
   ``scale_range`` (the official GravityNet augmentation uses [0.1, 10]) and ``t`` normal with
   ``translation_std`` SLAM units.

It works on any body's poses: pass ``T_world_cam`` to simulate camera SLAM, or ``T_world_head`` to
get a head trajectory in a SLAM-like frame directly. ``SlamResult.true_gauge`` holds the world ->
SLAM similarity; the true up vector in the SLAM frame (GravityNet's target, drift aside) is
``true_gauge.R @ [0, 0, 1]`` (:func:`up_in_slam`).
With every noise at 0 the output is exactly the gauge applied to the input.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, replace

import numpy as np
from jaxtyping import Float, UInt8

from egoego_lib.conventions import FPS, UP, assert_shape
from egoego_lib.geometry.rotations import axis_angle_to_matrix, orthonormalize, random_rotations
from egoego_lib.geometry.transforms import Sim3, invert_transform
from egoego_lib.slam.base import SlamResult
from egoego_lib.slam.intrinsics import Intrinsics
from egoego_lib.slam.postprocess import QualityConfig, build_result

Array = np.ndarray


@dataclass(frozen=True)
class SimulatedSlamConfig:
    """Noise, drift and gauge of simulated SLAM (defaults: a decent monocular SLAM, ~1 % ATE on a walk)."""

    rotation_noise_deg: float = 0.2
    """White orientation noise per frame, degrees (std per axis)."""
    translation_noise: float = 0.003
    """White position noise per frame, metres (std per axis)."""
    rotation_drift_deg: float = 0.03
    """Random-walk rotation drift per frame, degrees (std per axis of each increment's error)."""
    translation_drift: float = 0.0005
    """Random-walk translation drift per frame, metres (std per axis of each increment's error)."""
    scale_drift: float = 0.002
    """Random walk of the log scale per frame (0.002: about 2.5 % after 150 frames)."""
    scale_range: tuple[float, float] = (0.1, 10.0)
    """Gauge scale (SLAM units per metre) is log-uniform in this range; equal values fix it."""
    random_rotation: bool = True
    """Gauge rotation uniform on SO(3) (False: identity)."""
    translation_std: float = 1.0
    """Gauge translation, normal with this std (SLAM units)."""
    seed: int = 0
    """Seed used when run_from_poses gets none."""

    def __post_init__(self) -> None:
        lo, hi = self.scale_range
        if not 0 < lo <= hi:
            raise ValueError(f"scale_range must satisfy 0 < lo <= hi, got {self.scale_range}")
        for name in ("rotation_noise_deg", "translation_noise", "rotation_drift_deg", "translation_drift"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.scale_drift < 0 or self.translation_std < 0:
            raise ValueError("scale_drift and translation_std must be >= 0")

    @classmethod
    def exact(cls, seed: int = 0) -> SimulatedSlamConfig:
        """No noise, no drift: only the random gauge."""
        return cls(0.0, 0.0, 0.0, 0.0, 0.0, seed=seed)


def _small_rotations(std_deg: float, n: int, rng: np.random.Generator) -> Array:
    if std_deg == 0.0:
        return np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
    return axis_angle_to_matrix(rng.normal(scale=np.radians(std_deg), size=(n, 3)))


def simulate_poses(
    T_world_body: Float[Array, "T 4 4"], config: SimulatedSlamConfig, rng: np.random.Generator
) -> tuple[Float[Array, "T 4 4"], Sim3]:
    """``T_slam_body`` (T, 4, 4) and the world -> SLAM gauge (see the module docstring)."""
    T = np.array(T_world_body, dtype=np.float64)
    assert_shape("T_world_body", T, (None, 4, 4))
    if not np.isfinite(T).all():
        raise ValueError("simulated SLAM needs a ground-truth pose on every frame (found NaN)")
    T[:, :3, :3] = orthonormalize(T[:, :3, :3])  # float32 clips: chaining increments needs exact rotations
    n = len(T)
    if n < 1:
        raise ValueError("simulated SLAM needs at least one pose")
    rel = invert_transform(T[:-1]) @ T[1:]
    log_s = (
        np.cumsum(rng.normal(scale=config.scale_drift, size=n - 1)) if config.scale_drift else np.zeros(n - 1)
    )
    rel[:, :3, :3] = rel[:, :3, :3] @ _small_rotations(config.rotation_drift_deg, n - 1, rng)
    rel[:, :3, 3] = np.exp(log_s)[:, None] * rel[:, :3, 3] + rng.normal(
        scale=config.translation_drift, size=(n - 1, 3)
    )
    drifted = np.empty_like(T)
    drifted[0] = T[0]
    for i in range(1, n):
        drifted[i] = drifted[i - 1] @ rel[i - 1]
    drifted[:, :3, :3] = drifted[:, :3, :3] @ _small_rotations(config.rotation_noise_deg, n, rng)
    drifted[:, :3, 3] += rng.normal(scale=config.translation_noise, size=(n, 3))
    lo, hi = config.scale_range
    s = float(np.exp(rng.uniform(np.log(lo), np.log(hi))))
    R = random_rotations(1, rng)[0] if config.random_rotation else np.eye(3)
    t = rng.normal(scale=config.translation_std, size=3)
    gauge = Sim3(s, R, t)
    out = drifted.copy()
    out[:, :3, :3] = np.einsum("ij,tjk->tik", R, drifted[:, :3, :3])
    out[:, :3, 3] = gauge.apply(drifted[:, :3, 3])
    return out, gauge


def up_in_slam(gauge: Sim3) -> Float[Array, "3"]:
    """The world's up vector expressed in the SLAM frame of a gauge (GravityNet's target)."""
    return gauge.R @ UP


class SimulatedSlam:
    """Ground-truth poses -> SLAM-like result; the images are not needed (:meth:`run_from_poses`)."""

    name = "simulated"

    def __init__(
        self, config: SimulatedSlamConfig | None = None, quality: QualityConfig | None = None
    ) -> None:
        self.config = config or SimulatedSlamConfig()
        self.quality = quality or QualityConfig()

    def run_from_poses(
        self, T_world_body: Float[Array, "T 4 4"], fps: float = FPS, seed: int | None = None
    ) -> SlamResult:
        """Simulate SLAM on (T, 4, 4) ground-truth poses (every frame registered, one segment)."""
        t0 = time.perf_counter()
        rng = np.random.default_rng(self.config.seed if seed is None else seed)
        T_slam, gauge = simulate_poses(T_world_body, self.config, rng)
        result, _ = build_result(
            [T_slam],
            self.name,
            fps,
            self.quality,
            None,
            diagnostics={"config": asdict(self.config), "seed": self.config.seed if seed is None else seed},
            true_gauge=gauge,
        )
        return replace(result, timings={"total": time.perf_counter() - t0})

    def run(self, frames: UInt8[Array, "T H W 3"], K: Intrinsics, fps: float = FPS) -> SlamResult:
        raise TypeError(
            "SimulatedSlam has no image front end: call run_from_poses(T_world_cam) with ground-truth poses"
        )
