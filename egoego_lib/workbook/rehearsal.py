"""The full profile rehearsed on 2 CPU cores (``egoego rehearse``, ``make rehearsal``).

Nobody with AMASS and GPUs should be the first to run the full profile. The rehearsal walks its steps in
the order a user does, with the project's own clips and a handful of optimiser steps:

1. **AMASS layout.** data_tiny's clips are written as an AMASS download (``<dataset>/<subject>/<take>_poses.npz``
   with the SMPL-H fields, :mod:`egoego_lib.export.amass`): train clips under ``CMU/``, test clips under
   ``HumanEva/``, so that ``egoego import AMASS --split egoego`` (the release's split by dataset) gives back
   data_tiny's split.
2. **Import** with that split (``split.json``).
3. **Synthesis** of notebook 10's dataset by sharded ``egoego synth`` runs, all shards at once.
4. **Training** of every model with the paper preset (``--profile full``) under ``torchrun`` (DDP, gloo on
   CPU), a few steps each; one run folder per model.
5. **Notebooks**: every notebook with ``configs/rehearsal/`` (``profile: full`` everywhere, so each one
   takes its full-profile path: given runs, given datasets, metrics JSONs read back by notebook 60).

``configs/rehearsal/rehearsal.yaml`` holds steps 1-4; the notebook files name the same folders.
Each step's wall time goes into ``<root>/rehearsal.json`` (and ``.md``), also when a step fails.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from egoego_lib.atomic import write_json_atomic, write_text_atomic
from egoego_lib.paths import OUTPUTS, REPO_ROOT, resolve

CONFIG_DIR = REPO_ROOT / "configs" / "rehearsal"
PLAN_FILE = CONFIG_DIR / "rehearsal.yaml"
ROOT = OUTPUTS / "rehearsal"
"""Where everything of the rehearsal goes (the plan's paths all lie under it)."""

TRAIN_FOLDER = "CMU"
TEST_FOLDER = "HumanEva"
"""AMASS dataset folders the rehearsal puts data_tiny's train and test clips in (one of each side of the
``egoego`` split)."""


@dataclass(frozen=True)
class RehearsalRun:
    """One training run of the rehearsal: ``egoego train MODEL --profile full`` with these overrides."""

    name: str
    model: str
    data: tuple[str, ...]
    steps: int
    batch_size: int
    representation: str | None = None
    pool: int | None = None

    def arguments(self, out: Path) -> list[str]:
        args = [self.model, "--profile", "full", "--out", str(out), "--data", *self.data]
        args += ["--steps", str(self.steps), "--batch-size", str(self.batch_size)]
        args += ["--checkpoint-every", str(self.steps)]
        if self.representation:
            args += ["--representation", self.representation]
        if self.pool:
            args += ["--pool", str(self.pool)]
        return args


@dataclass(frozen=True)
class RehearsalPlan:
    """``configs/rehearsal/rehearsal.yaml``: what is prepared before the notebooks run."""

    amass_dir: str
    native_dir: str
    split: str
    nproc: int
    synth_shards: int
    runs_dir: str
    train: tuple[RehearsalRun, ...]
    synth: Mapping[str, Any] = field(default_factory=dict)
    """Notebook 10's parameters (``10_ares_synthesis.yaml``), which the synthesis step must match."""

    @classmethod
    def load(cls, path: Path = PLAN_FILE) -> RehearsalPlan:
        raw = yaml.safe_load(path.read_text())
        runs = tuple(
            RehearsalRun(
                name=name,
                model=r["model"],
                data=tuple(r["data"]),
                steps=int(r["steps"]),
                batch_size=int(r["batch_size"]),
                representation=r.get("representation"),
                pool=r.get("pool"),
            )
            for name, r in raw["train"].items()
        )
        synth = yaml.safe_load((path.parent / "10_ares_synthesis.yaml").read_text())
        return cls(
            amass_dir=raw["amass_dir"],
            native_dir=raw["native_dir"],
            split=raw["split"],
            nproc=int(raw["nproc"]),
            synth_shards=int(raw["synth_shards"]),
            runs_dir=raw["runs_dir"],
            train=runs,
            synth=synth,
        )

    def run_dir(self, name: str) -> Path:
        return resolve(self.runs_dir) / name


def write_amass_layout(clips_dir: Path, split_file: Path, out: Path) -> list[Path]:
    """Every clip of ``clips_dir`` as ``out/<dataset>/<subject>/<name>_poses.npz`` (dataset: :data:`TRAIN_FOLDER`
    for the clips of ``split_file``'s train list, :data:`TEST_FOLDER` for its test list; subject: the
    name's first part). A README says what the files are. Returns the files written."""
    from egoego_lib.export.amass import write_amass
    from egoego_lib.motion.clip import MotionClip

    split = json.loads(split_file.read_text())
    side = {n: TRAIN_FOLDER for n in split["train"]} | {n: TEST_FOLDER for n in split["test"]}
    written = []
    for path in sorted(clips_dir.glob("*.npz")):
        folder = side.get(path.stem)
        if folder is None:
            continue
        subject = path.stem.split("_", 1)[0]
        target = out / folder / subject / f"{path.stem}_poses.npz"
        target.parent.mkdir(parents=True, exist_ok=True)
        written.append(write_amass(MotionClip.load(path), target))
    if not written:
        raise FileNotFoundError(f"{clips_dir}: no clip of {split_file} found")
    (out / "README.txt").write_text(
        f"Not AMASS: the clips of {clips_dir} (licences in its manifest) written in AMASS's layout and\n"
        f"SMPL-H fields by egoego rehearse, train clips under {TRAIN_FOLDER}/ and test clips under\n"
        f"{TEST_FOLDER}/, so that `egoego import {out} --split egoego` gives back their split.\n"
    )
    return written


@dataclass
class StepRecord:
    step: str
    seconds: float
    status: str
    detail: str = ""


@dataclass
class Rehearsal:
    """Runs the steps and keeps their record (written after each step)."""

    plan: RehearsalPlan
    root: Path = ROOT
    record: list[StepRecord] = field(default_factory=list)
    log: Callable[[str], None] = lambda text: print(f"[rehearse] {text}", flush=True)

    def step(self, name: str, fn: Callable[[], str | None]) -> None:
        self.log(f"{name} ...")
        t0 = time.perf_counter()
        try:
            detail = fn() or ""
        except BaseException as e:
            self.record.append(
                StepRecord(name, time.perf_counter() - t0, "failed", f"{type(e).__name__}: {e}")
            )
            self.save()
            raise
        self.record.append(StepRecord(name, time.perf_counter() - t0, "ok", detail))
        self.log(f"{name}: {self.record[-1].seconds:.1f} s {detail}")
        self.save()

    def save(self) -> Path:
        from egoego_lib.eval.report import markdown_table

        total = sum(r.seconds for r in self.record if not r.step.startswith(" "))  # not the notebook rows
        rows = [(r.step, r.status, f"{r.seconds:.1f}", r.detail) for r in self.record]
        write_json_atomic(
            self.root / "rehearsal.json",
            {"seconds": round(total, 1), "steps": [r.__dict__ for r in self.record]},
        )
        write_text_atomic(
            self.root / "rehearsal.md",
            f"# Rehearsal of the full profile: {total / 60:.1f} minutes\n\n"
            + markdown_table(("step", "status", "seconds", "detail"), rows)
            + "\n",
        )
        return self.root / "rehearsal.json"


def _run(cmd: Sequence[str], env: Mapping[str, str] | None = None) -> None:
    """Run a command of the rehearsal, its output shown; a failure names the command."""
    done = subprocess.run(list(cmd), cwd=REPO_ROOT, env={**os.environ, **(env or {})}, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"exit {done.returncode}: {' '.join(cmd)}")


def _egoego(*args: str) -> list[str]:
    return [sys.executable, "-m", "egoego_lib.cli", *args]


def prepare_data(plan: RehearsalPlan) -> str:
    """Steps 1-2: the AMASS layout of data_tiny, imported with the plan's split."""
    from egoego_lib.paths import DATA_TINY

    amass = resolve(plan.amass_dir)
    files = write_amass_layout(DATA_TINY / "clips", DATA_TINY / "split.json", amass)
    _run(_egoego("import", str(amass), "--out", plan.native_dir, "--split", plan.split))
    split = json.loads((resolve(plan.native_dir) / "split.json").read_text())
    return f"{len(files)} AMASS files -> {len(split['train'])} train + {len(split['test'])} test clips"


def synthesize_shards(plan: RehearsalPlan) -> str:
    """Step 3: notebook 10's dataset by ``egoego synth`` shards running at once (the full profile's recipe)."""
    s = plan.synth
    if s.get("scene_files"):
        raise ValueError("the rehearsal's synthesis takes procedural rooms only (scene_files: [])")
    args = ["synth", "--motions", s["motions_dir"], "--out", s["dataset_dir"], "--scenes", str(s["scenes"])]
    args += ["--seed", str(s["seed"]), "--size", str(s["size"]), "--copies", str(s["copies"])]
    args += ["--skip-short"] if s["skip_short"] else []
    n = plan.synth_shards
    procs = [
        subprocess.Popen(
            _egoego(*args, "--shard", f"{i}/{n}", "--no-progress"),
            cwd=REPO_ROOT,
            stdout=subprocess.DEVNULL,
            env={**os.environ, "OMP_NUM_THREADS": "1"},
        )
        for i in range(n)
    ]
    codes = [p.wait() for p in procs]
    if any(codes):
        raise RuntimeError(f"egoego synth shards exited {codes}: {' '.join(args)}")
    return f"{n} shards of {' '.join(args[1:])}"


def train_runs(plan: RehearsalPlan, only: Sequence[str] = ()) -> str:
    """Step 4: every run of the plan under torchrun (``nproc`` processes, DDP with gloo on CPU)."""
    names = []
    for run in plan.train:
        if only and run.name not in only:
            continue
        cmd = [
            sys.executable,
            "-m",
            "torch.distributed.run",
            "--standalone",
            f"--nproc_per_node={plan.nproc}",
        ]
        cmd += ["-m", "egoego_lib.train", *run.arguments(plan.run_dir(run.name)), "--no-progress"]
        t0 = time.perf_counter()
        _run(cmd, env={"OMP_NUM_THREADS": "1"})
        names.append(f"{run.name} {time.perf_counter() - t0:.0f} s")
    return ", ".join(names)


PREPARATION = (
    "AMASS layout + egoego import --split",
    "egoego synth (shards at once)",
    "torchrun egoego_lib.train (every model)",
)
"""Steps 1-4, by the names the record gives them."""


def rehearse(
    plan: RehearsalPlan | None = None,
    only: Sequence[str] = (),
    skip_prepare: bool = False,
    root: Path = ROOT,
) -> Rehearsal:
    """Steps 1-5 (:mod:`module docstring <egoego_lib.workbook.rehearsal>`); ``only``: notebooks (prefixes)
    to run after the preparation; ``skip_prepare``: reuse data and runs of an earlier rehearsal."""
    from egoego_lib.workbook import run_notebooks

    plan = plan or RehearsalPlan.load()
    root.mkdir(parents=True, exist_ok=True)
    r = Rehearsal(plan, root)
    if skip_prepare and (root / "rehearsal.json").is_file():  # keep the record of the preparation reused
        earlier = json.loads((root / "rehearsal.json").read_text())["steps"]
        r.record = [StepRecord(**x) for x in earlier if x["step"] in PREPARATION and x["status"] == "ok"]
    if not skip_prepare:
        for name, fn in zip(PREPARATION, (prepare_data, synthesize_shards, train_runs), strict=True):
            r.step(name, lambda fn=fn: fn(plan))
    ran: list[StepRecord] = []

    summary = root / "notebooks" / "summary.rehearsal.json"
    summary.unlink(missing_ok=True)

    def notebooks() -> str:
        try:
            runs = run_notebooks("rehearsal", list(only) or None, out_root=root / "notebooks", outputs=root)
        finally:  # the notebooks that ran are recorded also when the runner itself fails
            if summary.exists():
                for nb in json.loads(summary.read_text())["notebooks"]:
                    ran.append(StepRecord(f"  {nb['notebook']}", nb["seconds"], nb["status"], nb["error"]))
        return f"{len(runs)} notebooks"

    try:
        r.step("notebooks (configs/rehearsal)", notebooks)
    finally:
        r.record.extend(ran)
        r.save()
    failed = [x.step.strip() for x in ran if x.status != "ok"]
    if failed:
        raise RuntimeError(
            f"the rehearsal's notebooks failed: {', '.join(failed)} (see {root / 'rehearsal.md'})"
        )
    return r
