"""The import contract: pure modules never import rclpy, and the project has no import circle.

Modules are discovered by walking the project's packages (every top-level directory of the
repository with an ``__init__.py``, other than the tests and benchmarks), so a new module or a
new package is covered without touching this file.

Pure means everything except the ROS shells: ``ncs_testbed/ros/**``, ``ncs_testbed/cli/**``,
the node modules ``*/node.py``, the lockstep participant and owner, and the node-shell package
``ncs_nodekit``.

Why one subprocess is enough for the rclpy check. The check runs in a fresh interpreter that
imports every pure module in turn and looks at ``sys.modules`` after each. ``sys.modules`` only
grows, and every module body runs exactly once in that process, whether our loop or an earlier
module triggered it; so if any pure module imports rclpy at import time, directly or through
``sensor_msgs.msg`` and the like, rclpy is in ``sys.modules`` after the import that ran it. The
verdict does not depend on the order. What the order can blur is only the blame (the module our
loop was importing may not be the one whose body asked for rclpy), so an import hook records the
project files on the stack at the moment rclpy is first requested. Emptying ``sys.modules``
or ``importlib.reload`` between imports would not give a fresh interpreter: extension modules
and the objects already created stay, and reloading makes second copies of classes. One
subprocess per module would also be correct, at a numpy+scipy start-up per module.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_NOT_PACKAGES = frozenset(("tests", "benchmarks"))

# Modules allowed to import rclpy, as (path prefix relative to ROOT) or file names.
_ROS_PREFIXES = ("ncs_testbed/ros/", "ncs_testbed/cli/", "ncs_nodekit/")
_ROS_FILES = frozenset(("ncs_lockstep/owner.py", "ncs_lockstep/participant.py"))


def project_packages() -> list[str]:
    """The project's top-level packages: directories of ROOT holding an ``__init__.py``."""
    return sorted(
        p.name
        for p in ROOT.iterdir()
        if p.is_dir() and p.name not in _NOT_PACKAGES and (p / "__init__.py").is_file()
    )


def module_files() -> dict[str, Path]:
    """Dotted module name -> file, for every module of every project package."""
    out: dict[str, Path] = {}
    for pkg in project_packages():
        for path in sorted((ROOT / pkg).rglob("*.py")):
            rel = path.relative_to(ROOT).with_suffix("")
            parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
            out[".".join(parts)] = path
    return out


def is_pure(path: Path) -> bool:
    """Whether the module at ``path`` is held to the no-rclpy contract."""
    rel = path.relative_to(ROOT).as_posix()
    return not (rel.startswith(_ROS_PREFIXES) or rel in _ROS_FILES or path.name == "node.py")


def pure_modules() -> list[str]:
    # A __main__ module runs its program when imported: it is an entry point, not a library.
    return [
        name
        for name, path in module_files().items()
        if is_pure(path) and not name.endswith("__main__")
    ]


def run_check(names: list[str]) -> dict:
    """Import ``names`` one by one in a fresh interpreter; its report (see _CHECK)."""
    done = subprocess.run(
        [sys.executable, "-c", _CHECK, str(ROOT), json.dumps(names)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=300,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


_CHECK = r"""
import importlib, json, sys, traceback

root = sys.argv[1]
names = json.loads(sys.argv[2])
blame = []


class _Watch:
    # Records the project files on the stack when rclpy is first requested; finds nothing.
    def find_spec(self, name, path=None, target=None):
        if (name == "rclpy" or name.startswith("rclpy.")) and not blame:
            blame.extend(
                f"{f.filename[len(root) + 1:]}:{f.lineno}"
                for f in traceback.extract_stack()
                if f.filename.startswith(root + "/")
            )
        return None


sys.meta_path.insert(0, _Watch())
report = {"preloaded": "rclpy" in sys.modules, "after": None, "errors": {}, "blame": blame}
for name in names:
    try:
        importlib.import_module(name)
    except Exception as exc:  # any failure to import is a finding, reported by name
        report["errors"][name] = f"{type(exc).__name__}: {exc}"
    if report["after"] is None and "rclpy" in sys.modules:
        report["after"] = name
print(json.dumps(report))
"""


def test_module_discovery_sees_the_packages():
    # Guards the walk itself: a walk that found nothing would make the checks below vacuous.
    mods = module_files()
    for name in (
        "ncs_testbed.spec",
        "dc_motor_sim.model",
        "pi_controller.law",
        "delay_relay.channel",
        "ncs_lockstep.protocol",
    ):
        assert name in mods
    pure = set(pure_modules())
    assert "ncs_testbed.margins.direct_method" in pure
    ros = {"dc_motor_sim.node", "shear_frame_sim.node", "ncs_testbed.ros.monitor"}
    assert not (ros | {"ncs_lockstep.owner"}) & pure
    assert {"shear_frame_sim.simulator", "shear_frame_sim.ground"} <= pure


def test_pure_modules_do_not_import_rclpy():
    report = run_check(pure_modules())
    assert not report["preloaded"], "rclpy is imported at interpreter start-up"
    assert not report["errors"], f"pure modules that do not import: {report['errors']}"
    assert report["after"] is None, (
        f"rclpy entered sys.modules while importing {report['after']}; "
        f"project frames when it was requested: {report['blame']}"
    )


def test_the_rclpy_check_can_fail():
    # The same script on a module known to import rclpy must blame it.
    report = run_check(["ncs_testbed.ros.monitor"])
    assert report["after"] == "ncs_testbed.ros.monitor"
    assert any(b.startswith("ncs_testbed/ros/monitor.py:") for b in report["blame"])


# ---------------------------------------------------------------- import graph


def imports_of(name: str, path: Path, modules: set[str]) -> set[str]:
    """Project modules that module ``name`` (file ``path``) imports, anywhere in its body.

    ``import a.b`` is an import of ``a.b``; ``from a import b`` is one of ``a.b`` when that is
    a module, else of ``a`` (its ``__init__``). Relative imports are resolved against the
    module's package.
    """
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base_parts = package.split(".")
                if node.level > 1:
                    base_parts = base_parts[: -(node.level - 1)]
                base = ".".join(base_parts)
                base = f"{base}.{node.module}" if node.module else base
            else:
                base = node.module or ""
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                found.add(sub if sub in modules else base)
    return {m for m in found if m in modules and m != name}


def import_graph() -> dict[str, set[str]]:
    files = module_files()
    names = set(files)
    return {name: imports_of(name, path, names) for name, path in files.items()}


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` as a closed path ``[a, b, ..., a]``, or None (iterative DFS)."""
    white, grey, black = 0, 1, 2
    colour = dict.fromkeys(graph, white)
    for start in sorted(graph):
        if colour[start] != white:
            continue
        stack = [(start, iter(sorted(graph[start])))]
        path = [start]
        colour[start] = grey
        while stack:
            node, children = stack[-1]
            child = next(children, None)
            if child is None:
                stack.pop()
                path.pop()
                colour[node] = black
            elif colour[child] == grey:
                return [*path[path.index(child) :], child]
            elif colour[child] == white:
                colour[child] = grey
                path.append(child)
                stack.append((child, iter(sorted(graph[child]))))
    return None


def test_no_import_cycle():
    graph = import_graph()
    assert len(graph) > 50  # the walk found the project (guards against a vacuous pass)
    cycle = find_cycle(graph)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_find_cycle_finds_one():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set(), "c": {"a", "b"}}) is None


def test_imports_of_resolves_relative_and_from_imports(tmp_path):
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("from .a import thing\n")
    (pkg / "a.py").write_text("def f():\n    from pkg import b\n    import pkg.c\n")
    (pkg / "b.py").write_text("from . import a\nfrom pkg import constant\n")
    (pkg / "c.py").write_text("")
    mods = {"pkg", "pkg.a", "pkg.b", "pkg.c"}
    assert imports_of("pkg", pkg / "__init__.py", mods) == {"pkg.a"}
    assert imports_of("pkg.a", pkg / "a.py", mods) == {"pkg.b", "pkg.c"}
    assert imports_of("pkg.b", pkg / "b.py", mods) == {"pkg.a", "pkg"}
