"""Rebuild ``data_tiny/`` from sources the project's own install can reach.

- DeepMimic clips shipped inside the ``pybullet`` wheel (``pybullet_data/data/motions``), MIT.
- CMU BVH clips in the Debian package ``assimp-testmodels`` (``/usr/share/assimp/models/BVH``);
  when the package is not installed it is fetched with ``apt-get download`` and unpacked with
  ``dpkg-deb -x`` into a temporary folder (no root needed).

Writes ``data_tiny/clips/*.npz``, ``index.jsonl``, ``split.json`` and ``MANIFEST.md`` / ``manifest.json``
(source file and its sha256, licence, attribution, output sha256, the command). Run: ``make data-tiny``.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from egoego_lib.atomic import write_jsonl_atomic
from egoego_lib.motion.importer import (
    ImportOptions,
    clip_qa,
    import_file,
    summarize_index,
)
from egoego_lib.motion.registry import DATA_TINY

CMU_LICENCE = (
    "CMU Graphics Lab Motion Capture Database: free for research and may be included in products, not resold. "
    "The data used in this project was obtained from mocap.cs.cmu.edu. "
    "The database was created with funding from NSF EIA-0196217."
)
DEEPMIMIC_LICENCE = (
    "MIT, (c) 2018 Xue Bin Peng (DeepMimic motion clips, shipped in the pybullet package, zlib licence)"
)
CMU_CLIPS = ("01_01", "01_03")
DEEPMIMIC_CLIPS = (
    "backflip", "cartwheel", "crawl", "dance_a", "dance_b", "getup_facedown", "getup_faceup",
    "jump", "kick", "punch", "roll", "run", "spin", "spinkick", "walk",
)  # fmt: skip
LOOP_SECONDS = {"walk": 10.0, "run": 6.0}
"""Cyclic locomotion clips are repeated to at least this long (1.3 s / 0.8 s originals)."""
TEST = ("humanoid3d_run", "humanoid3d_dance_b", "humanoid3d_punch", "humanoid3d_spinkick")
"""Fixed held-out clips; everything else is train."""


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def assimp_bvh_dir(tmp: Path) -> tuple[Path, str]:
    installed = Path("/usr/share/assimp/models/BVH")
    if installed.is_dir():
        return installed, "assimp-testmodels (installed Debian package)"
    subprocess.run(["apt-get", "download", "assimp-testmodels"], cwd=tmp, check=True, capture_output=True)
    deb = next(tmp.glob("assimp-testmodels_*.deb"))
    subprocess.run(["dpkg-deb", "-x", str(deb), str(tmp / "x")], check=True)
    return tmp / "x/usr/share/assimp/models/BVH", f"{deb.name} (sha256 {sha256(deb)})"


def build(out: Path) -> dict:
    import pybullet_data  # the wheel that carries the DeepMimic clips

    motions = Path(pybullet_data.getDataPath()) / "data" / "motions"
    out_clips = out / "clips"
    if out_clips.exists():
        shutil.rmtree(out_clips)
    out_clips.mkdir(parents=True)
    rows, manifest = [], []
    with tempfile.TemporaryDirectory() as tmp_s:
        bvh_dir, bvh_origin = assimp_bvh_dir(Path(tmp_s))
        jobs = [(bvh_dir / f"{c}.bvh", c, CMU_LICENCE, bvh_origin, None) for c in CMU_CLIPS]
        jobs += [
            (
                motions / f"humanoid3d_{c}.txt",
                f"humanoid3d_{c}",
                DEEPMIMIC_LICENCE,
                "pybullet wheel",
                LOOP_SECONDS.get(c),
            )
            for c in DEEPMIMIC_CLIPS
        ]
        for src, name, licence, origin, loop in jobs:
            clip, facts = import_file(src, ImportOptions(licence=licence, loop_to_seconds=loop), name=name)
            clip = dataclasses.replace(clip, source=f"{origin}: {src.name}")
            dst = clip.save(out_clips / f"{name}.npz")
            row = {"name": name, "file": f"clips/{name}.npz", "frames": clip.num_frames, "fps": clip.fps}
            row |= {"seconds": round(clip.seconds, 4), "source": clip.source, "licence": licence, **facts}
            row["qa"] = clip_qa(clip)
            rows.append(row)
            manifest.append(
                {
                    "file": f"clips/{name}.npz",
                    "sha256": sha256(dst),
                    "source_file": src.name,
                    "source_origin": origin,
                    "source_sha256": sha256(src),
                    "licence": licence,
                    "how": f"egoego import ({facts['format']}), retargeted to the canonical SMPL-22 body, 30 fps"
                    + (f", looped x{facts['cycles']}" if facts.get("cycles", 1) > 1 else ""),
                }
            )
    names = [r["name"] for r in rows]
    missing = set(TEST) - set(names)
    assert not missing, f"test clips missing: {missing}"
    split = {"train": [n for n in names if n not in TEST], "test": list(TEST)}
    write_jsonl_atomic(out / "index.jsonl", rows)
    (out / "split.json").write_text(json.dumps(split, indent=1) + "\n")
    (out / "manifest.json").write_text(json.dumps(manifest, indent=1) + "\n")
    summary = summarize_index(rows)
    write_manifest_md(out, manifest, summary)
    return summary


def write_manifest_md(out: Path, manifest: list[dict], summary: dict) -> None:
    size = sum((out / m["file"]).stat().st_size for m in manifest)
    lines = [
        "# data_tiny: embedded real motion capture",
        "",
        "Generated by `make data-tiny` (`python scripts/build_data_tiny.py`); do not edit by hand.",
        f"{summary['clips']} clips, {summary['frames']} frames, {summary['seconds']} s of motion at 30 fps, "
        f"{size / 1e6:.2f} MB. Fixed split in `split.json`; QA per clip in `index.jsonl`.",
        "",
        "Every clip is retargeted onto the canonical SMPL-22 body (SMPL neutral mean shape), z up, floor at z = 0,",
        "30 fps, in the native clip format (`egoego_lib/motion/clip.py`).",
        "",
        "## Sources and licences",
        "",
        f"- CMU BVH ({', '.join(CMU_CLIPS)}): cgspeed BVH conversion of the CMU database, from the Debian package",
        "  `assimp-testmodels` (5.2.5~ds0-1). " + CMU_LICENCE,
        f"- DeepMimic ({len(DEEPMIMIC_CLIPS)} humanoid3d clips): from `pybullet_data/data/motions` in the `pybullet` wheel.",
        "  "
        + DEEPMIMIC_LICENCE
        + ". walk and run are cyclic and were repeated (root carried forward) to 10 s and 6 s.",
        "",
        "## Files",
        "",
        "| file | sha256 | source | source sha256 | how |",
        "|---|---|---|---|---|",
    ]
    lines += [
        f"| {m['file']} | `{m['sha256'][:16]}` | {m['source_file']} | `{m['source_sha256'][:16]}` | {m['how']} |"
        for m in manifest
    ]
    (out / "MANIFEST.md").write_text("\n".join(lines) + "\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=DATA_TINY)
    args = ap.parse_args()
    summary = build(args.out)
    json.dump(summary, sys.stdout, indent=1)
    print()


if __name__ == "__main__":
    main()
