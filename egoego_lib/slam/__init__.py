"""Monocular SLAM for EgoEgo's stage 1: camera trajectories up to a similarity transform.

* :class:`SlamBackend` (protocol): ``run(frames, K, fps) -> SlamResult``; backends:
  :class:`ColmapBackend` (pycolmap, CPU, the default), :class:`DroidSlamBackend` (optional, CUDA),
  and :class:`SimulatedSlam` (ground-truth poses in, SLAM-like poses out: ``run_from_poses``).
* :class:`SlamResult`: per-frame ``T_slam_cam`` (NaN where unknown), registered / interpolated
  masks, segments with their gauges, sparse points, timings, diagnostics, warnings.
* :class:`Trajectory`: DESIGN.md's trajectory file (t, p, q_wxyz, frame, scale_known [+ segment]).
* :func:`load_input` (video / sequence folder / frames folder + intrinsics), :func:`run_slam`,
  :func:`evaluate_trajectory` (evo ATE / RPE after Sim(3)), :func:`plot_evaluation`, and
  :func:`slam_command` (``egoego slam``).
"""

from egoego_lib.slam.base import (
    BackendUnavailable,
    Segment,
    SlamBackend,
    SlamError,
    SlamInputError,
    SlamQualityWarning,
    SlamResult,
)
from egoego_lib.slam.colmap import ColmapBackend, ColmapConfig
from egoego_lib.slam.command import SlamRun, run_slam, slam_command
from egoego_lib.slam.droid import DroidConfig, DroidSlamBackend, droid_array_to_poses, droid_available
from egoego_lib.slam.evaluate import (
    SlamEvaluation,
    SlamMetrics,
    evaluate_trajectory,
    first_frame_aligned_head,
    plot_evaluation,
)
from egoego_lib.slam.inputs import FrameCheck, SlamInput, check_frames, load_input
from egoego_lib.slam.intrinsics import Intrinsics, IntrinsicsError, resolve_intrinsics
from egoego_lib.slam.postprocess import QualityConfig
from egoego_lib.slam.simulated import SimulatedSlam, SimulatedSlamConfig, simulate_poses, up_in_slam
from egoego_lib.slam.trajectory import Trajectory, TrajectoryError, interpolate_poses

__all__ = [
    "BackendUnavailable",
    "ColmapBackend",
    "ColmapConfig",
    "DroidConfig",
    "DroidSlamBackend",
    "FrameCheck",
    "Intrinsics",
    "IntrinsicsError",
    "QualityConfig",
    "Segment",
    "SimulatedSlam",
    "SimulatedSlamConfig",
    "SlamBackend",
    "SlamError",
    "SlamEvaluation",
    "SlamInput",
    "SlamInputError",
    "SlamMetrics",
    "SlamQualityWarning",
    "SlamResult",
    "SlamRun",
    "Trajectory",
    "TrajectoryError",
    "check_frames",
    "droid_array_to_poses",
    "droid_available",
    "evaluate_trajectory",
    "first_frame_aligned_head",
    "interpolate_poses",
    "load_input",
    "plot_evaluation",
    "resolve_intrinsics",
    "run_slam",
    "simulate_poses",
    "slam_command",
    "up_in_slam",
]
