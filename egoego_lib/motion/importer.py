"""Import real motion capture into native clips: any mix of BVH, ASF/AMC, DeepMimic JSON, AMASS npz and
native npz.

Every importer ends the same way (:func:`finish_clip`): retargeted onto the canonical skeleton,
resampled to 30 fps, the floor moved to z = 0 and the frame-0 pelvis x, y to the origin. Skeletal
sources (BVH, ASF/AMC, DeepMimic) first lose the frames around a discontinuity (a T-pose reference
frame some converters put first, a teleport): the longest continuous stretch is kept.
A batch import writes one ``.npz`` per clip (atomically) and ``index.jsonl`` with provenance, QA and
QA warnings (implausible head height, feet that never touch the floor, a large floor shift); with
``strict_qa`` such a clip is a failure instead.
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

from egoego_lib.atomic import write_json_atomic, write_jsonl_atomic
from egoego_lib.body.skeleton import canonical_skeleton
from egoego_lib.conventions import FPS, HEAD, NUM_JOINTS
from egoego_lib.errors import npz_problem
from egoego_lib.geometry.rotations import axis_angle_to_matrix
from egoego_lib.motion.amass import amass_to_canonical, is_amass, read_amass, smplh_leg_length
from egoego_lib.motion.asf import AMC_FPS, read_asf_amc
from egoego_lib.motion.bvh import read_bvh
from egoego_lib.motion.bvh_dialects import find_joint_map, source_track
from egoego_lib.motion.clip import REQUIRED_KEYS, ClipError, MotionClip
from egoego_lib.motion.deepmimic import deepmimic_source_track, read_deepmimic, tile_loop
from egoego_lib.motion.floor import (
    MAX_TILT_DEG,
    MIN_TILT_DEG,
    estimate_floor_height,
    floor_tilt,
    foot_contacts,
)
from egoego_lib.motion.resample import resample_motion
from egoego_lib.motion.retarget import SourceTrack, retarget
from egoego_lib.progress import tqdm

MOTION_SUFFIXES = (".bvh", ".amc", ".txt", ".json", ".npz")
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
    joint_map: Path | None = None
    """YAML ``source joint: smpl joint`` map for BVH/ASF skeletons that are not recognised by structure."""
    strict_qa: bool = False
    """Fail a clip whose QA is implausible (see :func:`qa_warnings`) instead of importing it with warnings."""
    amc_fps: float = AMC_FPS
    """Frame rate of AMC files (they do not state it; CMU captures at 120 fps)."""
    clean: bool = True
    """Trim reference poses and teleports (:func:`continuous_span`) and level a tilted floor. Off for reading
    back a file this project wrote (export round trips), where every frame is meant to be there."""


WARMUP_SECONDS = 0.5
"""Frames at the start and end of a take where a converter's blend from a reference T-pose is looked for."""
WARMUP_SPEED = (12.0, 2.5)
"""m/s floor and multiple of the clip's 95th-percentile joint speed above which a transition in the
warm-up (or cool-down) stretch is not motion but a blend from a reference pose."""
MAX_ROOT_SPEED = 12.0
"""m/s; faster than any sprint: a root this fast between two frames is a teleport."""
MAX_JOINT_SPEED = 25.0
"""m/s; a joint faster than this between two frames is a glitch of the source (warned, not cut)."""


def continuous_span(positions: np.ndarray, fps: float) -> tuple[int, int, dict[str, Any]]:
    """``(start, stop, facts)``: the frames to keep. Dropped: a reference pose and the blend from it at the
    start or end of a take (transitions faster than :data:`WARMUP_SPEED` within :data:`WARMUP_SECONDS`,
    as cgspeed's DAZ conversions have), and everything but the longest stretch between root teleports.
    Joints faster than :data:`MAX_JOINT_SPEED` elsewhere are counted (``glitches``), not cut."""
    T = len(positions)
    if T < 3:
        return 0, T, {}
    step = np.linalg.norm(np.diff(positions, axis=0), axis=-1) * fps  # (T-1, 22)
    s = step.max(1)
    thr = max(WARMUP_SPEED[0], WARMUP_SPEED[1] * float(np.percentile(s, 95)))
    n = max(1, round(WARMUP_SECONDS * fps))
    middle = s[n : T - 1 - n]
    if len(middle):  # a blend is much faster than anything the take does later
        thr = max(thr, 1.5 * float(middle.max()))
    fast = s > thr
    lead = np.flatnonzero(fast[:n])
    tail = np.flatnonzero(fast[T - 1 - n :])
    start = int(lead[-1]) + 1 if len(lead) else 0
    stop = T - 1 - n + int(tail[0]) + 1 if len(tail) else T
    if stop - start < 2:
        start, stop = 0, T
    teleports = np.flatnonzero(step[start : stop - 1, 0] > MAX_ROOT_SPEED) + start + 1
    bounds = np.concatenate([[start], teleports, [stop]])
    k = int(np.argmax(np.diff(bounds)))
    a, b = int(bounds[k]), int(bounds[k + 1])
    inner = s[a : b - 1]
    facts: dict[str, Any] = {}
    if a or b < T:
        facts["trimmed_frames"] = {"start": a, "end": T - b, "teleports": len(teleports)}
    glitches = int((inner > MAX_JOINT_SPEED).sum())
    if glitches:
        facts["glitches"] = {"frames": glitches, "max_joint_speed_m_s": round(float(inner.max()), 1)}
    return a, b, facts


def trim_track(track: SourceTrack) -> tuple[SourceTrack, dict[str, Any]]:
    """The kept stretch of a source track (:func:`continuous_span`) and what was found."""
    start, stop, facts = continuous_span(track.positions, track.fps)
    if (start, stop) == (0, len(track.positions)):
        return track, facts
    trimmed = dataclasses.replace(
        track, positions=track.positions[start:stop], frames=track.frames[start:stop]
    )
    return trimmed, facts


def finish_clip(
    rotations: np.ndarray,
    root: np.ndarray,
    src_fps: float,
    *,
    name: str,
    source: str,
    virtual: np.ndarray,
    options: ImportOptions,
) -> tuple[MotionClip, dict[str, float]]:
    """Resample, level a tilted capture floor, put the floor at z = 0 and centre; returns the clip and the
    floor facts (``floor_shift_m``, ``floor_tilt_deg`` removed)."""
    joints, rot = resample_motion(rotations, root, src_fps, options.fps)
    tilt = 0.0
    if options.clean:
        joints, rot, tilt = level_floor(joints, rot, options.fps)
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
    return clip, {"floor_shift_m": round(-floor, 4), "floor_tilt_deg": round(tilt, 2)}


def level_floor(
    joints: np.ndarray, rotations: np.ndarray, fps: float
) -> tuple[np.ndarray, np.ndarray, float]:
    """Rotate a clip whose capture floor is tilted by 0.5-5 degrees (:func:`~egoego_lib.motion.floor.floor_tilt`)
    so that its floor is level; returns joints, rotations and the tilt removed (degrees, 0 if none)."""
    n, tilt = floor_tilt(joints, fps)
    if not MIN_TILT_DEG <= tilt <= MAX_TILT_DEG:
        return joints, rotations, 0.0
    axis = np.cross(n, [0.0, 0.0, 1.0])
    R = axis_angle_to_matrix(axis / np.linalg.norm(axis) * np.deg2rad(tilt))
    pivot = joints[0, 0] * np.array([1.0, 1.0, 0.0])
    return (joints - pivot) @ R.T + pivot, np.einsum("ij,tkjl->tkil", R, rotations), tilt


def _import_retargeted(track, facts: dict[str, Any], name: str, source: str, options: ImportOptions):
    track, cut = trim_track(track) if options.clean else (track, {})
    joints, rot, scale = retarget(track)
    clip, floor = finish_clip(
        rot, joints[:, 0], track.fps, name=name, source=source, virtual=track.virtual, options=options
    )
    return clip, {**facts, **cut, "source_fps": round(track.fps, 4), "root_scale": round(scale, 4), **floor}


def _finish_facts(clip: MotionClip, facts: dict[str, Any], options: ImportOptions) -> dict[str, Any]:
    """QA warnings into the facts; under ``strict_qa`` a warning is an error."""
    warn = qa_warnings(clip, facts)
    if warn and options.strict_qa:
        raise ClipError(f"implausible QA (--strict-qa): {'; '.join(warn)}")
    return {**facts, "qa_warnings": warn}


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
        clip, facts = _import_any(path, suffix, name, source, options)
        return clip, _finish_facts(clip, facts, options)
    except ClipError as e:
        msg = str(e)
        raise type(e)(msg if str(path) in msg else f"{path}: {msg}") from e


def _import_any(path: Path, suffix: str, name: str, source: str, options: ImportOptions):
    if suffix in (".bvh", ".amc"):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            art = (
                read_bvh(path).articulated() if suffix == ".bvh" else read_asf_amc(path, fps=options.amc_fps)
            )
        track, facts = source_track(art, find_joint_map(art, options.joint_map))
        facts = {"format": art.format, **facts, "warnings": [str(w.message) for w in caught]}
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
        raise ClipError(
            f"{path}: unreadable npz: {npz_problem(e, path)}: check the file (re-export it)"
        ) from None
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
        facts = {"format": "amass", "source_fps": fps, "root_scale": round(scale, 4), **floor}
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
        return clip, {"format": "native", "source_fps": native.fps, **floor}
    raise NotAMotionFile(f"{path}: npz is neither AMASS (poses, trans) nor a native clip (keys {files})")


def _with_licence(options: ImportOptions, licence: str) -> ImportOptions:
    return dataclasses.replace(options, licence=licence)


def clip_name(path: Path) -> str:
    stem = path.name
    for suffix in MOTION_SUFFIXES:
        stem = stem.removesuffix(suffix)
    stem = stem.removesuffix("_poses")
    return _safe(stem)


def _safe(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text)


# --- QA ----------------------------------------------------------------------------------------
UPRIGHT_COS = np.cos(np.deg2rad(30.0))
"""A frame is upright when the pelvis -> neck direction is within 30 degrees of vertical."""
PLAUSIBLE_UPRIGHT_HEAD_M = (1.2, 2.1)
MIN_FOOT_ON_FLOOR = 0.2
"""A locomotion clip (the pelvis travels faster than :data:`LOCOMOTION_SPEED`) should have a foot on the
floor in at least this share of frames."""
LOCOMOTION_SPEED = 0.5
"""m/s of mean horizontal pelvis speed over the clip."""
MAX_FLOOR_SHIFT_M = 0.5


STANDING_PELVIS_M = 0.65
"""Metres of pelvis above the lower foot for a standing (not kneeling or sitting) body."""


def _upright(j: np.ndarray) -> np.ndarray:
    """Standing frames: the torso within 30 degrees of vertical and the pelvis well above the feet."""
    d = j[:, 12] - j[:, 0]
    vertical = d[:, 2] / np.maximum(np.linalg.norm(d, axis=-1), 1e-9) > UPRIGHT_COS
    return vertical & (j[:, 0, 2] - j[:, [7, 8, 10, 11], 2].min(1) > STANDING_PELVIS_M)


def clip_qa(clip: MotionClip) -> dict[str, float | None]:
    """Quality figures for the index: bone-length spread (mm, max over bones of the std over frames),
    share of frames with a foot on the floor, head height (median, m; and over upright frames),
    the lower foot's 5th-percentile and minimum height (m), mean horizontal pelvis speed (m/s),
    FK self-consistency (mm)."""
    j = clip.joints.astype(np.float64)
    skel = canonical_skeleton()
    lengths = np.stack(
        [np.linalg.norm(j[:, c] - j[:, p], axis=-1) for c, p in enumerate(skel.parents) if p >= 0], 1
    )
    lower = j[:, [7, 8, 10, 11], 2].min(1)
    up = _upright(j)
    speed = (
        float(np.linalg.norm(np.diff(j[:, 0, :2], axis=0), axis=-1).mean() * clip.fps) if len(j) > 1 else 0.0
    )
    return {
        "bone_length_spread_mm": round(float(lengths.std(0).max() * 1000), 4),
        "foot_on_floor_share": round(float(foot_contacts(j).any(1).mean()), 4),
        "median_head_height_m": round(float(np.median(j[:, HEAD, 2])), 4),
        "upright_share": round(float(up.mean()), 4),
        "upright_head_height_m": round(float(np.median(j[up, HEAD, 2])), 4) if up.any() else None,
        "lower_foot_p5_m": round(float(np.percentile(lower, 5)), 4),
        "min_foot_height_m": round(float(lower.min()), 4),
        "pelvis_speed_m_s": round(speed, 4),
        "fk_residual_mm": round(clip.fk_residual() * 1000, 4),
    }


def qa_warnings(clip: MotionClip, facts: dict[str, Any]) -> list[str]:
    """What makes a clip's import implausible: the head outside 1.2-2.1 m when upright, feet on the floor
    in under 20 % of the frames of a locomotion clip, a floor shift over 0.5 m, frames cut at a
    discontinuity."""
    qa = clip_qa(clip)
    out: list[str] = []
    head, lo_hi = qa["upright_head_height_m"], PLAUSIBLE_UPRIGHT_HEAD_M
    if head is not None and (qa["upright_share"] or 0) >= 0.1 and not lo_hi[0] <= head <= lo_hi[1]:
        out.append(f"head at {head:.2f} m when upright (plausible {lo_hi[0]}-{lo_hi[1]} m)")
    share = qa["foot_on_floor_share"] or 0.0
    if (qa["pelvis_speed_m_s"] or 0.0) > LOCOMOTION_SPEED and share < MIN_FOOT_ON_FLOOR:
        out.append(
            f"a foot is on the floor in {share:.0%} of the frames of a locomotion clip (expected >= 20%)"
        )
    shift = facts.get("floor_shift_m")
    if shift is not None and abs(shift) > MAX_FLOOR_SHIFT_M:
        out.append(f"floor shift of {shift:+.2f} m (more than {MAX_FLOOR_SHIFT_M} m)")
    cut = facts.get("trimmed_frames")
    if cut and cut["teleports"]:
        out.append(
            f"{cut['teleports']} root teleport(s): kept the longest continuous stretch "
            f"({cut['start']} leading and {cut['end']} trailing source frames cut)"
        )
    glitch = facts.get("glitches")
    if glitch:
        out.append(
            f"{glitch['frames']} source frame(s) with a joint faster than {MAX_JOINT_SPEED:.0f} m/s "
            f"(up to {glitch['max_joint_speed_m_s']} m/s): glitches in the capture?"
        )
    return out


_SUBJECT = re.compile(r"^(\d{2,3})_\d+")
FOLDER_SUBJECTS = {"indian": "94", "martial": "135"}
"""CMU subjects of folders whose files are renumbered (``cmu_daz_acrnn``: Indian dance and martial arts,
subjects 94 and 135 by their CMU categories; ``../shared/mocap_plus/README.md``)."""


def clip_subject(source: Path) -> str | None:
    """The CMU subject of a source file (``07_01.bvh`` or ``007_01.bvh`` -> ``07``), if its name or a
    known folder says it; None otherwise."""
    m = _SUBJECT.match(source.name)
    if m:
        return f"{int(m.group(1)):02d}"
    for part in reversed(source.parts[:-1]):
        if part in FOLDER_SUBJECTS:
            return FOLDER_SUBJECTS[part]
    return None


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

    @property
    def warned(self) -> list[dict]:
        """Imported clips with QA warnings."""
        return [r for r in self.imported if r.get("qa_warnings")]


def discover(sources: Iterable[str | Path]) -> list[tuple[Path, Path | None]]:
    """Files to import, each with the folder it was found in by a scan (None: named directly, so it is an
    error, not a skip, when it is not motion). ASF skeletons are not listed: their AMC files are."""
    out: list[tuple[Path, Path | None]] = []
    for src in map(Path, sources):
        if src.is_dir():
            out.extend(
                (p, src)
                for p in sorted(src.rglob("*"))
                if p.is_file() and p.suffix.lower() in MOTION_SUFFIXES
            )
        else:
            out.append((src, None))
    return out


def _unique_names(files: Sequence[tuple[Path, Path | None]]) -> list[str]:
    """Readable unique clip names. Scanned files are ``<folder>-<take>``: the first folder below the
    scanned one (or the scanned folder itself) and the file stem, with the folders in between when two
    takes of that folder share a stem. Named files keep their stem, prefixed by the parent folder where
    two collide."""
    names: list[str] = []
    groups: dict[str, list[int]] = {}
    for i, (path, root) in enumerate(files):
        if root is None:
            names.append(clip_name(path))
            continue
        rel = path.relative_to(root)
        top = rel.parts[0] if len(rel.parts) > 1 else root.resolve().name
        groups.setdefault(top, []).append(i)
        names.append("")
    for top, idx in groups.items():
        stems = [clip_name(files[i][0]) for i in idx]
        clash = len(set(stems)) < len(stems)
        for i, stem in zip(idx, stems, strict=True):
            path, root = files[i]
            assert root is not None
            rel = path.relative_to(root)
            middle = list(rel.parts[1:-1]) if len(rel.parts) > 1 else []
            take = "_".join([*middle, stem]) if clash and middle else stem
            names[i] = _safe(f"{top}-{take}")
    dup = {n for n in names if names.count(n) > 1}
    out = [f"{clip_name(p.parent)}_{n}" if n in dup else n for (p, _), n in zip(files, names, strict=True)]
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
    test_subjects: Sequence[str] = (),
    split: str | None = None,
) -> ImportReport:
    """Import files and folders into ``out_dir``: one npz per clip plus ``index.jsonl`` (merged with an
    existing index by clip name). Bad files are listed in the report and never leave a partial npz.
    ``test_subjects`` (CMU subject numbers): also write ``split.json`` holding those subjects out.
    ``split`` (a name of :data:`DATASET_SPLITS`, e.g. ``egoego``): also write ``split.json`` by AMASS
    dataset folder (the first folder below the scanned one)."""
    if test_subjects and split:
        raise ValueError("give test_subjects or split, not both: each writes split.json")
    if split is not None and split not in DATASET_SPLITS:
        raise ValueError(f"unknown split {split!r}: one of {sorted(DATASET_SPLITS)}")
    out_dir = Path(out_dir)
    created = not out_dir.exists()
    out_dir.mkdir(parents=True, exist_ok=True)
    files = discover(sources)
    names = _unique_names(files)
    report = ImportReport()
    for (path, root), name in zip(
        tqdm(files, desc="import", unit="file", disable=not progress), names, strict=True
    ):
        try:
            clip, facts = import_file(path, options, name=name)
        except NotAMotionFile as e:
            (report.skipped if root is not None else report.failed).append((str(path), str(e)))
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
                "folder": name.split("-", 1)[0] if root is not None else path.parent.name,
                "subject": clip_subject(path),
                "licence": clip.licence,
                **facts,
                "qa": clip_qa(clip),
            }
        )
    index_path = out_dir / "index.jsonl"
    if not report.imported and not index_path.exists():
        if created and not any(out_dir.iterdir()):
            out_dir.rmdir()  # nothing imported into a folder this call made: leave no empty index or folder
        return report
    fresh = {r["name"] for r in report.imported}
    kept = [r for r in read_index(index_path) if r["name"] not in fresh and (out_dir / r["file"]).exists()]
    rows = sorted(kept + report.imported, key=lambda r: r["name"])
    write_jsonl_atomic(index_path, rows)
    if test_subjects:
        write_subject_split(out_dir, rows, test_subjects)
    if split is not None:
        write_dataset_split(out_dir, rows, split)
    return report


@dataclass(frozen=True)
class DatasetSplit:
    """A split of AMASS by dataset folder (the folder names of the AMASS download)."""

    train: tuple[str, ...]
    test: tuple[str, ...]
    source: str
    """Where the lists come from."""


DATASET_SPLITS: dict[str, DatasetSplit] = {
    "egoego": DatasetSplit(
        train=(
            "CMU",
            "MPI_Limits",
            "TotalCapture",
            "Eyes_Japan_Dataset",
            "KIT",
            "BioMotionLab_NTroje",
            "BMLmovi",
            "EKUT",
            "ACCAD",
        ),
        test=("MPI_HDM05", "SFU", "MPI_mosh", "Transitions_mocap", "HumanEva"),
        source="the release's utils/data_utils/process_amass_dataset.py (HuMoR train / val + test); "
        "BMLhandball, DanceDB, DFaust_67, SSM_synced, TCD_handMocap are in neither",
    ),
}
"""Named splits for ``egoego import --split``; a dataset folder in neither list is left out of both."""


def write_dataset_split(out_dir: Path, rows: Sequence[dict], name: str) -> Path:
    """``split.json`` by AMASS dataset folder (each index row's ``folder``): ``train`` / ``test`` = the clips
    of :data:`DATASET_SPLITS` ``[name]``'s folders; clips of other folders are listed under ``unused``."""
    spec = DATASET_SPLITS[name]
    side = {f: "train" for f in spec.train} | {f: "test" for f in spec.test}
    out: dict[str, list[str]] = {"train": [], "test": [], "unused": []}
    for r in rows:
        out[side.get(r.get("folder", ""), "unused")].append(r["name"])
    folders = sorted({r.get("folder", "") for r in rows})
    if not out["train"] or not out["test"]:
        raise ClipError(
            f"{out_dir}: the {name} split needs clips in both a train and a test folder; the dataset "
            f"folders found are {folders} (train: {list(spec.train)}, test: {list(spec.test)}): give the AMASS "
            "root folder, so that each clip's first folder below it is its dataset"
        )
    return write_json_atomic(
        out_dir / "split.json",
        {
            **{k: sorted(v) for k, v in out.items()},
            "split": name,
            "train_folders": [f for f in folders if side.get(f) == "train"],
            "test_folders": [f for f in folders if side.get(f) == "test"],
            "source": spec.source,
        },
    )


def write_subject_split(out_dir: Path, rows: Sequence[dict], test_subjects: Sequence[str]) -> Path:
    """``split.json`` with whole CMU subjects held out: ``test`` = clips of ``test_subjects``, ``train`` =
    every other clip (clips of no known subject included), and the subjects of each side."""
    want = {f"{int(s):02d}" for s in test_subjects}
    test = sorted(r["name"] for r in rows if r.get("subject") in want)
    train = sorted(r["name"] for r in rows if r.get("subject") not in want)
    found = {r.get("subject") for r in rows}
    missing = sorted(want - found)
    if missing:
        raise ClipError(
            f"{out_dir}: no clips of test subjects {missing} (subjects found: {sorted(s for s in found if s)})"
        )
    split = {
        "train": train,
        "test": test,
        "test_subjects": sorted(want),
        "train_subjects": sorted(
            {r["subject"] for r in rows if r.get("subject") and r["subject"] not in want}
        ),
    }
    return write_json_atomic(out_dir / "split.json", split)


def summarize_index(rows: Sequence[dict]) -> dict[str, Any]:
    """Aggregate QA over an index: clip count, seconds, and the spread of each QA figure."""
    if not rows:
        return {"clips": 0, "seconds": 0.0}
    keys = [k for k in rows[0]["qa"] if any(r["qa"].get(k) is not None for r in rows)]
    qa = {
        k: np.array([r["qa"][k] for r in rows if r["qa"].get(k) is not None], dtype=np.float64) for k in keys
    }
    return {
        "clips": len(rows),
        "frames": int(sum(r["frames"] for r in rows)),
        "seconds": round(float(sum(r["seconds"] for r in rows)), 2),
        "with_qa_warnings": sum(1 for r in rows if r.get("qa_warnings")),
        **{
            k: {
                "min": round(float(v.min()), 4),
                "median": round(float(np.median(v)), 4),
                "max": round(float(v.max()), 4),
            }
            for k, v in qa.items()
        },
    }
