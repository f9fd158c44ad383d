"""The house rules: import layering without cycles, module and handler sizes, no import-name
collisions, README and CI agree (DESIGN.md "The spine" and "Inside monitor")."""

from __future__ import annotations

import ast
import importlib.metadata as md
import re
import tomllib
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


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module_name(p): p for pkg in PACKAGES for p in (REPO / pkg).rglob("*.py")}


def _module_imports(name: str) -> set[str]:
    """Our modules that `name` imports anywhere (functions included): ``from . import x`` names
    the submodule x, not the package."""
    path = MODULES[name]
    is_pkg = path.name == "__init__.py"
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        targets: list[str] = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".") if is_pkg else name.split(".")[:-1]
                base = base[: len(base) - (node.level - 1)]
                module = ".".join([*base, *([node.module] if node.module else [])])
            else:
                module = node.module or ""
            subs = [f"{module}.{a.name}" for a in node.names if f"{module}.{a.name}" in MODULES]
            targets = subs + ([module] if len(subs) < len(node.names) else [])
        for t in targets:
            while t not in MODULES and "." in t:
                t = t.rsplit(".", 1)[0]
            if t in MODULES and t != name:
                found.add(t)
    return found


def test_no_import_cycles_between_modules():
    graph = {m: _module_imports(m) for m in MODULES}
    # depth-first search for a back edge; report the cycle it closes
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for d in sorted(graph[m]):
            if state.get(d) == 1:
                cycle = [*stack[stack.index(d) :], d]
                raise AssertionError("import cycle: " + " -> ".join(cycle))
            if d not in state:
                visit(d)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)


def test_alarms_is_pure_and_config_imports_it_one_way():
    # issue 30: monitor.alarms and monitor.config imported each other (alarms/inputs.py and
    # session.py imported config; config's schema imports the rule types)
    for name in sorted(m for m in MODULES if m.startswith("monitor.alarms")):
        outside = sorted(d for d in _module_imports(name) if d.startswith("monitor.") and not d.startswith("monitor.alarms"))
        assert not outside, f"{name} imports {outside}: monitor.alarms takes what it needs as arguments"
    assert any(d.startswith("monitor.alarms") for m in MODULES if m.startswith("monitor.config") for d in _module_imports(m))


ROOMS = {"alarms", "cli", "config", "core", "offline", "publish", "report", "service", "store"}
# DESIGN.md "Inside monitor": arrows run cli -> offline/service -> core -> alarms, config; store,
# publish and report are leaves of the drivers, never imported by the core
NOT_FROM = {
    "core": ("offline", "service", "store", "publish", "report", "cli"),
    "alarms": ("config", "core", "offline", "service", "store", "publish", "report", "cli"),
    "config": ("core", "offline", "service", "store", "publish", "report", "cli"),
    "store": ("offline", "service", "report", "cli"),
    "publish": ("offline", "service", "report", "cli"),
    "report": ("service", "store", "publish", "cli"),
    "service": ("offline", "report", "cli"),
    "offline": ("service", "cli"),
}


def test_monitor_has_the_rooms_design_draws_and_its_arrows_run_one_way():
    # issue 30 part 4: monitor/ had eleven loose root modules
    loose = sorted(p.name for p in (REPO / "monitor").glob("*.py") if p.name != "__init__.py")
    assert not loose, f"modules outside DESIGN's rooms: {loose}"
    rooms = {p.name for p in (REPO / "monitor").iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    assert rooms == ROOMS
    wrong = []
    for name in sorted(MODULES):
        parts = name.split(".")
        if parts[0] != "monitor" or len(parts) < 2 or parts[1] not in NOT_FROM:
            continue
        banned = tuple(f"monitor.{r}" for r in NOT_FROM[parts[1]])
        wrong += [f"{name} -> {d}" for d in sorted(_module_imports(name)) if d.startswith(banned)]
    assert not wrong, "imports against DESIGN's arrows: " + ", ".join(wrong)


def test_every_package_is_installed():
    # a package left out of pyproject's list is missing from a plain (non-editable) install: the
    # quick-start test found monitor.core missing that way
    listed = set(tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(REPO).parts) for pkg in PACKAGES for p in (REPO / pkg).rglob("__init__.py")}
    assert found - listed == set()


def test_the_core_is_the_one_composition_past_the_frames():
    # issue 30: the scuffing rating, the twin and the alarm engine were put together by hand in
    # monitor/offline/analyze.py, monitor/service/gearbox.py and bench/fleet.py; now only monitor.core.gearbox does
    stages = {"monitor.core.scuffing", "monitor.core.twin_run", "monitor.core.alarm_inputs"}
    composers = sorted(
        m
        for m in MODULES
        if m != "monitor.core.gearbox" and {"monitor.core.scuffing", "monitor.core.alarm_inputs"} <= _module_imports(m)
    )
    assert composers == []
    assert stages <= _module_imports("monitor.core.gearbox")
    assert "monitor.core.gearbox" in _module_imports("monitor.offline.analyze") and "monitor.core.gearbox" in _module_imports(
        "monitor.service.gearbox"
    )
    assert "monitor.core.gearbox" in (REPO / "bench" / "fleet.py").read_text()


@pytest.mark.parametrize("name", sorted(MODULES))
def test_no_module_over_800_lines(name):
    lines = MODULES[name].read_text().count("\n")
    assert lines <= 800, f"{MODULES[name].relative_to(REPO)} has {lines} lines: it holds two concerns"


def test_cli_handlers_are_thin():
    # DESIGN "Inside monitor": handlers parse, call a library function, print; no numerical work
    for path in sorted((REPO / "monitor" / "cli").glob("*.py")):
        tree = ast.parse(path.read_text())
        # (numba is imported only for its compile event, to say when kernels are compiled)
        assert not {"numpy", "scipy", "pandas"} & _imports(path), f"{path.name} does numerical work"
        for node in tree.body:
            if isinstance(node, ast.FunctionDef) and node.end_lineno is not None:
                length = node.end_lineno - node.lineno + 1
                assert length <= 60, f"monitor/cli/{path.name}: {node.name} has {length} lines"


def test_no_installed_distribution_claims_our_import_names():
    ours = {*PACKAGES, "gearwatch_configs", "bench"}
    for dist in md.distributions():
        name = dist.metadata["Name"]
        if name == "gearwatch":
            continue
        top = set((dist.read_text("top_level.txt") or "").split())
        files = {str(f).split("/")[0].removesuffix(".py") for f in (dist.files or []) if "/" in str(f) or str(f).endswith(".py")}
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


def test_readme_python_example_runs(tmp_path, short_rig_log, monkeypatch, capsys):
    # the README's "From Python" example, on a short simulated run at the path the demo writes
    text = (REPO / "README.md").read_text()
    code = re.search(r"### From Python.*?```python\n(.*?)```", text, re.S)
    assert code, "README has no Python example under 'From Python'"
    demo = tmp_path / "gearwatch-demo"
    demo.mkdir()
    (demo / "scuffing-rig-1200rpm-20Nm-40to80C.mcap").write_bytes(short_rig_log.read_bytes())
    monkeypatch.chdir(tmp_path)
    exec(compile(code.group(1), "README.md", "exec"), {})
    lines = capsys.readouterr().out.splitlines()
    count, _, rms, oil = lines[0].split()
    assert int(count) == 23  # 12 s in 1 s windows at 50 % overlap
    assert float(rms) > 0 and 39.0 < float(oil) < 45.0  # the oil ramps from 40 degC
    assert lines[1] == "clean []"


def _pins() -> dict[str, str]:
    pins = {}
    for line in (REPO / "constraints.txt").read_text().splitlines():
        name, sep, version = line.partition("==")
        if sep and not line.startswith("#"):
            pins[re.sub(r"[-_.]+", "-", name).lower()] = version
    return pins


def test_the_test_command_installs_the_pinned_tools_and_every_dependency_is_pinned():
    # issue 30: mypy 2.5.0, released overnight, failed a fresh clone's second command with 12 errors;
    # what decides pass or fail is pinned in constraints.txt, which that command installs with
    import tomllib

    assert "-c constraints.txt" in _readme_commands()[1]
    pins = _pins()
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    wanted = [*project["dependencies"], *project["optional-dependencies"]["dev"]]
    names = {re.sub(r"[-_.]+", "-", re.match(r"[A-Za-z0-9_.-]+", w).group(0)).lower() for w in wanted}  # type: ignore[union-attr]
    unpinned = sorted(n for n in names if n not in pins)
    assert not unpinned, f"not in constraints.txt (run .ci/refresh-pins): {unpinned}"
    for tool in ("ruff", "mypy", "pytest", "hypothesis", "pandas-stubs", "types-pyyaml", "numpy", "scipy", "pandas", "numba"):
        assert re.fullmatch(r"\d+(\.\d+)*(\.post\d+)?", pins[tool]), f"{tool} pinned to {pins[tool]!r}"
