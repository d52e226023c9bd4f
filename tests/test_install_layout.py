"""The installed package has the layout that ``ros2 run`` and ament_index_python expect.

ros2cli is not installable here, so this checks what ``ros2 run ncs_testbed <exe>`` reads: the
package marker in the ament resource index, ``share/ncs_testbed/package.xml``, and an executable
file ``lib/ncs_testbed/<exe>`` under the package prefix for each node. The command line
``ncs-testbed`` is a console script on PATH. Each executable is installed exactly once.
"""

import os
import subprocess
import sys
from importlib.metadata import distribution
from pathlib import Path

import pytest

CLI = "ncs-testbed"
NODES = [
    "dc_motor_sim",
    "shear_frame_sim",
    "pi_controller",
    "delay_relay",
    "recorder",
    "replay",
    "lockstep_clock",
    "structure_controller",
]


@pytest.fixture(scope="module")
def prefix() -> Path:
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    from ament_index_python.packages import get_package_prefix, get_package_share_directory

    root = Path(get_package_prefix("ncs_testbed"))
    assert (Path(get_package_share_directory("ncs_testbed")) / "package.xml").is_file()
    return root


def test_package_prefix_is_this_environment(prefix):
    assert prefix.resolve() == Path(sys.prefix).resolve()


def test_cli_is_a_console_script_only(prefix):
    # A user command, not a node: on PATH, and not a second copy under lib/ncs_testbed.
    assert not (prefix / "lib" / "ncs_testbed" / CLI).exists()
    script = prefix / "bin" / CLI
    assert os.access(script, os.X_OK)
    done = subprocess.run(
        [str(script), "--version"], capture_output=True, text=True, timeout=60, check=False
    )
    assert done.returncode == 0, done.stderr
    assert "ncs-testbed" in done.stdout


def test_each_executable_installed_exactly_once(prefix):
    names = {CLI, *NODES}
    # What the installed distribution recorded, wherever it put it...
    recorded = [Path(f).name for f in distribution("ncs_testbed").files]
    assert {n: recorded.count(n) for n in names} == dict.fromkeys(names, 1)
    # ...and what is on disk in the two places an executable can be looked up.
    on_disk = [
        p.name
        for folder in (prefix / "bin", prefix / "lib" / "ncs_testbed")
        for p in folder.iterdir()
        if p.name in names
    ]
    assert sorted(on_disk) == sorted(names)
    assert {p.name for p in (prefix / "lib" / "ncs_testbed").iterdir()} == set(NODES)


def test_find_executable_is_the_ros2_run_path(prefix):
    from ncs_testbed.ros.processes import find_executable

    for exe in NODES:
        assert find_executable(exe) == prefix / "lib" / "ncs_testbed" / exe
    with pytest.raises(FileNotFoundError, match="lib/ncs_testbed"):
        find_executable(CLI)


@pytest.mark.parametrize("exe", NODES)
def test_node_executables_under_lib(prefix, exe):
    # `ros2 run ncs_testbed <node>` runs this file; starting one is an integration test.
    path = prefix / "lib" / "ncs_testbed" / exe
    assert path.is_file()
    assert os.access(path, os.X_OK)
    assert path.read_text().startswith("#!/usr/bin/env python3")


def test_launch_file_installed(prefix):
    assert (prefix / "share" / "ncs_testbed" / "launch" / "testbed.launch.py").is_file()


def test_console_script_installed():
    script = Path(sys.executable).parent / "ncs-testbed"
    done = subprocess.run(
        [str(script), "margin", "--json"], capture_output=True, text=True, timeout=60, check=False
    )
    assert done.returncode == 0, done.stderr
    assert '"tau_star"' in done.stdout


def test_package_xml_format_3(prefix):
    text = (prefix / "share" / "ncs_testbed" / "package.xml").read_text()
    assert '<package format="3">' in text
    assert "<build_type>ament_python</build_type>" in text


def test_fastdds_profile_is_installed_next_to_its_module(prefix, tmp_path):
    # Every run selects it by path (FASTRTPS_DEFAULT_PROFILES_FILE): the installed package must
    # carry it, where the installed module looks (run from elsewhere, so not the source tree).
    recorded = {f.as_posix() for f in distribution("ncs_testbed").files}
    assert "ncs_testbed/ros/fastdds_localhost.xml" in recorded
    code = "from ncs_testbed.ros.environment import FASTDDS_PROFILE as p; print(p, p.is_file())"
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=60,
        check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    path, exists = done.stdout.split()
    assert exists == "True"
    assert Path(path).is_relative_to(prefix)
