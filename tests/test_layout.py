"""The package is laid out by stage and the stages import one way: each uses only those before it (ARCHITECTURE.md).
The kernels import nothing of the package."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
STAGES = ("scene", "analysis", "engine", "record", "experiment")
"""In the order they may import each other: a stage imports only those before it."""


def _imports(path: Path) -> set[str]:
    """Every module a file imports (absolute, and relative resolved against its package), at any depth."""
    tree = ast.parse(path.read_text())
    package = ".".join(path.relative_to(ROOT).with_suffix("").parts[:-1])
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                mod = ".".join([*base, node.module] if node.module else base)
            else:
                mod = node.module or ""
            out.add(mod)
            out.update(f"{mod}.{a.name}" for a in node.names)
    return out


@pytest.mark.parametrize("stage", STAGES)
def test_a_stage_imports_only_the_stages_before_it(stage):
    later = STAGES[STAGES.index(stage) + 1:]
    wrong = {}
    for path in (ROOT / "warp_lattice" / stage).rglob("*.py"):
        bad = sorted(m for m in _imports(path) if any(m == f"warp_lattice.{s}" or m.startswith(f"warp_lattice.{s}.")
                                                      for s in later))
        if bad:
            wrong[str(path.relative_to(ROOT))] = bad
    assert not wrong, f"{stage}/ imports a later stage: {wrong}"


def test_the_kernels_import_nothing_of_the_package():
    wrong = {str(p.relative_to(ROOT)): sorted(m for m in _imports(p) if m.startswith("warp_lattice"))
             for p in (ROOT / "kernels").glob("*.py")}
    assert not {k: v for k, v in wrong.items() if v}


def test_no_module_is_left_at_the_top_but_the_shared_ones():
    """The top level holds the entry points and what every stage shares, nothing of one stage."""
    top = sorted(p.stem for p in (ROOT / "warp_lattice").glob("*.py"))
    assert top == ["__init__", "blender_import", "devices", "errors", "figures", "files", "lattice", "progress"]
    packages = sorted(p.name for p in (ROOT / "warp_lattice").iterdir() if (p / "__init__.py").exists())
    assert packages == ["analysis", "cli", "engine", "experiment", "record", "scene", "solid", "view"]
