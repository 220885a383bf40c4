"""Planning an ARES dataset (scenes, split, work units) and indexing what was written.

Layout of a dataset folder::

    dataset.json            config, scenes with their split, motion files, versions
    manifest.jsonl          one line per finished sequence (rebuilt from the folders)
    rejects.jsonl           one line per rejected window (rebuilt from rejects/)
    stats.json              sequences, frames and rejects by reason, per split
    sequences/<id>/         video.mp4 depth.npz motion.npz camera.json camera_trajectory.npz
                            scene.json meta.json [flow.npz]
    rejects/<id>.json       why a window gave no sequence

A sequence folder is written under a hidden temporary name and renamed into place when complete,
so a folder under its final name is always complete; a resumed run skips units whose sequence
folder or reject file exists. Every shard rebuilds the three index files from the folders when it
finishes, so they are complete once the last shard is done (or after :func:`rebuild_index`).

Work units: every motion clip is cut into windows (:func:`~egoego_lib.scene.placement.motion_windows`);
the windows are shuffled with the seed and dealt round-robin to the scenes (``copies`` scenes per
window). The split is by scene: ``round(test_fraction * N)`` scenes (at least one when there are
two or more) are held out as unseen test scenes, as the paper's 5 of 18 Replica scenes.
"""

from __future__ import annotations

import json
import zipfile
import zlib
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from egoego_lib.atomic import write_json_atomic, write_jsonl_atomic
from egoego_lib.scene.mesh_scene import SCENE_SUFFIXES
from egoego_lib.scene.placement import motion_windows
from egoego_lib.synth.config import SynthConfig

Split = Literal["train", "test"]


class SynthInputError(ValueError):
    """Bad generator input (motions, scenes, output folder); the message names the file."""


@dataclass(frozen=True)
class SceneSpec:
    scene_id: str
    kind: Literal["procedural", "file"]
    seed: int
    path: str | None
    split: Split


@dataclass(frozen=True)
class WorkUnit:
    unit_id: str
    clip: str
    """Motion file, relative to the motions folder."""
    start: int
    stop: int
    scene: int
    """Index into the plan's scenes."""

    @property
    def seed_words(self) -> int:
        return zlib.crc32(self.unit_id.encode())


@dataclass(frozen=True)
class Plan:
    scenes: list[SceneSpec]
    units: list[WorkUnit]
    motions: list[str]
    input_rejects: list[dict[str, Any]]
    """Motions that gave no window at all (``skip_short``)."""

    def shard(self, index: int, count: int) -> list[WorkUnit]:
        """This shard's units (every ``count``-th), grouped by scene so each scene is built once."""
        mine = [u for k, u in enumerate(self.units) if k % count == index]
        return sorted(mine, key=lambda u: (u.scene, u.unit_id))


def parse_shard(shard: str) -> tuple[int, int]:
    """``"i/n"`` -> (i, n) with 0 <= i < n."""
    try:
        i, n = (int(x) for x in shard.split("/"))
    except ValueError:
        raise SynthInputError(f"shard must look like 'i/n' (e.g. 0/4), got {shard!r}") from None
    if not 0 <= i < n:
        raise SynthInputError(f"shard {shard!r}: need 0 <= i < n")
    return i, n


def clip_frames(path: Path) -> int:
    """Frame count of a native clip from its ``joints`` header, without loading the arrays."""
    try:
        with zipfile.ZipFile(path) as zf, zf.open("joints.npy") as f:
            version = np.lib.format.read_magic(f)
            reader = (
                np.lib.format.read_array_header_1_0
                if version == (1, 0)
                else np.lib.format.read_array_header_2_0
            )
            shape, _, _ = reader(f)
    except KeyError:
        raise SynthInputError(f"{path}: not a native motion clip (no 'joints' array)") from None
    except (OSError, zipfile.BadZipFile, ValueError) as e:
        raise SynthInputError(f"{path}: unreadable motion clip ({e})") from e
    if len(shape) != 3 or shape[0] == 0:
        raise SynthInputError(f"{path}: empty motion clip (joints shape {shape})")
    return int(shape[0])


def list_motions(motions: Path) -> list[Path]:
    if not motions.is_dir():
        raise SynthInputError(f"{motions}: motions folder not found")
    files = sorted(p for p in motions.rglob("*.npz") if not p.name.startswith("."))
    if not files:
        raise SynthInputError(f"{motions}: no .npz motion clips (native MotionClip files) found")
    return files


def scene_split(n: int, seed: int, test_fraction: float) -> list[Split]:
    """Which of ``n`` scenes are held out for test (deterministic in the seed)."""
    n_test = round(test_fraction * n)
    if n >= 2 and test_fraction > 0:
        n_test = min(max(n_test, 1), n - 1)
    else:
        n_test = 0
    order = np.random.default_rng([seed, 0x5E1]).permutation(n)
    test = set(order[:n_test].tolist())
    return ["test" if k in test else "train" for k in range(n)]


def _safe(name: str) -> str:
    out = "".join(c if c.isalnum() or c in "-_." else "_" for c in name)
    return out.strip("._") or "clip"


def make_plan(motions: Path, config: SynthConfig) -> Plan:
    """Scenes, their split and every (window, scene) work unit of a dataset."""
    files = list_motions(motions)
    specs: list[tuple[str, Literal["procedural", "file"], int, str | None]] = []
    for k in range(config.scenes):
        specs.append(
            (
                f"proc{k:03d}",
                "procedural",
                int(np.random.SeedSequence([config.seed, k]).generate_state(1)[0]),
                None,
            )
        )
    for k, path in enumerate(config.scene_files):
        if not Path(path).is_file():
            raise SynthInputError(f"{path}: scene file not found")
        if Path(path).suffix.lower() not in SCENE_SUFFIXES:
            raise SynthInputError(f"{path}: unknown scene file type; use one of {', '.join(SCENE_SUFFIXES)}")
        specs.append((f"file{k:03d}-{_safe(Path(path).stem)}", "file", config.seed, str(path)))
    if not specs:
        raise SynthInputError("no scenes: give --scenes N (N > 0) or --scene-files")
    splits = scene_split(len(specs), config.seed, config.test_fraction)
    scenes = [
        SceneSpec(sid, kind, seed, path, split)
        for (sid, kind, seed, path), split in zip(specs, splits, strict=True)
    ]

    windows: list[tuple[str, int, int]] = []
    input_rejects: list[dict[str, Any]] = []
    shortest = config.placement.shortest_window
    rel_names = []
    for path in files:
        rel = path.relative_to(motions).as_posix()
        rel_names.append(rel)
        n = clip_frames(path)
        if n < shortest:
            if not config.skip_short:
                raise SynthInputError(
                    f"{path}: motion too short ({n} frames < {shortest} = min_frames + drop_frames); "
                    "remove it, or pass --skip-short to record it as a reject and go on"
                )
            input_rejects.append(
                {
                    "id": _safe(rel.removesuffix(".npz")),
                    "clip": rel,
                    "reason": "motion_too_short",
                    "frames": n,
                }
            )
            continue
        windows.extend((rel, a, b) for a, b in motion_windows(n, config.placement))
    copies = min(config.copies, len(scenes))
    order = np.random.default_rng([config.seed, 0xA55]).permutation(len(windows))
    units = []
    for rank, w in enumerate(order.tolist()):
        rel, a, b = windows[w]
        for c in range(copies):
            s = (rank * copies + c) % len(scenes)
            unit_id = f"{scenes[s].scene_id}-{_safe(rel.removesuffix('.npz'))}-f{a:06d}"
            units.append(WorkUnit(unit_id, rel, a, b, s))
    units.sort(key=lambda u: u.unit_id)
    return Plan(scenes=scenes, units=units, motions=rel_names, input_rejects=input_rejects)


def rebuild_index(out: Path) -> dict[str, Any]:
    """Rewrite manifest.jsonl, rejects.jsonl and stats.json from the finished folders; return the stats."""
    out = Path(out)
    seq_dir, rej_dir = out / "sequences", out / "rejects"
    manifest = []
    if seq_dir.is_dir():
        for d in sorted(seq_dir.iterdir()):
            if d.is_dir() and not d.name.startswith("."):
                manifest.append(json.loads((d / "meta.json").read_text())["manifest"])
    rejects = []
    if rej_dir.is_dir():
        rejects = [
            json.loads(p.read_text()) for p in sorted(rej_dir.glob("*.json")) if not p.name.startswith(".")
        ]
    write_jsonl_atomic(out / "manifest.jsonl", manifest)
    write_jsonl_atomic(out / "rejects.jsonl", rejects)
    stats = dataset_stats(manifest, rejects)
    write_json_atomic(out / "stats.json", stats)
    return stats


def dataset_stats(manifest: list[dict[str, Any]], rejects: list[dict[str, Any]]) -> dict[str, Any]:
    """Sequences, frames, hours and rejects by reason, overall and per split."""
    out: dict[str, Any] = {"sequences": len(manifest), "frames": int(sum(m["frames"] for m in manifest))}
    fps = manifest[0]["fps"] if manifest else 30.0
    out["hours"] = round(out["frames"] / fps / 3600.0, 4)
    for split in ("train", "test"):
        rows = [m for m in manifest if m["split"] == split]
        out[split] = {
            "sequences": len(rows),
            "frames": int(sum(m["frames"] for m in rows)),
            "scenes": sorted({m["scene"] for m in rows}),
        }
    out["cut_reasons"] = dict(sorted(Counter(m["cut_reason"] for m in manifest).items()))
    out["rejects"] = len(rejects)
    out["rejects_by_reason"] = dict(sorted(Counter(r["reason"] for r in rejects).items()))
    out["mean_frames"] = round(out["frames"] / max(1, len(manifest)), 2)
    return out


def load_manifest(out: Path) -> list[dict[str, Any]]:
    path = Path(out) / "manifest.jsonl"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no manifest; run the generator (egoego synth) first")
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
