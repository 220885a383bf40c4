"""What produced a metrics JSON, and whether the current code, config and data would produce the same.

Every evaluation (:func:`~egoego_lib.eval.stage1.evaluate_stage1`, ``evaluate_stage2``,
``evaluate_pipeline``) writes ``_meta["fingerprint"]``:

- ``code``: sha256 of the source of every ``egoego_lib`` module that can change a number (everything but
  rendering, plotting, the study and the CLI), so an uncommitted edit counts too; ``git`` and ``dirty``
  are recorded beside it for a person to read;
- ``config``: sha256 of the evaluation's own settings and the runs it used (their cache folders,
  ``<kind>-<hash of config and training data>``), with ``runs`` listing those folder names;
- ``data``: sha256 of the evaluated data (an ARES dataset's identity, or the clips' names, sizes and
  content), with ``data_source`` saying how to recompute it.

:func:`stale_reasons` recomputes each part now and says, in words, which one differs.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from collections.abc import Iterable, Mapping
from functools import lru_cache
from pathlib import Path
from typing import Any

from egoego_lib.atomic import json_safe
from egoego_lib.paths import REPO_ROOT, resolve
from egoego_lib.train.provenance import git_state

PACKAGE = REPO_ROOT / "egoego_lib"
NOT_METRICS_CODE: tuple[str, ...] = (
    "viz/",
    "study/",
    "export/",
    "cli.py",
    "infer.py",
    "workbook/",
    "progress.py",
    "eval/tables.py",
    "eval/results.py",
    "eval/report.py",
    "eval/targets.py",
    "eval/fingerprint.py",
    "eval/paper_numbers.py",
)
"""Modules (relative to ``egoego_lib/``) that render or report numbers but cannot change them."""


def _digest(obj: Any) -> str:
    text = json.dumps(obj, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def jsonable(obj: Any) -> Any:
    """Dataclasses (nested) as dicts, paths and numpy values as :func:`~egoego_lib.atomic.json_safe`
    writes them, anything else as its ``str``: something :func:`json.dumps` takes."""

    def other(o: Any) -> Any:
        if dataclasses.is_dataclass(o) and not isinstance(o, type):
            return jsonable(dataclasses.asdict(o))
        return str(o)

    return json_safe(obj, fallback=other)


def code_files(package: Path = PACKAGE) -> list[Path]:
    """The modules whose source :func:`code_hash` covers, sorted."""
    out = []
    for p in sorted(package.rglob("*.py")):
        rel = p.relative_to(package).as_posix()
        if not any(rel == x or rel.startswith(x) for x in NOT_METRICS_CODE):
            out.append(p)
    return out


@lru_cache(maxsize=4)
def code_hash(package: Path = PACKAGE) -> str:
    h = hashlib.sha256()
    for p in code_files(package):
        h.update(p.relative_to(package).as_posix().encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def data_digest(source: Mapping[str, Any]) -> str:
    """The digest of ``source`` (``{"kind": "ares", "path", "split"}`` or ``{"kind": "clips", "path",
    "split", "clips"}``) as the data there is now."""
    kind, path = source["kind"], resolve(source["path"])
    if kind == "ares":
        from egoego_lib.synth.cache import dataset_key

        return _digest({"dataset": dataset_key(path), "split": source.get("split")})
    if kind == "clips":
        from egoego_lib.motion.registry import clip_paths

        paths = clip_paths(path, source.get("split", "all"))
        chosen = source.get("clips")
        keep = None if chosen is None else set(chosen)
        rows = [
            [p.stem, hashlib.sha256(p.read_bytes()).hexdigest()]
            for p in paths
            if keep is None or p.stem in keep
        ]
        return _digest({"clips": rows, "split": source.get("split")})
    raise ValueError(f"unknown data source kind {kind!r} (ares or clips)")


def run_name(path: str | Path) -> str:
    """A run's folder name (``<kind>-<hash>`` for a cached run) from its folder or checkpoint file."""
    p = Path(path)
    return p.parent.name if p.suffix == ".pt" else p.name


def fingerprint(settings: Any, runs: Iterable[str | Path], data_source: Mapping[str, Any]) -> dict[str, Any]:
    """The ``_meta["fingerprint"]`` of an evaluation with ``settings`` (its config dataclass(es)), the run
    folders ``runs``, on ``data_source`` (see :func:`data_digest`)."""
    names = sorted(run_name(r) for r in runs)
    return {
        "code": code_hash(),
        "config": _digest({"settings": jsonable(settings), "runs": names}),
        "runs": names,
        "data": data_digest(data_source),
        "data_source": {k: (str(v) if isinstance(v, Path) else v) for k, v in data_source.items()},
        **git_state(),
    }


def stale_reasons(metrics: Mapping[str, Any], expected_runs: Iterable[str] | None = None) -> list[str]:
    """Why ``metrics`` may not be what the current code, config and data give ([] when nothing differs).

    ``expected_runs``: the run folder names the current config would use (None: not checked)."""
    fp = (metrics.get("_meta") or {}).get("fingerprint")
    if not fp:
        return ["it has no fingerprint (written before fingerprints were recorded, or by hand)"]
    out = []
    if fp.get("code") != code_hash():
        out.append(
            f"the code changed (metrics from code {fp.get('code')} at git {str(fp.get('git'))[:10]}"
            f"{' + uncommitted edits' if fp.get('dirty') else ''}; the code here is {code_hash()})"
        )
    if expected_runs is not None:
        missing = sorted(set(expected_runs) - set(fp.get("runs", [])))
        if missing:
            out.append(
                f"the config changed: the current config uses run(s) {', '.join(missing)}, the metrics "
                f"used {', '.join(fp.get('runs', [])) or 'none'}"
            )
    try:
        now = data_digest(fp["data_source"])
    except (FileNotFoundError, KeyError, ValueError) as e:
        out.append(f"its data cannot be read now ({e})")
    else:
        if now != fp.get("data"):
            out.append(
                f"the data changed ({fp['data_source'].get('path')}: {fp.get('data')} then, {now} now)"
            )
    return out


__all__ = ["code_files", "code_hash", "data_digest", "fingerprint", "jsonable", "run_name", "stale_reasons"]
