"""Pipelines: stage 1 (head trajectory from an egocentric video, the hybrid of SLAM, GravityNet and
HeadNet) and stage 2 (full body from a head trajectory); end to end joins later."""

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
    "body_from_head",
    "body_from_head_track",
    "default_models",
    "estimate_head",
    "gather_evidence",
    "head_command",
    "head_of",
    "hybrid_tracks",
    "load_head_track",
    "save_head_track",
    "window_starts",
    "yaw_aligned",
]
