"""Dependencies point one way: scene -> render -> synth; none of them imports viz or notebooks."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

LIB = Path(__file__).resolve().parents[2] / "egoego_lib"
FORBIDDEN = {
    "scene": (
        "egoego_lib.render",
        "egoego_lib.synth",
        "egoego_lib.viz",
        "egoego_lib.models",
        "egoego_lib.train",
    ),
    "render": ("egoego_lib.synth", "egoego_lib.viz", "egoego_lib.models", "egoego_lib.train"),
    "synth": ("egoego_lib.viz", "egoego_lib.models", "egoego_lib.train", "egoego_lib.pipeline"),
}


def _imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_package_imports_only_lower_layers(package):
    files = sorted((LIB / package).rglob("*.py"))
    assert files, f"no modules in egoego_lib/{package}"
    for f in files:
        bad = [m for m in _imports(f) if m.startswith(FORBIDDEN[package])]
        assert not bad, f"{f.relative_to(LIB)} imports {bad}"
