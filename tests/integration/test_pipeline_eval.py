"""Tables 1 and 5 end to end on a micro ARES dataset: every model trained through the one loop (the video
baselines through `egoego train`), then `egoego evaluate pipeline`, whose JSON must hold every method x
protocol with finite metrics, the relations, the provenance, and be scored on the SLAM-covered frames.

SLAM is simulated from the ground-truth camera (pycolmap is tested elsewhere), with the first frames left
unregistered so the evaluation has to restrict itself to the frames SLAM covers."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from egoego_lib.cli import GROUPS
from egoego_lib.eval import stage1 as eval_stage1
from egoego_lib.eval.metrics import PAPER_METRICS
from egoego_lib.eval.pipeline import GT_HEAD, METHODS, PROTOCOLS, evaluate_pipeline_command
from egoego_lib.paths import DATA_TINY
from egoego_lib.slam import SimulatedSlam
from egoego_lib.slam.base import Segment
from egoego_lib.slam.command import SlamRun
from egoego_lib.synth import SynthConfig, ensure_dataset, load_manifest
from egoego_lib.synth import cache as cache_mod
from egoego_lib.synth.sequence import load_sequence
from egoego_lib.train import resolve_config, train, train_command
from tests.unit.test_train import small_data

CLIPS = ("humanoid3d_walk", "humanoid3d_spin", "humanoid3d_run")
UNREGISTERED = 5
"""Frames at the start of every sequence that the simulated SLAM leaves without a pose."""


def simulated_slam(dataset_dir, row, config=None) -> SlamRun:
    seq = load_sequence(Path(dataset_dir) / row["path"])
    res = SimulatedSlam().run_from_poses(seq.T_world_cam, seed=0)
    T = res.num_frames
    lost = np.arange(T) < UNREGISTERED
    T_slam = res.T_slam_cam.copy()
    T_slam[lost] = np.nan
    res = replace(
        res,
        T_slam_cam=T_slam,
        registered=res.registered & ~lost,
        segment=np.where(lost, -1, 0),
        segments=(Segment(0, UNREGISTERED, T, 0, T - UNREGISTERED),),
    )
    return SlamRun(input=None, result=res, evaluation=None)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    """A micro ARES dataset (3 clips, 2 rooms, 160 px) in a private cache and micro runs of every model."""
    root = tmp_path_factory.mktemp("pipeline")
    mp = pytest.MonkeyPatch()
    mp.setattr(cache_mod, "CACHE", root / "cache")
    mp.setattr(cache_mod, "ARES_CACHE", root / "cache" / "ares")
    mp.setattr(eval_stage1, "sequence_slam", simulated_slam)
    motions = root / "motions"
    motions.mkdir()
    for name in CLIPS:
        shutil.copy(DATA_TINY / "clips" / f"{name}.npz", motions / f"{name}.npz")
    cfg = SynthConfig(seed=1, scenes=2, test_fraction=0.5, size=160, skip_short=True, depth=False)
    dataset = ensure_dataset(motions, cfg)
    rows = load_manifest(dataset)
    assert {r["split"] for r in rows} == {"train", "test"}
    clips = small_data(root / "clips")
    common = dict(profile="tiny", progress=False, batch_size=4)
    assert train_command("gravitynet", out=root / "gravitynet", data=[clips], steps=10, **common) == 0
    assert train_command("diffusion", out=root / "diffusion", data=[clips], steps=2, **common) == 0
    # the video baselines through the CLI function, on the micro dataset's train room (the tiny profile's
    # exclusion of ARES-tiny's test motions stays on; the train room's walk window lies outside them)
    for kind in ("posereg", "kinpoly_of"):
        assert train_command(kind, out=root / kind, data=[dataset], steps=6, **common) == 0
    hcfg = resolve_config("headnet", "tiny", data=[dataset], steps=6, batch_size=4)
    hcfg = replace(hcfg, data=replace(hcfg.data, exclude_windows=()), checkpoint_every=6, log_every=3)
    train(hcfg, root / "headnet", progress=False)
    yield root, dataset, rows
    mp.undo()


def test_pipeline_json_has_every_method_protocol_and_relation(world, tmp_path, capsys):
    root, dataset, rows = world
    assert GROUPS["evaluate"]["pipeline"] is evaluate_pipeline_command
    out = tmp_path / "pipeline.json"
    runs = {k: root / k for k in ("diffusion", "posereg", "kinpoly_of", "gravitynet", "headnet")}
    rc = evaluate_pipeline_command(dataset, out, samples=2, steps=2, progress=False, **runs)
    assert rc == 0
    printed = capsys.readouterr().out
    assert "Relations" in printed and "Kinpoly-OF" in printed and "EgoEgo w/ GT head" in printed
    m = json.loads(out.read_text())
    keys = [f"{p}/{method}" for p in PROTOCOLS for method in METHODS] + [GT_HEAD]
    assert sorted(k for k in m if not k.startswith("_")) == sorted(keys)
    for k in keys:
        assert all(np.isfinite(m[k][metric]) for metric in PAPER_METRICS), k
    # the protocols differ where they should: the official start is the ground truth's, gt_free is not
    for method in METHODS:
        assert m[f"official/{method}"]["T_head"] != m[f"gt_free/{method}"]["T_head"]
    assert m[GT_HEAD]["MPJPE"] != m["official/EgoEgo"]["MPJPE"]
    rel = m["_relations"]
    assert set(rel) == set(PROTOCOLS)
    for p in PROTOCOLS:
        table1 = {k: v for k, v in rel[p].items() if v["table"] == 1}
        table5 = {k: v for k, v in rel[p].items() if v["table"] == 5}
        assert len(table1) == 2 * len(PAPER_METRICS) and len(table5) == 3
        for name, r in rel[p].items():
            assert isinstance(r["holds"], bool) and r["holds"] == (r["lhs"] < r["rhs"]), name
        assert rel[p]["MPJPE(EgoEgo) < MPJPE(PoseReg)"]["lhs"] == m[f"{p}/EgoEgo"]["MPJPE"]
        assert rel[p]["MPJPE(EgoEgo w/ GT head) < MPJPE(EgoEgo)"]["lhs"] == m[GT_HEAD]["MPJPE"]
    meta = m["_meta"]
    assert {"profile", "data", "git", "seed", "runs", "protocols", "frames", "samples"} <= set(meta)
    assert set(meta["runs"]) == {"diffusion", "posereg", "kinpoly_of", "gravitynet", "headnet"}
    tests = [r for r in rows if r["split"] == "test"]
    assert sorted(meta["sequences"]) == sorted(r["id"] for r in tests) and meta["dropped"] == {}
    for r in tests:  # scored on the frames SLAM covers
        assert m["_per_sequence"][r["id"]]["_frames"] == [UNREGISTERED, r["frames"]]
    assert set(m["_stage1"]) == {"official/full", "gt_free/full"}


def test_study_one_is_built_from_the_video_methods(world, tmp_path):
    # Study 1's sources are the real video methods now (no stand-ins): EgoEgo from video, PoseReg, Kinpoly-OF
    from egoego_lib.eval.pipeline import PipelineModels
    from egoego_lib.models import SamplerConfig
    from egoego_lib.study import build_study
    from egoego_lib.study.sources import ares_examples, study1_sources, study1_video_methods
    from tests.integration.test_study_build import small_config

    root, dataset, _ = world
    models = PipelineModels.load(
        *(root / k for k in ("gravitynet", "headnet", "diffusion", "posereg", "kinpoly_of"))
    )
    methods = study1_video_methods(models, sampler=SamplerConfig("ddim", 2))
    examples = ares_examples(dataset, "test", count=1, seconds=1.0, min_seconds=0.5)
    ex = examples[0]
    clips = {name: f(ex) for name, f in methods.items()}
    assert set(clips) == {"egoego", "posereg", "kinpoly_of"}
    for name, clip in clips.items():
        assert clip.num_frames == ex.num_frames and np.isfinite(clip.joints).all(), name
    assert not np.allclose(clips["posereg"].joints, clips["kinpoly_of"].joints)
    again = methods["egoego"](ex)  # one pipeline run per sequence, cached: the same motion again
    assert np.array_equal(again.joints, clips["egoego"].joints)
    if ex.frames[0] == 0:  # official protocol: the baselines start from the ground truth's first root
        assert np.allclose(clips["kinpoly_of"].joints[0, 0, :2], ex.clip.joints[0, 0, :2], atol=1e-3)
    built = build_study(
        tmp_path / "s1", examples, study1_sources(methods), small_config(1, 0), progress=False
    )
    assert not built.key.stand_ins and len(built.key.questions) == 6
