"""The control core is pure: no MAVLink, simulator, dashboard, socket, file or clock code.

``uautopilot.cli.main`` (and ``__main__``) is the package's one edge: it may print, and imports I/O
code lazily inside its subcommands only.
"""

import ast
import pathlib
import subprocess
import sys

import uautopilot

PACKAGE_DIR = pathlib.Path(uautopilot.__file__).parent
EDGE_MODULES = {"__main__.py"}  # and the console-script layer, the package uautopilot.cli
FORBIDDEN_IMPORTS = {
    "pymavlink",
    "jsbsim",
    "rerun",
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
    "mavsdk",
}
FORBIDDEN_CALLS = {"open", "print", "input"}


def _core_sources():
    return [
        p
        for p in sorted(PACKAGE_DIR.rglob("*.py"))
        if p.name not in EDGE_MODULES and p.relative_to(PACKAGE_DIR).parts[0] != "cli"
    ]


def test_core_sources_import_no_io_modules():
    offenders = []
    for path in _core_sources():
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            for name in names:
                if name.split(".")[0] in FORBIDDEN_IMPORTS:
                    offenders.append(
                        f"{path.relative_to(PACKAGE_DIR)}:{node.lineno} imports {name}"
                    )
            if (
                isinstance(node, ast.Call)
                and isinstance(node.func, ast.Name)
                and node.func.id in FORBIDDEN_CALLS
            ):
                offenders.append(
                    f"{path.relative_to(PACKAGE_DIR)}:{node.lineno} calls {node.func.id}"
                )
    assert not offenders, "the control core must stay pure:\n" + "\n".join(offenders)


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
    assert int(out[0]) >= 5, "module discovery found too few uautopilot modules"
    assert out[1] == "", f"importing uautopilot pulled in: {out[1]}"
