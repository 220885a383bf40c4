"""Dense optical flow (OpenCV DIS) between consecutive frames, and the cheap per-pair summaries
(a coarse flow grid plus global statistics) that HeadNet-style encoders consume."""

from egoego_lib.flow.dis import DisFlowConfig, compute_flow, end_point_error, iter_flow
from egoego_lib.flow.features import STAT_NAMES, FlowSummary, flow_summaries, summarize_flow

__all__ = [
    "STAT_NAMES",
    "DisFlowConfig",
    "FlowSummary",
    "compute_flow",
    "end_point_error",
    "flow_summaries",
    "iter_flow",
    "summarize_flow",
]
