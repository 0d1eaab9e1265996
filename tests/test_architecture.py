"""The dependency rules of the house, read from the source (imports inside functions too).

- The control core (``uautopilot`` except its console-script layer ``uautopilot.cli``) is
  pure: it imports nothing of ``sim``, ``mavlink_bridge``, pymavlink, JSBSim, rerun or any
  I/O module, and calls no ``open`` / ``print`` / ``input``.
- ``mavlink_bridge`` never imports ``sim`` (the simulator may use the bridge's wire code, not
  the other way round); only ``uautopilot.cli`` starts both.
- No two modules import each other, directly or round a longer loop.
- The quadrotor SITL (``uautopilot sitl``: the simulator and the autopilot) imports and flies
  with JSBSim unavailable.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.support.common import MISSIONS, REPO

PACKAGES = ("uautopilot", "sim", "mavlink_bridge")
CORE_FORBIDDEN = {
    "sim",
    "mavlink_bridge",
    "pymavlink",
    "jsbsim",
    "rerun",
    "mavsdk",
    "socket",
    "asyncio",
    "selectors",
    "ssl",
    "http",
    "urllib",
    "subprocess",
    "threading",
    "time",
    "datetime",
}
CORE_FORBIDDEN_CALLS = {"open", "print", "input"}


def _module_name(path: Path) -> str:
    parts = path.relative_to(REPO).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _sources() -> dict[str, Path]:
    return {
        _module_name(p): p for package in PACKAGES for p in sorted((REPO / package).rglob("*.py"))
    }


def _imports(path: Path) -> list[tuple[int, str]]:
    """(line, module) for every import in the file, at any depth; ``from a import b`` gives
    both ``a`` and ``a.b`` (b may be a module)."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.append((node.lineno, node.module))
            found += [(node.lineno, f"{node.module}.{a.name}") for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            raise AssertionError(f"{path}:{node.lineno}: relative import; use the full path")
    return found


def _is_core(name: str) -> bool:
    return (
        name.split(".")[0] == "uautopilot"
        and not (name == "uautopilot.cli" or name.startswith("uautopilot.cli."))
        and name != "uautopilot.__main__"
    )


def test_the_rules_see_every_package_and_their_imports():
    sources = _sources()
    assert {n.split(".")[0] for n in sources} == set(PACKAGES)
    assert sum(_is_core(n) for n in sources) >= 40, "the core's modules were not found"
    # the reader finds lazy imports inside functions (uautopilot.cli.run imports sim lazily)
    assert any(m == "sim.f16" for _, m in _imports(sources["uautopilot.cli.run"]))


def test_the_core_imports_nothing_of_io_the_simulator_or_the_bridge():
    offenders = []
    for name, path in _sources().items():
        if not _is_core(name):
            continue
        for line, module in _imports(path):
            if module.split(".")[0] in CORE_FORBIDDEN:
                offenders.append(f"{name}:{line} imports {module}")
        for node in ast.walk(ast.parse(path.read_text())):
            if (
                isinstance(node, ast.Call)
                and isinstance(node.func, ast.Name)
                and node.func.id in CORE_FORBIDDEN_CALLS
            ):
                offenders.append(f"{name}:{node.lineno} calls {node.func.id}")
    assert not offenders, "the control core must stay pure:\n" + "\n".join(offenders)


def test_mavlink_bridge_never_imports_sim_or_the_cli():
    offenders = [
        f"{name}:{line} imports {module}"
        for name, path in _sources().items()
        if name.split(".")[0] == "mavlink_bridge"
        for line, module in _imports(path)
        if module.split(".")[0] == "sim"
        or module == "uautopilot.cli"
        or module.startswith("uautopilot.cli.")
    ]
    assert not offenders, "\n".join(offenders)


def test_sim_does_not_import_the_cli():
    offenders = [
        f"{name}:{line} imports {module}"
        for name, path in _sources().items()
        if name.split(".")[0] == "sim"
        for line, module in _imports(path)
        if module == "uautopilot.cli" or module.startswith("uautopilot.cli.")
    ]
    assert not offenders, "\n".join(offenders)


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    counter = 0
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            v, children = work[-1]
            for w in children:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                    break
                if w in on_stack:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        comp.append(w)
                        if w == v:
                            break
                    if len(comp) > 1:
                        found.append(sorted(comp))
    return found


def _graph() -> dict[str, set[str]]:
    sources = _sources()
    return {
        name: {m for _, m in _imports(path) if m in sources and m != name}
        for name, path in sources.items()
    }


def test_no_modules_import_each_other():
    assert _cycles(_graph()) == []


def test_the_cycle_finder_finds_a_loop():  # the rule above can fail
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": set()}
    assert _cycles(graph) == [["a", "b", "c"]]


def test_importing_every_core_module_loads_no_mavlink_sim_or_dashboard_code():
    # A fresh interpreter, so modules imported by other tests cannot hide or fake the result.
    code = (
        "import importlib, pkgutil, sys, uautopilot\n"
        "names = [m.name for m in pkgutil.walk_packages(uautopilot.__path__, 'uautopilot.') "
        "if not m.name.endswith('__main__') and not m.name.startswith('uautopilot.cli')]\n"
        "for n in names: importlib.import_module(n)\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
        "('pymavlink', 'jsbsim', 'rerun', 'rerun_bindings', 'mavsdk', 'sim', 'mavlink_bridge'))\n"
        "print(len(names)); print(','.join(bad))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    ).stdout.splitlines()
    assert int(out[0]) >= 40, "module discovery found too few uautopilot modules"
    assert out[1] == "", f"importing uautopilot pulled in: {out[1]}"


def _no_jsbsim(tmp_path: Path) -> dict[str, str]:
    """An environment in which ``import jsbsim`` fails, as on a machine without it."""
    blocker = tmp_path / "no_jsbsim"
    (blocker / "jsbsim").mkdir(parents=True)
    (blocker / "jsbsim" / "__init__.py").write_text(
        "raise ImportError('jsbsim is not installed (blocked by the test)')\n"
    )
    import os

    return {**os.environ, "PYTHONPATH": str(blocker)}


def test_jsbsim_blocker_works(tmp_path):  # the flight below can fail for want of jsbsim
    out = subprocess.run(
        [sys.executable, "-c", "import sim.f16"],
        env=_no_jsbsim(tmp_path),
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode != 0 and "jsbsim is not installed" in out.stderr


@pytest.mark.slow
def test_the_quadrotor_sitl_flies_without_jsbsim(tmp_path):
    """`uautopilot sitl` of a quadrotor mission: the simulator and the autopilot processes
    both inherit an environment in which ``import jsbsim`` fails."""
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "uautopilot",
            "sitl",
            str(MISSIONS / "takeoff_hover_land.waypoints"),
            "--json",
        ],
        env=_no_jsbsim(tmp_path),
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    summary = json.loads(out.stdout)
    assert summary["completed"] and summary["items_reached"] == summary["items_total"] == 3
