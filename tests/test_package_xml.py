"""package.xml declares every third-party import of the package's modules.

A ROS user installs the dependencies with ``rosdep install --from-paths``, which reads only
package.xml: an import missing there fails at run time on a fresh machine. Each import name
maps to the rosdep key that provides it, or to the name a comment in package.xml declares
where rosdistro has no key (``no rosdep key: NAME``).
"""

import ast
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# The package's own Python packages: every folder at the root with an __init__.py.
FIRST_PARTY = {p.parent.name for p in ROOT.glob("*/__init__.py")} - {"tests", "benchmarks"}
# Import name → rosdep key (or the comment-declared name where rosdistro has none).
ROSDEP = {
    "rclpy": "rclpy",
    "builtin_interfaces": "builtin_interfaces",
    "rcl_interfaces": "rcl_interfaces",
    "sensor_msgs": "sensor_msgs",
    "geometry_msgs": "geometry_msgs",
    "std_msgs": "std_msgs",
    "diagnostic_msgs": "diagnostic_msgs",
    "rosgraph_msgs": "rosgraph_msgs",
    "rosidl_parser": "rosidl_parser",
    "ament_index_python": "ament_index_python",
    "launch": "launch",
    "launch_ros": "launch_ros",
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "matplotlib": "python3-matplotlib",
    "yaml": "python3-yaml",
    "zstandard": "python3-zstandard",
    "mcap": "mcap",
    "mcap_ros2": "mcap_ros2",
    "distributed": "distributed",
    "control": "control",
}


def _sources() -> list[Path]:
    files = [f for pkg in sorted(FIRST_PARTY) for f in (ROOT / pkg).rglob("*.py")]
    # The installed node scripts and the launch file run in the same environment.
    return [*files, *sorted((ROOT / "bin").iterdir()), *sorted((ROOT / "launch").glob("*.py"))]


def third_party_imports(path: Path) -> set[str]:
    """Top-level names of the absolute imports in one file, less stdlib and first party."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names |= {a.name.partition(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.partition(".")[0])
    return names - set(sys.stdlib_module_names) - FIRST_PARTY - {"__future__"}


def declared() -> set[str]:
    """exec_depend keys, and the names declared in ``no rosdep key: NAME`` comments."""
    text = (ROOT / "package.xml").read_text()
    root = ET.fromstring(text)
    keys = {e.text.strip() for e in root.iter("exec_depend")}
    keys |= {e.text.strip() for e in root.iter("depend")}
    return keys | set(re.findall(r"no rosdep key: (\S+)", text))


def test_every_third_party_import_is_declared():
    missing = {}
    for path in _sources():
        for name in third_party_imports(path):
            key = ROSDEP.get(name)
            if key is None or key not in declared():
                missing.setdefault(name, []).append(str(path.relative_to(ROOT)))
    assert not missing, f"add to package.xml (and to ROSDEP here): {missing}"


def test_table_has_no_stale_entries():
    used = set().union(*(third_party_imports(p) for p in _sources()))
    assert set(ROSDEP) - used <= {"ament_index_python"}  # declared for ros2 run/launch lookups


def test_scan_finds_imports(tmp_path):
    # The check above must be able to fail: a module importing an undeclared package.
    f = tmp_path / "m.py"
    f.write_text("import os\nimport yaml.constructor\nfrom rosbags.rosbag2 import Reader\n"
                 "from . import sibling\nfrom ncs_testbed import spec\n")  # fmt: skip
    assert third_party_imports(f) == {"yaml", "rosbags"}
    assert "rosbags" not in declared()


@pytest.mark.parametrize("key", ["python3-yaml", "python3-matplotlib", "mcap", "mcap_ros2"])
def test_declared(key):
    assert key in declared()
