"""Pipelines: stage 2 (full body from a head trajectory); stage 1 and end-to-end join later."""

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
    "BodySamples",
    "Stage2Options",
    "Stage2Predictor",
    "body_from_head",
    "body_from_head_track",
    "head_of",
    "load_head_track",
    "save_head_track",
    "window_starts",
]
