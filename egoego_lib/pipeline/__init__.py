"""Pipelines: stage 1 (head trajectory from an egocentric video, the hybrid of SLAM, GravityNet and
HeadNet), stage 2 (full body from a head trajectory), and the video baselines (full body straight from
optical-flow features: PoseReg, Kinpoly-OF). ``pipeline.infer`` holds what end-to-end inference computes
(models, SLAM points in the head track's world, body sample files); ``egoego_lib.infer`` runs it on a video
and writes the viewer and the video."""

from egoego_lib.pipeline.stage1 import (
    ROWS,
    HeadEstimate,
    HeadTrack,
    Stage1Evidence,
    Stage1Models,
    Stage1Options,
    Stage1Warning,
    default_models,
    estimate_head,
    gather_evidence,
    head_command,
    hybrid_tracks,
    yaw_aligned,
)
from egoego_lib.pipeline.stage2 import (
    BodySamples,
    Stage2Options,
    Stage2Predictor,
    body_from_head,
    body_from_head_track,
    head_of,
    load_head_track,
    save_head_track,
    window_starts,
)
from egoego_lib.pipeline.video_baselines import StartPose, VideoBaselinePredictor, predict_video_baseline

__all__ = [
    "ROWS",
    "BodySamples",
    "HeadEstimate",
    "HeadTrack",
    "Stage1Evidence",
    "Stage1Models",
    "Stage1Options",
    "Stage1Warning",
    "Stage2Options",
    "Stage2Predictor",
    "StartPose",
    "VideoBaselinePredictor",
    "body_from_head",
    "body_from_head_track",
    "default_models",
    "estimate_head",
    "gather_evidence",
    "head_command",
    "head_of",
    "hybrid_tracks",
    "load_head_track",
    "predict_video_baseline",
    "save_head_track",
    "window_starts",
    "yaw_aligned",
]
