"""Train (or reuse) the stage-2 diffusion model of the accuracy benchmark and ship it as the default weights.

    python scripts/train_default_weights.py [--out weights/stage2_diffusion]

The model is the benchmark's (``egoego_lib.eval.stage2.corpus_benchmark_config("diffusion")``): trained on
data_tiny's train split and the train split of ``../shared/mocap`` + ``../shared/mocap_plus`` (CMU subjects
05, 06 and 08 held out so that its accuracy is measured, and the Reallusion CC folder left out because its
conversion states no licence). Writes ``OUT/last.pt`` (EMA weights, config, normalizer, provenance; no
optimiser state), ``OUT/config.json`` and ``OUT/PROVENANCE.md`` (data with every clip name, config hash,
git state, the command, the CMU acknowledgement).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from egoego_lib.eval.stage2 import (
    BENCH_RUNS,
    CORPUS,
    NOT_SHIPPABLE_FOLDERS,
    TEST_SUBJECTS,
    corpus_benchmark_config,
    ensure_corpus,
)
from egoego_lib.models import build_model, num_parameters
from egoego_lib.pipeline.registry import DEFAULT_RUNS, slim_checkpoint
from egoego_lib.train import cached_run, load_run
from egoego_lib.train.checkpoint import read_checkpoint

CMU_ACK = (
    "The data used in this project was obtained from mocap.cs.cmu.edu. The database was created with "
    "funding from NSF EIA-0196217."
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=DEFAULT_RUNS["diffusion"])
    args = ap.parse_args()
    corpus = ensure_corpus()
    cfg = corpus_benchmark_config("diffusion", corpus)
    run = cached_run(cfg, BENCH_RUNS)
    ckpt = read_checkpoint(run)
    loaded = load_run(run)
    import re

    clips = sorted(
        {re.sub(r"( \((mirrored|x[0-9.]+)\))+$", "", c) for c in ckpt.get("data", {}).get("clips", [])}
    )
    index = {
        json.loads(line)["name"]: json.loads(line)
        for line in (CORPUS / "index.jsonl").read_text().splitlines()
        if line.strip()
    }
    folders = sorted({index[c]["folder"] for c in clips if c in index})
    bad = [f for f in folders if f in NOT_SHIPPABLE_FOLDERS]
    if bad:
        sys.exit(f"refusing to ship: the run trained on {bad}, whose weights may not be committed")
    note = {
        "trained_by": "scripts/train_default_weights.py",
        "config_fingerprint": cfg.fingerprint(),
        "git": ckpt.get("provenance", {}).get("git"),
        "steps": loaded.step,
        "corpus_folders": folders,
        "test_subjects_held_out": list(TEST_SUBJECTS),
    }
    path = slim_checkpoint(run, args.out, note)
    mb = path.stat().st_size / 1e6
    prov = ckpt.get("provenance", {})
    lines = [
        "# Default stage-2 weights (`--run default`)",
        "",
        "The diffusion model of `bench/bench_stage2_accuracy.py`, head-relative representation, tiny",
        f"architecture ({num_parameters(build_model(cfg.model)):,} parameters), {loaded.step} optimiser steps at batch "
        f"{cfg.batch_size}; EMA weights only ({mb:.1f} MB).",
        "",
        "## Trained on",
        "",
        "- `data_tiny/` train split (CMU 01_01/01_03 from the Debian package assimp-testmodels; DeepMimic clips",
        "  from the pybullet wheel, MIT, (c) 2018 Xue Bin Peng; see data_tiny/MANIFEST.md);",
        "- the train split of `../shared/mocap` and `../shared/mocap_plus` imported with `egoego import`:",
        f"  folders {', '.join(f'`{f}`' for f in folders)}; CMU subjects {', '.join(TEST_SUBJECTS)} held out whole",
        "  (the benchmark's test set), `cmu_iclone_cc/` left out (its conversion states no licence, so no",
        "  weights trained on it are committed; see ../shared/mocap_plus/README.md).",
        "- augmentation: left/right mirror, speeds 0.8x and 1.25x, random yaw.",
        "",
        f"Clips ({len(clips)}): " + ", ".join(clips),
        "",
        "## Recipe",
        "",
        "```bash",
        "egoego import ../shared/mocap ../shared/mocap_plus --out outputs/mocap_train --test-subjects 05 06 08",
        "python scripts/train_default_weights.py",
        "```",
        "",
        f"Config fingerprint `{cfg.fingerprint()}`; trained from git `{prov.get('git')}`"
        + (" with uncommitted changes (recorded in the run's git.diff)" if prov.get("dirty") else "")
        + f"; torch {prov.get('versions', {}).get('torch', '?')}; {prov.get('created', '')}.",
        "",
        "## Licence and attribution",
        "",
        "CMU Graphics Lab Motion Capture Database: free for research, may be included in products, not resold.",
        CMU_ACK,
        "DeepMimic motion clips: MIT licence, (c) 2018 Xue Bin Peng. CMU conversions: cgspeed (DAZ), Zhou et al.",
        "(Auto-Conditioned RNN, MIT), arpspoof/Jump (MIT).",
        "",
    ]
    (args.out / "PROVENANCE.md").write_text("\n".join(lines))
    print(f"{path} ({mb:.1f} MB) from {run}")


if __name__ == "__main__":
    main()
