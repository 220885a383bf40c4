"""The ARES pipeline: motion windows placed in scenes, rendered from the head, written as
sequence folders with ground truth; sharded, resumable, deterministic for a seed."""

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
from egoego_lib.synth.walks import procedural_walk

__all__ = [
    "Plan",
    "SequenceData",
    "ShardReport",
    "SynthConfig",
    "SynthInputError",
    "build_scene",
    "dataset_stats",
    "load_manifest",
    "load_sequence",
    "make_plan",
    "procedural_walk",
    "rebuild_index",
    "scene_split",
    "synth_command",
    "synthesize",
]
