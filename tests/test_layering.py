"""The packages' layering, read from their imports: rainaug <- kpn <- depth <- everything else."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# What each package may import of ours (the scripts' folders are never importable from them).
ALLOWED = {"rainaug": {"rainaug"}, "kpn": {"rainaug", "kpn"}, "depth": {"rainaug", "kpn", "depth"}}
OURS = {"rainaug", "kpn", "depth", "examples", "experiments", "benchmarks", "tests"}


def imported_roots(path: Path) -> set[str]:
    """The top-level names of every import in ``path``, function-level imports included."""
    roots = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            roots |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            roots.add(node.module.split(".")[0])
    return roots


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_a_package_imports_only_the_layers_below_it(package):
    wrong = {}
    for path in sorted((ROOT / package).rglob("*.py")):
        bad = (imported_roots(path) & OURS) - ALLOWED[package]
        if bad:
            wrong[str(path.relative_to(ROOT))] = sorted(bad)
    assert not wrong, f"imports against the layering: {wrong}"


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_a_package_holds_no_scripts_or_research(package):
    stray = [
        str(p.relative_to(ROOT))
        for p in (ROOT / package).rglob("*")
        if p.suffix == ".sh" or "round" in p.name or p.name in ("candidates",)
    ]
    assert not stray


def test_the_check_sees_a_violation(tmp_path):
    module = tmp_path / "m.py"
    module.write_text("def f():\n    from depth.data import LaneScenes\n")
    assert "depth" in imported_roots(module)
