"""The shared cache of ARES datasets and of per-sequence artifacts (SLAM runs, flow features).

Notebooks 10, 20, 30, 40 (and the benches) ask for "the ARES dataset of these motions with this
:class:`SynthConfig`"; :func:`ensure_dataset` renders it once under
``outputs/cache/ares/<fingerprint>/`` and hands every later caller the same folder. The fingerprint is
a hash of the config and of the motion files (relative names, sizes and, for files up to 8 MB, their
contents), so a changed motion or option gives a new folder and never a stale one.

Per-sequence artifacts that are expensive to recompute (SLAM, optical-flow features) are cached per
(dataset fingerprint, sequence id) under ``outputs/cache/<kind>/<fingerprint>/<sequence id>/``
(:func:`sequence_cache_dir`); the file names inside carry the hash of the settings that made them
(e.g. :func:`egoego_lib.slam.run_slam` names its file after the backend config).

Concurrency: building is serialised by an exclusive file lock next to the folder, so two processes
asking for the same dataset do not render it twice; the generator itself is resumable, so an
interrupted build continues where it stopped.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from egoego_lib.atomic import file_lock, write_json_atomic
from egoego_lib.paths import OUTPUTS, resolve
from egoego_lib.synth.config import SynthConfig
from egoego_lib.synth.dataset import SynthInputError, list_motions, make_plan
from egoego_lib.synth.generator import FORMAT, synthesize

CACHE = OUTPUTS / "cache"
"""Root of every shared cache."""
ARES_CACHE = CACHE / "ares"
COMPLETE = "cache.json"
"""Written into a cached dataset folder once every unit is done (with the build report)."""
_HASH_CONTENT_BELOW = 8 * 1024 * 1024


def motions_fingerprint(motions_dir: str | Path) -> list[list[Any]]:
    """``[relative name, size, sha256 or None]`` of every motion file (content hashed up to 8 MB)."""
    motions_dir = resolve(motions_dir)
    rows = []
    for path in list_motions(motions_dir):
        size = path.stat().st_size
        digest = hashlib.sha256(path.read_bytes()).hexdigest() if size <= _HASH_CONTENT_BELOW else None
        rows.append([path.relative_to(motions_dir).as_posix(), size, digest])
    return rows


def dataset_fingerprint(motions_dir: str | Path, config: SynthConfig) -> str:
    """16 hex digits naming the dataset that ``synthesize(motions_dir, ..., config)`` makes."""
    key = {"format": FORMAT, "config": config.to_json(), "motions": motions_fingerprint(motions_dir)}
    return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16]


def dataset_cache_dir(motions_dir: str | Path, config: SynthConfig, root: str | Path | None = None) -> Path:
    """Where :func:`ensure_dataset` keeps this dataset (it may not exist yet)."""
    return resolve(root or ARES_CACHE) / dataset_fingerprint(motions_dir, config)


def ensure_dataset(
    motions_dir: str | Path,
    config: SynthConfig,
    root: str | Path | None = None,
    shard: tuple[int, int] = (0, 1),
    progress: bool = False,
    folder: str | Path | None = None,
) -> Path:
    """The folder of the ARES dataset of ``motions_dir`` and ``config``, generated first if needed.
    ``folder``: generate it there instead of the cache (e.g. where sharded ``egoego synth --out`` runs
    wrote it; a folder holding another dataset is refused).

    A complete dataset (``cache.json`` present) is returned at once. Otherwise the generator runs
    (``shard`` = (i, n) runs one shard only; the folder is marked complete when a (0, 1) run or the
    last missing shard finishes) and the build report is recorded in ``cache.json``.
    """
    fingerprint = dataset_fingerprint(motions_dir, config)
    folder = resolve(folder) if folder else dataset_cache_dir(motions_dir, config, root)
    if (folder / COMPLETE).is_file():
        made = build_report(folder).get("fingerprint")
        if made != fingerprint:
            raise SynthInputError(
                f"{folder}: holds another ARES dataset (fingerprint {made}, these motions and settings make "
                f"{fingerprint}): give another folder, or the settings it was made with"
            )
        return folder
    with file_lock(folder.parent / f".{folder.name}.lock"):
        if (folder / COMPLETE).is_file():  # another process finished it while we waited
            return folder
        t0 = time.perf_counter()
        report = synthesize(resolve(motions_dir), folder, config, shard=shard, progress=progress)
        if shard == (0, 1) or _all_units_done(folder):
            write_json_atomic(
                folder / COMPLETE,
                {
                    "fingerprint": fingerprint,
                    "motions_dir": str(resolve(motions_dir)),
                    "config_digest": config.digest,
                    "written": report.written,
                    "rejected": report.rejected,
                    "skipped": report.skipped,
                    "seconds": round(time.perf_counter() - t0, 2),
                    "timings": {k: round(v, 2) for k, v in report.timings.items()},
                    "stats": report.stats,
                    "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                },
            )
    return folder


def _all_units_done(folder: Path) -> bool:
    meta = json.loads((folder / "dataset.json").read_text())
    done = sum(1 for d in (folder / "sequences").iterdir() if d.is_dir() and not d.name.startswith("."))
    rejected = sum(1 for p in (folder / "rejects").glob("*.json") if not p.name.startswith("."))
    return done + rejected >= int(meta["units"])


def build_report(dataset_dir: str | Path) -> dict[str, Any]:
    """The build record of a cached dataset (``cache.json``), or {} for a folder made elsewhere."""
    path = resolve(dataset_dir) / COMPLETE
    return json.loads(path.read_text()) if path.is_file() else {}


def dataset_key(dataset_dir: str | Path) -> str:
    """A stable name for any ARES dataset folder: its cache fingerprint, or (for a folder made by
    ``egoego synth`` elsewhere) a hash of its dataset.json identity (format, config, motions, scenes)."""
    folder = resolve(dataset_dir)
    report = build_report(folder)
    if report.get("fingerprint"):
        return str(report["fingerprint"])
    path = folder / "dataset.json"
    if not path.is_file():
        raise FileNotFoundError(
            f"{folder}: not an ARES dataset (no dataset.json); make one with `egoego synth`"
        )
    meta = json.loads(path.read_text())
    ident = {k: meta.get(k) for k in ("format", "config_digest", "motions", "scenes")}
    return "ext-" + hashlib.sha256(json.dumps(ident, sort_keys=True).encode()).hexdigest()[:16]


def sequence_cache_dir(
    dataset_dir: str | Path, sequence_id: str, kind: str, root: str | Path | None = None
) -> Path:
    """``outputs/cache/<kind>/<dataset key>/<sequence id>/``: where per-sequence artifacts of one kind
    (``"slam"``, ``"flow"``...) live. Name the files inside by the hash of the settings that made them."""
    if not kind or "/" in kind or not sequence_id or "/" in sequence_id:
        raise ValueError(f"bad cache kind {kind!r} or sequence id {sequence_id!r}")
    return resolve(root or CACHE) / kind / dataset_key(dataset_dir) / sequence_id


def slam_cache_dir(dataset_dir: str | Path, sequence_id: str, root: str | Path | None = None) -> Path:
    """The ``cache_dir`` to give :func:`egoego_lib.slam.run_slam` for one sequence of a dataset, shared
    by every notebook (the file inside is named after the SLAM backend config)."""
    return sequence_cache_dir(dataset_dir, sequence_id, "slam", root)


def sequence_slam(dataset_dir: str | Path, row: dict[str, Any], config: Any = None) -> Any:
    """pycolmap SLAM (``egoego_lib.slam.command.SlamRun``) of one sequence of an ARES dataset, through the
    shared per-sequence cache (notebook 20 fills it); ``config``: a ``ColmapConfig`` (default: its defaults).
    Evaluation, GravityNet's real-SLAM tracks and the notebooks all read SLAM through here."""
    import warnings

    from egoego_lib.slam.colmap import ColmapBackend, ColmapConfig
    from egoego_lib.slam.command import run_slam

    folder = resolve(dataset_dir)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return run_slam(
            folder / row["path"],
            ColmapBackend(config or ColmapConfig()),
            cache_dir=slam_cache_dir(folder, row["id"]),
        )


def plan_windows(
    motions_dir: str | Path, config: SynthConfig, split: str = "test"
) -> tuple[tuple[str, int, int], ...]:
    """``(clip name, start, stop)`` of every motion window the dataset places in ``split`` scenes, from the
    plan alone (no rendering): a superset of the frames its sequences show. Training configs exclude
    these so that no test motion is trained on."""
    plan = make_plan(resolve(motions_dir), config)
    out = {
        (Path(u.clip).stem, int(u.start), int(u.stop))
        for u in plan.units
        if split == "all" or plan.scenes[u.scene].split == split
    }
    return tuple(sorted(out))


def overlaps(windows: tuple[tuple[str, int, int], ...], clip: str, start: int, stop: int) -> bool:
    """Whether frames [start, stop) of ``clip`` (name without suffix) meet one of ``windows``."""
    return any(c == clip and start < b and a < stop for c, a, b in windows)


@dataclass(frozen=True)
class AresSpec:
    """A dataset given by how to make it (motions + generator config): what training configs name, so a
    run can (re)build its data from its config alone."""

    motions: str = "data_tiny/clips"
    """Folder of native motion clips (repo-relative or absolute)."""
    config: SynthConfig = field(default_factory=lambda: SynthConfig(skip_short=True))
    """The generator config."""
    split: str = "train"
    """Which sequences: ``train``, ``test`` or ``all``."""

    def ensure(self, progress: bool = False) -> Path:
        """The dataset folder (built in the shared cache if missing)."""
        return ensure_dataset(self.motions, self.config, progress=progress)

    def fingerprint(self) -> str:
        return dataset_fingerprint(self.motions, self.config)


__all__ = [
    "ARES_CACHE",
    "CACHE",
    "AresSpec",
    "build_report",
    "dataset_cache_dir",
    "dataset_fingerprint",
    "dataset_key",
    "ensure_dataset",
    "motions_fingerprint",
    "overlaps",
    "plan_windows",
    "sequence_cache_dir",
    "sequence_slam",
    "slam_cache_dir",
]
