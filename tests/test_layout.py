"""The house rules: import layering, no import-name collisions, README and CI agree."""

from __future__ import annotations

import ast
import importlib.metadata as md
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("twin", "ingest", "features", "monitor")
# DESIGN.md: ingest and features import none of the others; twin may import features; nothing imports monitor.
ALLOWED = {"ingest": set(), "features": set(), "twin": {"features"}, "monitor": {"twin", "ingest", "features"}}


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add(node.module.split(".")[0])
    return found


@pytest.mark.parametrize("package", PACKAGES)
def test_import_rules(package):
    for path in (REPO / package).rglob("*.py"):
        used = _imports(path) & set(PACKAGES) - {package}
        assert used <= ALLOWED[package], f"{path.relative_to(REPO)} imports {sorted(used - ALLOWED[package])}"


def test_no_installed_distribution_claims_our_import_names():
    ours = {*PACKAGES, "gearwatch_configs", "bench"}
    for dist in md.distributions():
        name = dist.metadata["Name"]
        if name == "gearwatch":
            continue
        top = set((dist.read_text("top_level.txt") or "").split())
        files = {
            str(f).split("/")[0].removesuffix(".py")
            for f in (dist.files or [])
            if "/" in str(f) or str(f).endswith(".py")
        }
        clash = (top | files) & ours
        assert not clash, f"{name} installs {sorted(clash)}"


def _readme_commands() -> list[str]:
    text = (REPO / "README.md").read_text()
    section = text.split("## Quick start", 1)[1]
    block = re.search(r"```(?:bash|sh)?\n(.*?)```", section, re.S)
    assert block, "README's Quick start has no fenced block"
    return [ln for ln in block.group(1).splitlines() if ln.strip() and not ln.startswith("#")]


def test_quick_start_has_exactly_two_commands():
    cmds = _readme_commands()
    assert len(cmds) == 2
    assert "gearwatch demo" in cmds[0]
    assert "pytest" in cmds[1] and "ruff" in cmds[1] and "mypy" in cmds[1]


def test_ci_runs_the_readme_test_command():
    ci = (REPO / ".ci" / "run").read_text()
    assert _readme_commands()[1] in ci
