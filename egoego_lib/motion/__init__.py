"""Motion data: the native clip format, importers (BVH, DeepMimic, AMASS, native), retargeting onto the
canonical body, resampling, floor handling and the clip registry."""

from egoego_lib.motion.clip import ClipError, MotionClip
from egoego_lib.motion.importer import ImportOptions, ImportReport, clip_qa, import_file, import_sources
from egoego_lib.motion.registry import DATA_TINY, clip_paths, load_clips

__all__ = [
    "DATA_TINY",
    "ClipError",
    "ImportOptions",
    "ImportReport",
    "MotionClip",
    "clip_paths",
    "clip_qa",
    "import_file",
    "import_sources",
    "load_clips",
]
