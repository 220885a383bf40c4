"""The video baselines as a video method: per-pair optical-flow features of a sequence -> full-body motion
in the z-up world (PoseReg, Kinpoly-OF; :mod:`egoego_lib.models.video_baselines`), the same
:class:`~egoego_lib.pipeline.stage2.BodySamples` that EgoEgo's stage 2 returns.

The models regress a pose state that is blind to where the subject stands and faces (heading-frame body,
root height, root velocity and heading rate); the world trajectory is integrated from a start
(:class:`StartPose`), and that start is where the two evaluation protocols differ:

* ``official`` (:meth:`StartPose.from_motion`): the ground-truth first frame, as Kinpoly's evaluation
  initialises its policy from the ground-truth pose: root x, y and heading of frame 0 and, for Kinpoly-OF,
  the first frame's full body state as the rollout start;
* ``gt_free`` (:meth:`StartPose.canonical`): root at x = y = 0 facing world -y (the rest pose's heading,
  stage 1's GT-free convention), Kinpoly-OF started from its training-mean body state. No height prior is
  needed: both models regress the root height of every frame (Kinpoly-OF's mean start carries the mean
  training root height).

PoseReg takes no initial body in either protocol (its frame 0 repeats frame 1's regressed body).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from jaxtyping import Float

from egoego_lib.conventions import FPS, NUM_JOINTS, PELVIS
from egoego_lib.models import VIDEO_BASELINE_KINDS, FlowFeatureConfig
from egoego_lib.models.video_baselines import BODY_DIMS, decode_state, heading_yaw, video_targets
from egoego_lib.pipeline.stage2 import BodySamples
from egoego_lib.train.checkpoint import CheckpointError, LoadedRun, load_run

Array = np.ndarray
PAPER_NAMES: dict[str, str] = {"posereg": "PoseReg", "kinpoly_of": "Kinpoly-OF"}
"""Model kinds -> the names in the paper's Table 1."""


@dataclass(frozen=True)
class StartPose:
    """Where a video baseline's world trajectory starts (module docstring)."""

    xy: tuple[float, float] = (0.0, 0.0)
    """Root (pelvis) x, y at frame 0, metres."""
    yaw: float = 0.0
    """Root heading at frame 0, radians (0 = facing world -y; see ``heading_yaw``)."""
    body: tuple[float, ...] | None = None
    """The first frame's body state (133: root height, heading-frame 6D rotations), Kinpoly-OF's rollout
    start; None = the model's training mean."""

    @classmethod
    def canonical(cls) -> StartPose:
        """The GT-free start: origin, facing -y, mean body."""
        return cls()

    @classmethod
    def from_motion(cls, joints: Float[Array, "T 22 3"], rotations: Float[Array, "T 22 3 3"]) -> StartPose:
        """The official start: the ground truth's first frame (root x, y, heading and body state)."""
        j = np.asarray(joints, dtype=np.float64)
        R = np.asarray(rotations, dtype=np.float64)
        if j.ndim != 3 or j.shape[1:] != (NUM_JOINTS, 3) or len(j) < 2 or R.shape != (*j.shape, 3):
            raise ValueError(
                f"need (T >= 2, 22, 3) joints and (T, 22, 3, 3) rotations, got {j.shape}, {R.shape}"
            )
        body, _ = video_targets(j[:2], R[:2])
        return cls(
            xy=(float(j[0, PELVIS, 0]), float(j[0, PELVIS, 1])),
            yaw=float(heading_yaw(R[0, PELVIS])),
            body=tuple(float(v) for v in body[0]),
        )


class VideoBaselinePredictor:
    """A trained PoseReg or Kinpoly-OF run turned into a (flow features, start) -> body function."""

    def __init__(self, run: LoadedRun) -> None:
        if run.config.kind not in VIDEO_BASELINE_KINDS:
            raise CheckpointError(
                f"{run.path}: a {run.config.kind} run, not a video baseline ({', '.join(VIDEO_BASELINE_KINDS)})"
            )
        self.run = run

    @classmethod
    def from_run(cls, run_dir: str | Path, use_ema: bool = True) -> VideoBaselinePredictor:
        return cls(load_run(run_dir, use_ema=use_ema))

    @property
    def method(self) -> str:
        """The paper's name of the method (PoseReg, Kinpoly-OF)."""
        return PAPER_NAMES[self.run.config.kind]

    @property
    def features(self) -> FlowFeatureConfig:
        """How the input features must be made (:func:`egoego_lib.models.flow_features` with this config)."""
        return self.run.config.model.features  # type: ignore[union-attr]

    def predict(
        self, features: Float[Array, "N D"], start: StartPose | None = None, num_samples: int = 1
    ) -> BodySamples:
        """The body of every frame (T = N + 1) of the sequence the N per-pair features come from; a
        deterministic model repeats its one answer ``num_samples`` times."""
        if num_samples < 1:
            raise ValueError(f"num_samples must be >= 1, got {num_samples}")
        s = start or StartPose.canonical()
        f = np.asarray(features, dtype=np.float32)
        if f.ndim != 2 or f.shape[1] != self.features.dim or len(f) < 1:
            raise ValueError(
                f"{self.method} needs (N >= 1, {self.features.dim}) flow features of its FlowFeatureConfig, "
                f"got {f.shape}"
            )
        if not np.isfinite(f).all():
            raise ValueError("flow features contain NaN or Inf")
        body0 = None if s.body is None else np.asarray(s.body, dtype=np.float64)
        if body0 is not None and body0.shape != (BODY_DIMS,):
            raise ValueError(f"StartPose.body must have {BODY_DIMS} values, got {body0.shape}")
        body, vel = self.run.model.predict(f, body0)  # type: ignore[operator]
        joints, rotations = decode_state(body, vel, s.xy, s.yaw, FPS)
        return BodySamples(
            joints=np.repeat(joints[None], num_samples, axis=0),
            rotations=np.repeat(rotations[None], num_samples, axis=0),
            method=self.method,
        )


def predict_video_baseline(
    run: str | Path | LoadedRun,
    features: Float[Array, "N D"],
    start: StartPose | None = None,
    num_samples: int = 1,
) -> BodySamples:
    """Full-body motion of a sequence from its flow features with a PoseReg or Kinpoly-OF run (folder or
    loaded); ``start`` None = the GT-free canonical start."""
    loaded = run if isinstance(run, LoadedRun) else load_run(run)
    return VideoBaselinePredictor(loaded).predict(features, start, num_samples)


__all__ = ["PAPER_NAMES", "StartPose", "VideoBaselinePredictor", "predict_video_baseline"]
