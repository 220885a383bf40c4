"""Benchmark of stage 1 (the hybrid head pose) on ARES-tiny's test split: Tables 2 and 4, both protocols.

Target (issue "Stage 1"): the paper's relations hold on ARES-tiny test,
T_head(full) < T_head(SLAM+S) < T_head(SLAM) and O_head(full) < O_head(SLAM). The script prints the
numbers and says for each relation and protocol whether it holds; it exits 1 when one does not
(``--no-fail`` to only report).

ARES-tiny is built in the shared cache if missing (``egoego_lib.train.config.STAGE1_EVAL``); the tiny
GravityNet and HeadNet runs come from the run cache (trained first if missing; that time is reported
separately from the evaluation's).

    python bench/bench_stage1.py [--json outputs/bench/stage1.json] [--gravity-mode first|average] [--no-fail]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from egoego_lib.eval.targets import Target, add_no_fail_flag, finish


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--json", type=Path, default=Path("outputs/bench/stage1.json"))
    parser.add_argument("--gravity-mode", choices=("first", "average"), default="first")
    add_no_fail_flag(parser)
    args = parser.parse_args()

    from egoego_lib.atomic import write_json_atomic
    from egoego_lib.eval.stage1 import evaluate_stage1, relations_markdown, table2_markdown, table4_markdown
    from egoego_lib.paths import resolve
    from egoego_lib.pipeline import Stage1Options
    from egoego_lib.pipeline.stage1 import default_models
    from egoego_lib.train.config import STAGE1_EVAL

    t0 = time.perf_counter()
    dataset = STAGE1_EVAL.ensure(progress=True)
    models = default_models()
    t1 = time.perf_counter()
    metrics, results = evaluate_stage1(
        dataset, models, "test", options=Stage1Options(gravity_mode=args.gravity_mode), progress=True
    )
    t2 = time.perf_counter()
    write_json_atomic(resolve(args.json), metrics)
    print(f"ARES-tiny test: {len(results)} sequences ({', '.join(r.id for r in results)})")
    print(f"dataset + models (cached or trained): {t1 - t0:.1f} s; evaluation: {t2 - t1:.1f} s")
    print("\nTable 4\n" + table4_markdown(metrics))
    print("\nTable 2\n" + table2_markdown(metrics))
    print("\nRelations\n" + relations_markdown(metrics))
    d = metrics["_diagnostics"]
    print(
        f"\nHeadNet |scale err| {d['abs_scale_rel_err']:.3f}, omega err {d['omega_err_deg_s']:.1f} deg/s; "
        f"gravity err GravityNet {d['gravity_err_deg']:.1f} deg vs level prior {d['level_prior_err_deg']:.1f} deg; "
        f"SLAM ATE {d['slam_ate_percent']:.2f} % of path, coverage {d['slam_coverage']:.3f}"
    )
    print(f"metrics JSON: {resolve(args.json)}")
    targets = [
        Target(r["holds"], f"{protocol}: {name} ({r['lhs']:.3f} vs {r['rhs']:.3f})")
        for protocol, rs in metrics["_relations"].items()
        for name, r in rs.items()
    ]
    return finish(targets, no_fail=args.no_fail)


if __name__ == "__main__":
    raise SystemExit(main())
