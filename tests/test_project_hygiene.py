"""Project rules a reviewer would otherwise check by hand: notebook pairing and stripping, parameters
cells, one-way dependencies inside egoego_lib, and the integrity of the embedded data."""

from __future__ import annotations

import ast
import hashlib
import json
from pathlib import Path

import jupytext
import nbformat
import pytest

from egoego_lib.paths import DATA_TINY, REPO_ROOT

NOTEBOOKS = sorted((REPO_ROOT / "notebooks").glob("[0-9][0-9]_*.ipynb"))
PAIRED_PY = sorted((REPO_ROOT / "notebooks").glob("[0-9][0-9]_*.py"))


def test_there_are_notebooks():
    assert NOTEBOOKS, "the workbook has no notebooks"


def test_every_notebook_is_paired():
    assert {p.stem for p in NOTEBOOKS} == {p.stem for p in PAIRED_PY}


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_is_stripped_parameterized_and_in_sync(path: Path):
    nb = nbformat.read(path, as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    with_outputs = [i for i, c in enumerate(code) if c.outputs or c.execution_count is not None]
    assert not with_outputs, (
        f"{path.name}: code cells {with_outputs} have outputs or execution counts (strip them)"
    )
    tagged = [c for c in code if "parameters" in c.metadata.get("tags", [])]
    assert len(tagged) == 1, f"{path.name}: needs exactly one code cell tagged 'parameters' (papermill)"
    assert nb.metadata.get("kernelspec", {}).get("name") == "python3", (
        f"{path.name}: kernelspec python3 missing"
    )
    paired = jupytext.read(path.with_suffix(".py"))
    ours = [(c.cell_type, c.source.strip()) for c in nb.cells]
    theirs = [(c.cell_type, c.source.strip()) for c in paired.cells]
    assert ours == theirs, f"{path.name} has drifted from {path.with_suffix('.py').name}: run `make sync`"
    assert nb.cells[0].cell_type == "markdown" and nb.cells[0].source.startswith("# "), "first cell: a title"


def _parameters(path: Path) -> dict[str, object]:
    nb = nbformat.read(path, as_version=4)
    cell = next(c for c in nb.cells if "parameters" in c.metadata.get("tags", []))
    values: dict[str, object] = {}
    for node in ast.parse(cell.source).body:
        if isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(node.targets[0], ast.Name):
            values[node.targets[0].id] = ast.literal_eval(node.value)
    return values


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_profile_configs_name_only_notebook_parameters(path: Path):
    # papermill injects any key it is given: a misspelt one would be silently ignored by the notebook
    import yaml

    params = _parameters(path)
    full = REPO_ROOT / "configs" / "full" / f"{path.stem}.yaml"
    assert full.exists(), f"{path.name}: the full profile needs {full.relative_to(REPO_ROOT)}"
    for profile in ("tiny", "full"):
        cfg = REPO_ROOT / "configs" / profile / f"{path.stem}.yaml"
        if not cfg.exists():
            continue
        values = yaml.safe_load(cfg.read_text()) or {}
        unknown = sorted(set(values) - set(params))
        assert not unknown, f"{cfg.relative_to(REPO_ROOT)}: {unknown} are not parameters of {path.name}"
        if profile == "tiny":  # the tiny profile is the notebook's defaults, written down
            changed = {k: (v, params[k]) for k, v in values.items() if _norm(v) != _norm(params[k])}
            assert not changed, f"{cfg.relative_to(REPO_ROOT)} differs from the notebook defaults: {changed}"


def _norm(v: object) -> object:
    return list(v) if isinstance(v, tuple) else v


ALLOWED_NOTEBOOK_IMPORTS = {"egoego_lib", "numpy", "matplotlib", "IPython", "pathlib", "json", "math"}


@pytest.mark.parametrize("path", PAIRED_PY, ids=lambda p: p.name)
def test_notebooks_import_only_the_library(path: Path):
    tree = ast.parse(path.read_text())
    roots = {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    roots |= {n.module.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
    assert roots <= ALLOWED_NOTEBOOK_IMPORTS, (
        f"{path.name} imports {sorted(roots - ALLOWED_NOTEBOOK_IMPORTS)}"
    )


# --- layering --------------------------------------------------------------------------------------
TIERS = {
    "conventions": 0,
    "paths": 0,
    "atomic": 0,
    "errors": 0,
    "progress": 0,
    "geometry": 1,
    "body": 2,
    "motion": 3,
    "scene": 4,
    "render": 4,
    "slam": 4,
    "flow": 4,
    "synth": 5,
    "models": 6,
    "train": 7,
    "pipeline": 8,
    "eval": 9,
    "study": 10,
    "viz": 10,
    "export": 10,
    "workbook": 11,
    "infer": 11,
    "cli": 12,
}
"""DESIGN.md: conventions -> geometry -> body -> motion -> scene/render/slam/flow -> models -> train ->
pipeline -> eval -> study/viz -> cli. A module may import its own tier or lower tiers only. ``infer`` (video
in, every artifact out: it writes the viz pages) and ``workbook`` sit between viz and cli. ``export`` (files
for other tools, from clips and infer's body.npz) sits beside viz."""


def _module_imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("egoego_lib."):
            found.add(node.module.split(".")[1])
        elif isinstance(node, ast.Import):
            found |= {a.name.split(".")[1] for a in node.names if a.name.startswith("egoego_lib.")}
    return found


def test_dependencies_point_one_way():
    lib = REPO_ROOT / "egoego_lib"
    bad = []
    for path in sorted(lib.rglob("*.py")):
        rel = path.relative_to(lib)
        top = rel.parts[0].removesuffix(".py")
        if top == "__init__":
            continue
        assert top in TIERS, (
            f"egoego_lib/{rel}: package {top!r} has no tier in this test (add it deliberately)"
        )
        for dep in _module_imports(path):
            if TIERS.get(dep, 99) > TIERS[top]:
                bad.append(f"egoego_lib/{rel} imports egoego_lib.{dep}")
    assert not bad, "upward dependencies:\n" + "\n".join(bad)


# --- embedded data -----------------------------------------------------------------------------------
def test_data_tiny_matches_its_manifest():
    manifest = json.loads((DATA_TINY / "manifest.json").read_text())
    files = sorted(p.relative_to(DATA_TINY).as_posix() for p in (DATA_TINY / "clips").glob("*.npz"))
    assert sorted(m["file"] for m in manifest) == files
    for m in manifest:
        assert hashlib.sha256((DATA_TINY / m["file"]).read_bytes()).hexdigest() == m["sha256"], m["file"]
        assert m["licence"] and m["source_file"] and m["source_sha256"]
    total = sum((DATA_TINY / f).stat().st_size for f in files)
    assert total < 5e6, f"data_tiny is {total / 1e6:.1f} MB; keep it to a few MB"


def test_data_tiny_split_is_a_partition():
    split = json.loads((DATA_TINY / "split.json").read_text())
    names = {p.stem for p in (DATA_TINY / "clips").glob("*.npz")}
    assert set(split["train"]) | set(split["test"]) == names
    assert not set(split["train"]) & set(split["test"])
