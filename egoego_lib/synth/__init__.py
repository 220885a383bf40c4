"""The ARES pipeline: motion windows placed in scenes, rendered from the head, written as
sequence folders with ground truth; sharded, resumable, deterministic for a seed; and the shared cache
of datasets and per-sequence artifacts (:mod:`egoego_lib.synth.cache`)."""

from egoego_lib.synth.cache import (
    AresSpec,
    build_report,
    dataset_cache_dir,
    dataset_fingerprint,
    dataset_key,
    ensure_dataset,
    sequence_cache_dir,
    slam_cache_dir,
)
from egoego_lib.synth.config import SynthConfig
from egoego_lib.synth.dataset import (
    Plan,
    SynthInputError,
    dataset_stats,
    load_manifest,
    make_plan,
    rebuild_index,
    scene_split,
)
from egoego_lib.synth.generator import ShardReport, synth_command, synthesize
from egoego_lib.synth.sequence import SequenceData, build_scene, load_sequence
from egoego_lib.synth.walks import figure_eight_heading, procedural_walk

__all__ = [
    "AresSpec",
    "Plan",
    "SequenceData",
    "ShardReport",
    "SynthConfig",
    "SynthInputError",
    "build_report",
    "build_scene",
    "dataset_cache_dir",
    "dataset_fingerprint",
    "dataset_key",
    "dataset_stats",
    "ensure_dataset",
    "figure_eight_heading",
    "load_manifest",
    "load_sequence",
    "make_plan",
    "procedural_walk",
    "rebuild_index",
    "scene_split",
    "sequence_cache_dir",
    "slam_cache_dir",
    "synth_command",
    "synthesize",
]
