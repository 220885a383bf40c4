"""Benchmark of stage 1 (the hybrid head pose) on ARES-tiny's test split: Tables 2 and 4, both protocols.

Target (issue "Stage 1"): the paper's relations hold on ARES-tiny test,
T_head(full) < T_head(SLAM+S) < T_head(SLAM) and O_head(full) < O_head(SLAM); beyond the paper (issue 19
item 5), the fused rotation's O_head is at least as good as the better of SLAM's and HeadNet's; GravityNet
on the test sequences' real SLAM (item 3): median error <= 10 degrees and below the level-first-frame
prior's. The script prints the numbers and says for each relation and protocol whether it holds; it exits 1 when one does not
(``--no-fail`` to only report).

HeadNet's per-pair encoders (issue 19 item 4): ``--encoders features cnn`` (the default) evaluates the
tiny HeadNet with the hand-made flow features and with a CNN trained end to end over the dense flow field,
each trained with the same recipe; tables and targets are those of the first, a comparison table shows all.

ARES-tiny is built in the shared cache if missing (``egoego_lib.train.config.STAGE1_EVAL``); the tiny
GravityNet and HeadNet runs come from the run cache (trained first if missing; that time is reported
separately from the evaluation's).

    python bench/bench_stage1.py [--json outputs/bench/stage1.json] [--gravity-mode first|average]
        [--encoders features cnn cnn+features] [--no-fail]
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
    parser.add_argument("--gravity-mode", choices=("first", "average", "ensemble"), default="first")
    parser.add_argument(
        "--encoders", nargs="+", choices=("features", "cnn", "cnn+features"), default=["features", "cnn"]
    )
    add_no_fail_flag(parser)
    args = parser.parse_args()

    from egoego_lib.atomic import write_json_atomic
    from egoego_lib.eval.report import markdown_table
    from egoego_lib.eval.stage1 import (
        evaluate_stage1,
        fused_markdown,
        relations_markdown,
        table2_markdown,
        table4_markdown,
    )
    from egoego_lib.models import num_parameters
    from egoego_lib.paths import resolve
    from egoego_lib.pipeline import Stage1Options
    from egoego_lib.pipeline.stage1 import default_models
    from egoego_lib.train.command import cached_run, resolve_config
    from egoego_lib.train.config import STAGE1_EVAL

    t0 = time.perf_counter()
    dataset = STAGE1_EVAL.ensure(progress=True)
    by_encoder, train_s, eval_s = {}, {}, {}
    for enc in dict.fromkeys(args.encoders):
        t1 = time.perf_counter()
        models = default_models(headnet=cached_run(resolve_config("headnet", encoder=enc)))
        t2 = time.perf_counter()
        by_encoder[enc] = (
            models,
            *evaluate_stage1(
                dataset, models, "test", options=Stage1Options(gravity_mode=args.gravity_mode), progress=True
            ),
        )
        train_s[enc], eval_s[enc] = t2 - t1, time.perf_counter() - t2
    first = next(iter(by_encoder))
    _, metrics, results = by_encoder[first]
    metrics["_encoders"] = {
        enc: {k: v for k, v in m.items() if k != "_per_sequence"} for enc, (_, m, _) in by_encoder.items()
    }
    write_json_atomic(resolve(args.json), metrics)
    print(f"ARES-tiny test: {len(results)} sequences ({', '.join(r.id for r in results)})")
    print(
        f"dataset: {t1 - t0:.1f} s; per encoder, models (cached or trained) / evaluation: "
        + ", ".join(f"{e} {train_s[e]:.1f} / {eval_s[e]:.1f} s" for e in by_encoder)
    )
    print(f"\nHeadNet encoder of the tables below: {first}")
    print("\nTable 4\n" + table4_markdown(metrics))
    print("\nTable 2\n" + table2_markdown(metrics))
    print("\nRelations\n" + relations_markdown(metrics))
    print("\nBeyond the paper: fused rotation\n" + fused_markdown(metrics))
    rows = []
    for enc, (m_models, m, _) in by_encoder.items():
        dg = m["_diagnostics"]
        rows.append(
            (
                enc,
                num_parameters(m_models.head),
                dg["omega_err_deg_s"],
                dg["abs_scale_rel_err"],
                *(m[f"{v}/full"]["O_head"] for v in ("official", "gt_free+yaw")),
                *(m[f"{v}/full"]["T_head"] for v in ("official", "gt_free+yaw")),
            )
        )
    print(
        "\nHeadNet encoders (same recipe; full model)\n"
        + markdown_table(
            (
                "encoder",
                "parameters",
                "omega err deg/s",
                "|scale err|",
                "O_head official",
                "O_head gt_free+yaw",
                "T_head official mm",
                "T_head gt_free+yaw mm",
            ),
            rows,
        )
    )
    d = metrics["_diagnostics"]
    print(
        f"\nHeadNet |scale err| {d['abs_scale_rel_err']:.3f}, omega err {d['omega_err_deg_s']:.1f} deg/s; "
        f"gravity err (mean / median over sequences) GravityNet {d['gravity_err_deg']:.1f} / {d['gravity_err_deg_median']:.1f} deg "
        f"vs level prior {d['level_prior_err_deg']:.1f} / {d['level_prior_err_deg_median']:.1f} deg; "
        f"SLAM ATE {d['slam_ate_percent']:.2f} % of path, coverage {d['slam_coverage']:.3f}"
    )
    print(f"metrics JSON: {resolve(args.json)}")
    targets = [
        Target(r["holds"], f"{protocol}: {name} ({r['lhs']:.3f} vs {r['rhs']:.3f})")
        for key in ("_relations", "_beyond")
        for protocol, rs in metrics[key].items()
        for name, r in rs.items()
    ] + [
        Target(r["holds"], f"GravityNet on real SLAM: {name} ({r['lhs']:.1f} vs {r['rhs']:.1f})")
        for name, r in metrics["_gravity"].items()
    ]
    return finish(targets, no_fail=args.no_fail)


if __name__ == "__main__":
    raise SystemExit(main())
