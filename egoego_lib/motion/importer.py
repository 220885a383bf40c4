"""Import real motion capture into native clips: any mix of BVH, DeepMimic JSON, AMASS npz and native npz.

Every importer ends the same way (:func:`finish_clip`): retargeted onto the canonical skeleton,
resampled to 30 fps, the floor moved to z = 0 and the frame-0 pelvis x, y to the origin.
A batch import writes one ``.npz`` per clip (atomically) and ``index.jsonl`` with provenance and QA.
"""

from __future__ import annotations

import dataclasses
import json
import re
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from egoego_lib.atomic import write_jsonl_atomic
from egoego_lib.body.skeleton import canonical_skeleton
from egoego_lib.conventions import FPS, HEAD, NUM_JOINTS
from egoego_lib.motion.amass import amass_to_canonical, is_amass, read_amass, smplh_leg_length
from egoego_lib.motion.bvh import read_bvh
from egoego_lib.motion.bvh_dialects import bvh_source_track
from egoego_lib.motion.clip import REQUIRED_KEYS, ClipError, MotionClip
from egoego_lib.motion.deepmimic import deepmimic_source_track, read_deepmimic, tile_loop
from egoego_lib.motion.floor import estimate_floor_height, foot_contacts
from egoego_lib.motion.resample import resample_motion
from egoego_lib.motion.retarget import retarget

MOTION_SUFFIXES = (".bvh", ".txt", ".json", ".npz")
UNSPECIFIED_LICENCE = "unspecified"


class NotAMotionFile(ClipError):
    """A file that is not motion capture at all (skipped in folder scans, an error when named)."""


@dataclass(frozen=True)
class ImportOptions:
    """How clips are imported."""

    fps: float = FPS
    """Output frame rate."""
    licence: str = UNSPECIFIED_LICENCE
    """Licence recorded in every clip and the index (the source's licence; importers cannot know it)."""
    smplx_models: Path | None = None
    """Optional folder with SMPL-H model files: AMASS root translation is then scaled by the subject's leg length."""
    center_xy: bool = True
    """Move the frame-0 pelvis x, y to the origin."""
    loop_to_seconds: float | None = None
    """Repeat cyclic DeepMimic clips ("Loop": "wrap") until they last at least this long (None: never)."""


def finish_clip(
    rotations: np.ndarray,
    root: np.ndarray,
    src_fps: float,
    *,
    name: str,
    source: str,
    virtual: np.ndarray,
    options: ImportOptions,
) -> tuple[MotionClip, float]:
    """Resample, put the floor at z = 0 and centre; returns the clip and the floor shift applied."""
    joints, rot = resample_motion(rotations, root, src_fps, options.fps)
    floor = estimate_floor_height(joints, options.fps)
    shift = np.array([0.0, 0.0, -floor])
    if options.center_xy:
        shift[:2] = -joints[0, 0, :2]
    clip = MotionClip(
        joints=joints + shift,
        rotations=rot,
        fps=options.fps,
        name=name,
        source=source,
        licence=options.licence,
        virtual=virtual,
    )
    return clip, floor


def _import_retargeted(track, facts: dict[str, Any], name: str, source: str, options: ImportOptions):
    joints, rot, scale = retarget(track)
    clip, floor = finish_clip(
        rot, joints[:, 0], track.fps, name=name, source=source, virtual=track.virtual, options=options
    )
    return clip, {
        **facts,
        "source_fps": round(track.fps, 4),
        "root_scale": round(scale, 4),
        "floor_shift_m": round(-floor, 4),
    }


def import_file(
    path: str | Path, options: ImportOptions = ImportOptions(), name: str | None = None
) -> tuple[MotionClip, dict]:
    """One file -> ``(clip, facts)``. Raises :class:`ClipError` (naming the file) on bad input and
    :class:`NotAMotionFile` for files that are not motion at all."""
    path = Path(path)
    if not path.is_file():
        raise ClipError(f"{path}: no such file")
    suffix = path.suffix.lower()
    name = name or clip_name(path)
    source = str(path)
    try:
        if suffix == ".bvh":
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                bvh = read_bvh(path)
            track, facts = bvh_source_track(bvh)
            facts = {"format": "bvh", **facts, "warnings": [str(w.message) for w in caught]}
            return _import_retargeted(track, facts, name, source, options)
        if suffix in (".txt", ".json"):
            _require_deepmimic(path)
            frames, fps, loop = read_deepmimic(path)
            cycles = 1
            if loop == "wrap" and options.loop_to_seconds and len(frames) > 1:
                cycles = max(1, int(np.ceil(options.loop_to_seconds * fps / (len(frames) - 1))))
                frames = tile_loop(frames, cycles)
            track = deepmimic_source_track(frames, fps)
            facts = {"format": "deepmimic", "loop": loop, "cycles": cycles}
            return _import_retargeted(track, facts, name, source, options)
        if suffix == ".npz":
            return _import_npz(path, name, source, options)
    except ClipError as e:
        msg = str(e)
        raise type(e)(msg if str(path) in msg else f"{path}: {msg}") from e
    raise NotAMotionFile(
        f"{path}: unsupported file type {suffix!r} (expected one of {', '.join(MOTION_SUFFIXES)})"
    )


def _require_deepmimic(path: Path) -> None:
    """A .txt/.json that is not JSON with a 'Frames' list is not a motion file (e.g. a README or a
    DeepMimic character file); a JSON file that has 'Frames' but is malformed is a bad motion file."""
    try:
        head = path.read_bytes()[:4096].lstrip()
    except OSError as e:
        raise ClipError(f"{path}: unreadable ({e})") from e
    if not head.startswith(b"{"):
        raise NotAMotionFile(f"{path}: not JSON, so not a DeepMimic motion")
    if b'"Frames"' not in path.read_bytes():
        raise NotAMotionFile(f"{path}: JSON without 'Frames' (e.g. a DeepMimic character file), not a motion")


def _import_npz(path: Path, name: str, source: str, options: ImportOptions):
    try:
        with np.load(path, allow_pickle=False) as data:
            files = list(data.files)
    except (OSError, ValueError, EOFError) as e:
        raise ClipError(f"{path}: unreadable npz ({e})") from e
    if is_amass(files):
        d = read_amass(path)
        poses, trans, fps = d["poses"], d["trans"], float(d["fps"])  # type: ignore[arg-type]
        scale = 1.0
        if options.smplx_models is not None and "betas" in d:
            scale = canonical_skeleton().leg_length / smplh_leg_length(
                d["betas"], str(d.get("gender", "neutral")), options.smplx_models
            )  # type: ignore[arg-type]
        joints, rot = amass_to_canonical(poses, trans, root_scale=scale)  # type: ignore[arg-type]
        clip, floor = finish_clip(
            rot,
            joints[:, 0],
            fps,
            name=name,
            source=source,
            virtual=np.zeros(NUM_JOINTS, bool),
            options=options,
        )
        facts = {
            "format": "amass",
            "source_fps": fps,
            "root_scale": round(scale, 4),
            "floor_shift_m": round(-floor, 4),
        }
        return clip, facts
    if all(k in files for k in REQUIRED_KEYS):
        native = MotionClip.load(path)
        clip, floor = finish_clip(
            native.rotations.astype(np.float64),
            native.joints[:, 0].astype(np.float64),
            native.fps,
            name=name,
            source=native.source or source,
            virtual=native.virtual,
            options=options
            if native.licence in ("", UNSPECIFIED_LICENCE)
            else _with_licence(options, native.licence),
        )
        return clip, {"format": "native", "source_fps": native.fps, "floor_shift_m": round(-floor, 4)}
    raise NotAMotionFile(f"{path}: npz is neither AMASS (poses, trans) nor a native clip (keys {files})")


def _with_licence(options: ImportOptions, licence: str) -> ImportOptions:
    return dataclasses.replace(options, licence=licence)


def clip_name(path: Path) -> str:
    stem = path.name
    for suffix in (".npz", ".bvh", ".txt", ".json"):
        stem = stem.removesuffix(suffix)
    stem = stem.removesuffix("_poses")
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", stem)


# --- QA ----------------------------------------------------------------------------------------
def clip_qa(clip: MotionClip) -> dict[str, float]:
    """Quality figures for the index: bone-length spread (mm, max over bones of the std over frames),
    share of frames with a foot on the floor, median head height (m), FK self-consistency (mm)."""
    j = clip.joints.astype(np.float64)
    skel = canonical_skeleton()
    lengths = np.stack(
        [np.linalg.norm(j[:, c] - j[:, p], axis=-1) for c, p in enumerate(skel.parents) if p >= 0], 1
    )
    return {
        "bone_length_spread_mm": round(float(lengths.std(0).max() * 1000), 4),
        "foot_on_floor_share": round(float(foot_contacts(j).any(1).mean()), 4),
        "median_head_height_m": round(float(np.median(j[:, HEAD, 2])), 4),
        "min_foot_height_m": round(float(j[:, [7, 8, 10, 11], 2].min()), 4),
        "fk_residual_mm": round(clip.fk_residual() * 1000, 4),
    }


# --- batch -------------------------------------------------------------------------------------
@dataclass
class ImportReport:
    imported: list[dict] = field(default_factory=list)
    failed: list[tuple[str, str]] = field(default_factory=list)
    """(file, one-line problem)"""
    skipped: list[tuple[str, str]] = field(default_factory=list)
    """(file, why it is not a motion file); only from folder scans."""

    @property
    def ok(self) -> bool:
        return not self.failed


def discover(sources: Iterable[str | Path]) -> list[tuple[Path, bool]]:
    """Files to import, each flagged True when it came from a folder scan (so may be skipped)."""
    out: list[tuple[Path, bool]] = []
    for src in map(Path, sources):
        if src.is_dir():
            out.extend(
                (p, True)
                for p in sorted(src.rglob("*"))
                if p.is_file() and p.suffix.lower() in MOTION_SUFFIXES
            )
        else:
            out.append((src, False))
    return out


def _unique_names(paths: Sequence[Path]) -> list[str]:
    """Clip names from file stems, prefixed by the parent folder where two stems collide."""
    names = [clip_name(p) for p in paths]
    dup = {n for n in names if names.count(n) > 1}
    out = [f"{clip_name(p.parent)}_{n}" if n in dup else n for p, n in zip(paths, names, strict=True)]
    seen: dict[str, int] = {}
    for i, n in enumerate(out):  # still colliding (same parent name): number them
        if n in seen:
            seen[n] += 1
            out[i] = f"{n}_{seen[n]}"
        else:
            seen[n] = 0
    return out


def read_index(path: Path) -> list[dict]:
    return (
        [json.loads(line) for line in path.read_text().splitlines() if line.strip()] if path.exists() else []
    )


def import_sources(
    sources: Sequence[str | Path],
    out_dir: str | Path,
    options: ImportOptions = ImportOptions(),
    progress: bool = True,
) -> ImportReport:
    """Import files and folders into ``out_dir``: one npz per clip plus ``index.jsonl`` (merged with an
    existing index by clip name). Bad files are listed in the report and never leave a partial npz."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    files = discover(sources)
    names = _unique_names([p for p, _ in files])
    report = ImportReport()
    for (path, scanned), name in zip(
        tqdm(files, desc="import", unit="file", disable=not progress), names, strict=True
    ):
        try:
            clip, facts = import_file(path, options, name=name)
        except NotAMotionFile as e:
            (report.skipped if scanned else report.failed).append((str(path), str(e)))
            continue
        except ClipError as e:
            report.failed.append((str(path), str(e)))
            continue
        except (
            Exception
        ) as e:  # a bug or an unforeseen file: report it with the file, keep importing the rest
            report.failed.append((str(path), f"{path}: unexpected {type(e).__name__}: {e}"))
            continue
        clip.save(out_dir / f"{name}.npz")
        report.imported.append(
            {
                "name": name,
                "file": f"{name}.npz",
                "frames": clip.num_frames,
                "fps": clip.fps,
                "seconds": round(clip.seconds, 4),
                "source": clip.source,
                "licence": clip.licence,
                **facts,
                "qa": clip_qa(clip),
            }
        )
    index_path = out_dir / "index.jsonl"
    fresh = {r["name"] for r in report.imported}
    kept = [r for r in read_index(index_path) if r["name"] not in fresh and (out_dir / r["file"]).exists()]
    write_jsonl_atomic(index_path, sorted(kept + report.imported, key=lambda r: r["name"]))
    return report


def summarize_index(rows: Sequence[dict]) -> dict[str, Any]:
    """Aggregate QA over an index: clip count, seconds, and the spread of each QA figure."""
    if not rows:
        return {"clips": 0, "seconds": 0.0}
    qa = {k: np.array([r["qa"][k] for r in rows]) for k in rows[0]["qa"]}
    return {
        "clips": len(rows),
        "frames": int(sum(r["frames"] for r in rows)),
        "seconds": round(float(sum(r["seconds"] for r in rows)), 2),
        **{
            k: {
                "min": round(float(v.min()), 4),
                "median": round(float(np.median(v)), 4),
                "max": round(float(v.max()), 4),
            }
            for k, v in qa.items()
        },
    }
