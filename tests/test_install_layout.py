"""The installed package has the layout that ``ros2 run`` and ament_index_python expect.

ros2cli is not installable here, so this checks what ``ros2 run ncs_testbed <exe>`` reads: the
package marker in the ament resource index, ``share/ncs_testbed/package.xml``, and an executable
file ``lib/ncs_testbed/<exe>`` under the package prefix. It runs that file, as ros2 run would.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

EXECUTABLES = ["ncs-testbed"]
NODES = ["dc_motor_sim", "pi_controller", "delay_relay", "recorder", "replay", "lockstep_clock"]


@pytest.fixture(scope="module")
def prefix() -> Path:
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    from ament_index_python.packages import get_package_prefix, get_package_share_directory

    root = Path(get_package_prefix("ncs_testbed"))
    assert (Path(get_package_share_directory("ncs_testbed")) / "package.xml").is_file()
    return root


def test_package_prefix_is_this_environment(prefix):
    assert prefix.resolve() == Path(sys.prefix).resolve()


@pytest.mark.parametrize("exe", EXECUTABLES)
def test_executable_under_lib(prefix, exe):
    path = prefix / "lib" / "ncs_testbed" / exe
    assert path.is_file()
    assert os.access(path, os.X_OK)
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    done = subprocess.run(
        [str(path), "--version"], capture_output=True, text=True, env=env, timeout=60, check=False
    )
    assert done.returncode == 0, done.stderr
    assert "ncs-testbed" in done.stdout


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
