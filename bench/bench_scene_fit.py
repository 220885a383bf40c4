"""How much of a long real walk a procedural scene holds: one room (ARES-tiny's shapes) against a suite of
rooms joined by corridors (issue 19 item 1, ``ProceduralSceneConfig.shapes=("suite",)``).

For the real captures of the corpus (``../shared/mocap`` + ``../shared/mocap_plus``, imported once into
outputs/) that cover the most floor (the diagonal of the pelvis's horizontal bounding box), each clip whole
is one window; in each of
``--scenes`` scenes of each kind, the placement filter (:class:`egoego_lib.scene.placement.Placer`, 10
random placements) keeps the frames before the first penetration or step off the floor, and the best of
the tries counts. Prints, per kind, the mean seconds kept, the share of each clip kept (an uncut clip loses
its last ``drop_frames`` too), and how many clips were not cut.

Targets: the suites hold at least as many clips uncut as the rooms, and at least as many seconds on average.
Exits 1 when one is missed (``--no-fail`` to only report); skipped when the corpus is not on this machine.

    python bench/bench_scene_fit.py [--clips 12] [--scenes 6] [--json outputs/bench/scene_fit.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from egoego_lib.conventions import PELVIS
from egoego_lib.eval.report import markdown_table
from egoego_lib.eval.stage2 import CORPUS_SOURCES, ensure_corpus
from egoego_lib.eval.targets import Target, add_no_fail_flag, finish, skip_unless_present
from egoego_lib.motion.clip import MotionClip
from egoego_lib.progress import tqdm
from egoego_lib.scene.body import capsule_body
from egoego_lib.scene.placement import PlacementConfig, Placer
from egoego_lib.scene.procedural import ProceduralSceneConfig, make_procedural_scene


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--clips", type=int, default=12)
    ap.add_argument("--scenes", type=int, default=6)
    ap.add_argument("--json", type=Path, default=Path("outputs/bench/scene_fit.json"))
    add_no_fail_flag(ap)
    args = ap.parse_args()
    skip_unless_present(CORPUS_SOURCES, "the real-capture corpus is not here")
    corpus = ensure_corpus()
    clips = [MotionClip.load(p) for p in sorted(corpus.glob("*.npz"))]

    def travel(c: MotionClip) -> float:
        """The diagonal of the pelvis's horizontal bounding box: how much floor the clip covers."""
        return float(np.linalg.norm(np.ptp(c.joints[:, PELVIS, :2], axis=0)))

    clips = sorted(clips, key=travel, reverse=True)[: args.clips]
    kinds = {
        "room (ARES-tiny shapes)": ProceduralSceneConfig(),
        "suite (rooms + corridors)": replace(ProceduralSceneConfig(), shapes=("suite",)),
    }
    rows, out = [], {}
    body = capsule_body(PlacementConfig().point_spacing)  # one body for every placer
    t0 = time.perf_counter()
    for name, cfg in kinds.items():
        scenes = [make_procedural_scene(1000 + s, cfg) for s in range(args.scenes)]
        kept, whole = [], 0
        for clip in tqdm(clips, desc=name):
            placement = PlacementConfig(window=clip.num_frames, min_frames=1)
            best = max(
                Placer(scene, placement, body).longest(clip, np.random.default_rng(s)).cut.keep
                for s, scene in enumerate(scenes)
            )
            kept.append(best / clip.fps)
            whole += best >= clip.num_frames - placement.drop_frames
        length = np.array([c.num_frames / c.fps for c in clips])
        share = np.array(kept) / length
        out[name] = {"kept_s": kept, "share": share.tolist(), "whole": whole}
        rows.append((name, f"{np.mean(kept):.1f}", f"{100 * share.mean():.0f}%", f"{whole}/{len(clips)}"))
    print(
        f"{len(clips)} clips, {np.mean([c.num_frames / c.fps for c in clips]):.1f} s long on average, "
        f"covering {np.mean([travel(c) for c in clips]):.1f} m (bounding-box diagonal); {args.scenes} scenes per kind; "
        f"{time.perf_counter() - t0:.0f} s"
    )
    print(markdown_table(("scenes", "mean seconds kept", "share of the clip kept", "not cut"), rows))
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps({"clips": [c.name for c in clips], **out}, indent=1))
    room, suite = (out[k] for k in kinds)
    mean = {k: float(np.mean(v["kept_s"])) for k, v in out.items()}
    m_room, m_suite = (mean[k] for k in kinds)
    targets = [
        Target(
            suite["whole"] >= room["whole"],
            f"clips not cut: suites {suite['whole']} >= rooms {room['whole']}",
        ),
        Target(m_suite >= m_room, f"mean seconds kept: suites {m_suite:.1f} >= rooms {m_room:.1f}"),
    ]
    return finish(targets, no_fail=args.no_fail)


if __name__ == "__main__":
    sys.exit(main())
