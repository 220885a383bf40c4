"""The profiles' parameter files and the rehearsal's plan: every key is a parameter of its notebook, the
rehearsal takes the full profile's paths, and its cheapest slice (data_tiny as an AMASS download, imported
with the release's split) gives back data_tiny's split."""

from __future__ import annotations

import ast
import json
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from egoego_lib.motion.clip import MotionClip
from egoego_lib.motion.importer import import_sources
from egoego_lib.paths import DATA_TINY, REPO_ROOT
from egoego_lib.train import resolve_config
from egoego_lib.train.config import default_config
from egoego_lib.workbook import notebook_list, notebook_parameters
from egoego_lib.workbook.rehearsal import RehearsalPlan, write_amass_layout

NOTEBOOKS = [p.with_suffix(".py") for p in notebook_list()]


def parameters_of(notebook: Path) -> set[str]:
    """The names the notebook's parameters cell assigns."""
    text = notebook.read_text()
    m = re.search(r'# %% tags=\["parameters"\]\n(.*?)\n# %%', text, re.S)
    assert m, f"{notebook}: no parameters cell"
    return {t.id for node in ast.parse(m.group(1)).body if isinstance(node, ast.Assign) for t in node.targets}


@pytest.mark.parametrize("profile", ["tiny", "full", "rehearsal"])
def test_every_key_of_a_parameter_file_is_a_parameter_of_its_notebook(profile):
    # papermill passes an unknown name silently: a misspelt key would leave the notebook's default in place
    files = sorted((REPO_ROOT / "configs" / profile).glob("[0-9][0-9]_*.yaml"))
    assert files
    for cfg in files:
        nb = REPO_ROOT / "notebooks" / f"{cfg.stem}.py"
        unknown = set(yaml.safe_load(cfg.read_text())) - parameters_of(nb)
        assert not unknown, f"{cfg}: not parameters of {nb.name}: {sorted(unknown)}"


def test_the_rehearsal_runs_every_notebook_on_the_full_profiles_paths():
    plan = RehearsalPlan.load()
    for nb in notebook_list():
        params = notebook_parameters(nb, "rehearsal")
        assert params["profile"] == "full", nb.name
        assert params["out_dir"].startswith("outputs/rehearsal/"), nb.name
    runs = {r.name for r in plan.train}
    assert runs == {
        "gravitynet",
        "headnet",
        "diffusion",
        "diffusion_official",
        "avatarposer",
        "kinpoly_head",
        "posereg",
        "kinpoly_of",
    }
    by_name = {r.name: str(plan.run_dir(r.name).relative_to(REPO_ROOT)) for r in plan.train}
    named = []  # every run a notebook is given is one the plan trains
    for nb in notebook_list():
        p = notebook_parameters(nb, "rehearsal")
        named += [v for k, v in p.items() if k.endswith("run") or k == "run_dir"]
        named += list(p.get("run_dirs", {}).values())
    assert named and set(named) <= set(by_name.values()), set(named) - set(by_name.values())
    assert set(by_name.values()) <= set(named), "a trained run no notebook uses"
    # notebook 10 makes the dataset where the others and the plan's HeadNet data look for it
    synth = notebook_parameters(REPO_ROOT / "notebooks" / "10_ares_synthesis.ipynb", "rehearsal")
    for stem in ("20_slam", "30_gravitynet", "40_headnet", "55_pipeline", "60_tables"):
        p = notebook_parameters(REPO_ROOT / "notebooks" / f"{stem}.ipynb", "rehearsal")
        assert p["dataset_dir"] == synth["dataset_dir"], stem
    assert next(r for r in plan.train if r.name == "headnet").data == (synth["dataset_dir"],)


def test_the_rehearsals_runs_are_the_paper_presets_with_its_overrides():
    plan = RehearsalPlan.load()
    for run in plan.train:
        cfg = resolve_config(
            run.model,
            "full",
            data=[Path(d) for d in run.data],
            steps=run.steps,
            batch_size=run.batch_size,
            representation=run.representation,
            pool=run.pool,
        )
        full = default_config(run.model, "full")
        if run.representation is None:  # the paper preset, not a smaller model
            assert cfg.model == full.model, run.name
        assert cfg.steps == run.steps < full.steps and cfg.profile == "full"
        args = run.arguments(Path("/tmp/x"))
        assert args[:3] == [run.model, "--profile", "full"] and "--steps" in args
    assert resolve_config("gravitynet", "full", pool=256).data.pool == 256
    with pytest.raises(ValueError, match="applies to GravityNet"):
        resolve_config("diffusion", "full", pool=256)


def test_data_tiny_as_an_amass_download_imports_back_with_its_split(tmp_path):
    files = write_amass_layout(DATA_TINY / "clips", DATA_TINY / "split.json", tmp_path / "AMASS")
    split = json.loads((DATA_TINY / "split.json").read_text())
    assert len(files) == len(split["train"]) + len(split["test"])
    assert {f.relative_to(tmp_path / "AMASS").parts[0] for f in files} == {"CMU", "HumanEva"}
    report = import_sources([tmp_path / "AMASS"], tmp_path / "native", progress=False, split="egoego")
    assert report.ok and len(report.imported) == len(files)
    got = json.loads((tmp_path / "native" / "split.json").read_text())
    assert got["train"] == sorted(f"CMU-{n}" for n in split["train"])
    assert got["test"] == sorted(f"HumanEva-{n}" for n in split["test"])
    assert got["train_folders"] == ["CMU"] and got["test_folders"] == ["HumanEva"] and got["unused"] == []
    a = MotionClip.load(DATA_TINY / "clips" / "humanoid3d_run.npz")
    b = MotionClip.load(tmp_path / "native" / "HumanEva-humanoid3d_run.npz")
    assert a.num_frames == b.num_frames
    np.testing.assert_allclose(a.joints, b.joints, atol=1e-5)  # the SMPL-H fields carry the motion exactly


def test_the_amass_split_by_dataset_leaves_out_unknown_folders_and_needs_both_sides(tmp_path):
    from egoego_lib.export.amass import write_amass
    from egoego_lib.motion.clip import ClipError

    clip = MotionClip.load(DATA_TINY / "clips" / "humanoid3d_walk.npz")
    for rel in ("KIT/3/walk_poses.npz", "DanceDB/a/walk_poses.npz", "SFU/0005/walk_poses.npz"):
        (tmp_path / "AMASS" / rel).parent.mkdir(parents=True)
        write_amass(clip, tmp_path / "AMASS" / rel)
    import_sources([tmp_path / "AMASS"], tmp_path / "out", progress=False, split="egoego")
    got = json.loads((tmp_path / "out" / "split.json").read_text())
    assert (got["train"], got["test"], got["unused"]) == (["KIT-walk"], ["SFU-walk"], ["DanceDB-walk"])
    with pytest.raises(
        ClipError, match=r"both a train and a test folder.*found are \['3', 'a'\].*the AMASS root"
    ):
        import_sources(
            [tmp_path / "AMASS" / "KIT", tmp_path / "AMASS" / "DanceDB"],
            tmp_path / "out2",
            progress=False,
            split="egoego",
        )
    with pytest.raises(ValueError, match="not both"):
        import_sources(
            [tmp_path / "AMASS"], tmp_path / "out3", progress=False, split="egoego", test_subjects=["1"]
        )


def test_a_dataset_folder_holding_another_dataset_is_refused(tmp_path):
    from egoego_lib.synth import SynthConfig, ensure_dataset
    from egoego_lib.synth.dataset import SynthInputError

    (tmp_path / "cache.json").write_text(json.dumps({"fingerprint": "0123456789abcdef"}))
    with pytest.raises(SynthInputError, match="holds another ARES dataset"):
        ensure_dataset(DATA_TINY / "clips", SynthConfig(scenes=2), folder=tmp_path)


def test_a_failing_step_is_recorded_with_its_time_before_the_error_goes_on(tmp_path):
    from egoego_lib.workbook.rehearsal import Rehearsal

    r = Rehearsal(RehearsalPlan.load(), tmp_path, log=lambda text: None)
    r.step("first", lambda: "done")

    def broken() -> str:
        raise RuntimeError("exit 1: egoego synth")

    with pytest.raises(RuntimeError, match="exit 1"):
        r.step("second", broken)
    record = json.loads((tmp_path / "rehearsal.json").read_text())
    assert [(s["step"], s["status"]) for s in record["steps"]] == [("first", "ok"), ("second", "failed")]
    assert "exit 1: egoego synth" in record["steps"][1]["detail"]
    assert "| second | failed |" in (tmp_path / "rehearsal.md").read_text()
