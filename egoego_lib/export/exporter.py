"""``egoego export``: a native clip or an ``egoego infer`` body.npz -> BVH, glTF binary, AMASS npz or CSV.

Formats (one module each; axes and the FK convention in :mod:`egoego_lib.export.common`):

============  ==========  =============================================================================
``--to``      file        what it holds
============  ==========  =============================================================================
``bvh``       ``.bvh``    the canonical SMPL-22 skeleton, SMPL joint names, Y up, cm (or m), Euler ZYX
``glb``       ``.glb``    glTF 2.0: joint nodes, one animation, a skinned capsule body
``amass``     ``.npz``    SMPL-H ``poses`` (T, 156) / ``trans`` / zero ``betas`` / ``mocap_framerate``
``csv``       ``.csv``    joint positions per frame (metres, z up)
============  ==========  =============================================================================

Every input is checked before anything is written (zero frames, NaN/Inf and non-rotation matrices are
errors naming the file, the frame and the joint), and every file is written atomically: an existing
output is either kept or replaced whole.
"""

from __future__ import annotations

import sys
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Final, Literal, get_args

import numpy as np
import tyro

from egoego_lib.export.amass import write_amass
from egoego_lib.export.bvh import BvhUnit, EulerOrder, write_bvh
from egoego_lib.export.common import ExportError, check_clip, fk_residual_mm
from egoego_lib.export.gltf import GlbMesh, write_glb
from egoego_lib.export.positions_csv import write_csv
from egoego_lib.motion.clip import REQUIRED_KEYS, ClipError, MotionClip
from egoego_lib.pipeline.infer import BODY_KEYS, load_body_samples

ExportFormat = Literal["bvh", "glb", "amass", "csv"]
FORMATS: Final[tuple[str, ...]] = get_args(ExportFormat)
SUFFIXES: Final[dict[str, str]] = {"bvh": ".bvh", "glb": ".glb", "amass": ".npz", "csv": ".csv"}
AMASS_TAIL = "_poses.npz"
"""AMASS names its files ``<motion>_poses.npz`` (our importer strips the tail from the clip name)."""


@dataclass(frozen=True)
class ExportOptions:
    """How motion is written (each field matters to one format)."""

    unit: BvhUnit = "cm"
    """BVH length unit (our importer, Blender and bvhio read either; cm is the common choice)."""
    euler_order: EulerOrder = "ZYX"
    """BVH rotation channels, intrinsic: ZYX = ``Zrotation Yrotation Xrotation`` = Rz @ Ry @ Rx (CMU's)."""
    mesh: GlbMesh = "capsules"
    """glTF: the skinned capsule body, or ``none`` for the animated skeleton alone."""


@dataclass(frozen=True)
class ExportResult:
    """One written file."""

    format: str
    path: Path
    bytes: int
    frames: int
    fps: float
    fk_residual_mm: float
    """Stored joints vs FK of the rotations (what BVH, glTF and AMASS carry); ~0 for imported clips."""


def _check_format(fmt: str) -> None:
    if fmt not in FORMATS:
        raise ExportError(f"unknown export format {fmt!r}; choose one of {', '.join(FORMATS)}")


def export_name(stem: str, fmt: str) -> str:
    """File name for ``stem`` in ``fmt``: ``stem.bvh``, ``stem.glb``, ``stem_poses.npz``, ``stem.csv``."""
    _check_format(fmt)
    return stem + (AMASS_TAIL if fmt == "amass" else SUFFIXES[fmt])


def export_clip(
    clip: MotionClip, fmt: str, path: str | Path, options: ExportOptions = ExportOptions()
) -> ExportResult:
    """Write one clip in ``fmt`` (``bvh``, ``glb``, ``amass``, ``csv``) to ``path``, atomically."""
    _check_format(fmt)
    check_clip(clip)
    path = Path(path)
    residual = fk_residual_mm(clip)
    if fmt == "bvh":
        write_bvh(clip, path, options.unit, options.euler_order)
    elif fmt == "glb":
        write_glb(clip, path, options.mesh)
    elif fmt == "amass":
        write_amass(clip, path)
    else:
        write_csv(clip, path)
    return ExportResult(fmt, path, path.stat().st_size, clip.num_frames, float(clip.fps), residual)


def load_motion(path: str | Path) -> list[MotionClip]:
    """The clips in a native clip file (one) or an ``egoego infer`` body.npz (one per sample)."""
    path = Path(path)
    if not path.is_file():
        raise ExportError(f"{path}: no such file")
    if not zipfile.is_zipfile(path):
        raise ExportError(
            f"{path}: not an .npz file; MOTION is a native clip or an `egoego infer` body.npz "
            "(import other motion formats first: `egoego import`)"
        )
    try:
        with np.load(path, allow_pickle=False) as data:
            files = list(data.files)
    except (OSError, ValueError, EOFError) as e:
        raise ExportError(f"{path}: not a readable npz ({e})") from e
    if set(REQUIRED_KEYS) <= set(files):
        return [MotionClip.load(path)]
    if set(BODY_KEYS) <= set(files):
        saved = load_body_samples(path)
        s = saved.samples
        if s.joints.shape[0] == 0:
            raise ExportError(f"{path}: the body file holds no samples")
        stem = path.parent.name if path.stem == "body" and path.parent.name else path.stem
        clips = []
        for i in range(s.num_samples):
            try:
                clips.append(
                    MotionClip(
                        joints=s.joints[i],
                        rotations=s.rotations[i],
                        fps=saved.fps,
                        name=f"{stem} sample {i}",
                        source=f"{path} sample {i} ({s.method}, run {saved.run}, seed {saved.seed})",
                    )
                )
            except ClipError as e:
                raise ExportError(f"{path}: sample {i}: {e}") from e
        return clips
    raise ExportError(
        f"{path}: neither a native motion clip (keys {list(REQUIRED_KEYS)}) nor an `egoego infer` body.npz "
        f"(keys {list(BODY_KEYS)}); it has {files}. Import other motion formats first (`egoego import`)"
    )


def sample_path(out: Path, fmt: str, index: int) -> Path:
    """Where sample ``index`` goes when one ``--out`` names several samples: ``walk_sample1.bvh``,
    ``walk_sample1_poses.npz`` for ``--out walk_poses.npz``."""
    name = out.name
    tail = AMASS_TAIL if fmt == "amass" and name.endswith(AMASS_TAIL) else SUFFIXES[fmt]
    return out.with_name(f"{name[: len(name) - len(tail)]}_sample{index}{tail}")


def export_file(
    motion: str | Path,
    fmt: str,
    out: str | Path,
    options: ExportOptions = ExportOptions(),
    sample: int | None = None,
) -> list[ExportResult]:
    """Export a native clip or a body.npz (every sample, or ``sample``); nothing is written unless every
    clip passes its checks. Several samples go to ``<out stem>_sample<i><suffix>``."""
    _check_format(fmt)
    motion, out = Path(motion), Path(out)
    if not out.name.lower().endswith(SUFFIXES[fmt]):
        raise ExportError(f"--out {out}: a {fmt} file must end in {SUFFIXES[fmt]}")
    if out.resolve() == motion.resolve():
        raise ExportError(f"--out {out} is the input file; choose another name")
    clips = load_motion(motion)
    if sample is not None:
        if not 0 <= sample < len(clips):
            raise ExportError(
                f"--sample {sample}: {motion} holds {len(clips)} sample(s), 0..{len(clips) - 1}"
            )
        targets = [(clips[sample], out)]
    elif len(clips) == 1:
        targets = [(clips[0], out)]
    else:
        targets = [(c, sample_path(out, fmt, i)) for i, c in enumerate(clips)]
    for clip, _ in targets:
        try:
            check_clip(clip)
        except ExportError as e:
            raise ExportError(f"{motion}: {e}") from e
    return [export_clip(clip, fmt, path, options) for clip, path in targets]


def export_command(
    motion: Annotated[Path, tyro.conf.Positional, tyro.conf.arg(metavar="MOTION.npz")],
    to: ExportFormat,
    out: Path,
    sample: int | None = None,
    unit: BvhUnit = "cm",
    euler_order: EulerOrder = "ZYX",
    mesh: GlbMesh = "capsules",
) -> int:
    """Write motion for other tools: BVH (Blender, MotionBuilder, game engines), glTF binary (any glTF
    viewer, three.js, Blender), AMASS-style SMPL-H parameters (SMPL tools) or joint positions as CSV.

    Example: `egoego export data_tiny/clips/humanoid3d_walk.npz --to glb --out walk.glb`.

    MOTION is a native clip (`egoego import`, data_tiny, body_sample<i>.npz) or the body.npz that
    `egoego infer` writes (every sample, to OUT_sample<i>.<ext>, unless --sample picks one). BVH and glTF
    are Y up (Blender's default import axes bring them back to z up); AMASS and CSV stay in the z-up world.
    Files are written atomically; bad input (zero frames, NaN, a non-rotation matrix) is an error and
    writes nothing. Errors: `error: <message>` and exit code 2.

    Args:
        motion: A native clip .npz or an `egoego infer` body.npz.
        to: Output format: bvh, glb, amass or csv.
        out: Output file (.bvh, .glb, .npz for amass, .csv).
        sample: Only this sample of a body.npz (default: all of them).
        unit: BVH length unit: cm or m.
        euler_order: BVH rotation channel order (intrinsic; ZYX = Zrotation Yrotation Xrotation).
        mesh: glTF body: capsules (a skinned capsule mesh) or none (the skeleton only).
    """
    try:
        results = export_file(motion, to, out, ExportOptions(unit, euler_order, mesh), sample)
    except (ExportError, ClipError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    for r in results:
        print(f"{r.path}  {r.format}, {r.frames} frames at {r.fps:g} fps, {r.bytes / 1e3:.1f} kB")
    return 0
