"""Taking motion elsewhere: BVH, glTF binary, AMASS-style SMPL-H parameters and CSV (``egoego export``),
with the round-trip checks that read them back."""

from egoego_lib.export.check import RoundTrip, export_and_check, read_glb_joints, round_trip, round_trip_table
from egoego_lib.export.common import ExportError, check_clip
from egoego_lib.export.exporter import (
    FORMATS,
    ExportFormat,
    ExportOptions,
    ExportResult,
    export_clip,
    export_command,
    export_file,
    export_name,
    load_motion,
)

__all__ = [
    "FORMATS",
    "ExportError",
    "ExportFormat",
    "ExportOptions",
    "ExportResult",
    "RoundTrip",
    "check_clip",
    "export_and_check",
    "export_clip",
    "export_command",
    "export_file",
    "export_name",
    "load_motion",
    "read_glb_joints",
    "round_trip",
    "round_trip_table",
]
