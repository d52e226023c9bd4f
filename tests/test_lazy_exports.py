"""Packages load their submodules on first use, and the command line only the subcommand it runs.

Start-up matters because a lockstep run starts six to eight Python processes at once, each
importing the project's packages: a package ``__init__`` that imported every submodule made any
one import pay for all (the structure theory for a motor run, scipy for ``ncs-testbed --help``).
"""

from __future__ import annotations

import argparse
import importlib
import json
import subprocess
import sys

import pytest

LAZY_PACKAGES = (
    "dc_motor_sim",
    "delay_relay",
    "pi_controller",
    "shear_frame_sim",
    "structure_controller",
    "ncs_testbed.recording",
    "ncs_testbed.margins.structure",
)


def _fresh(code: str) -> object:
    """Run ``code`` in a fresh interpreter; the JSON it prints."""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return json.loads(done.stdout)


@pytest.mark.parametrize("package", LAZY_PACKAGES)
def test_every_public_name_resolves_to_its_submodules_object(package):
    pkg = importlib.import_module(package)
    assert set(pkg._WHERE) == set(pkg.__all__)
    for name in pkg.__all__:
        where = importlib.import_module(f"{package}.{pkg._WHERE[name]}")
        assert getattr(pkg, name) is getattr(where, name), name
    assert set(pkg.__all__) <= set(dir(pkg))
    with pytest.raises(AttributeError, match="no attribute 'no_such_name'"):
        _ = pkg.no_such_name


@pytest.mark.parametrize("package", LAZY_PACKAGES)
def test_importing_the_package_imports_none_of_its_submodules(package):
    code = (
        f"import sys, json, {package}; "
        f"print(json.dumps(sorted(m for m in sys.modules if m.startswith('{package}.'))))"
    )
    assert _fresh(code) == []


def test_a_function_keeps_its_name_over_its_submodule():
    # characteristic, gain_margin and root_locus are both a submodule and its function.
    code = (
        "import json, ncs_testbed.margins.structure.characteristic as _, "
        "ncs_testbed.margins.structure.gain_margin as _, "
        "ncs_testbed.margins.structure.root_locus as _\n"
        "import ncs_testbed.margins.structure as s\n"
        "print(json.dumps([callable(s.characteristic), callable(s.gain_margin), "
        "callable(s.root_locus), type(s.characteristic).__name__]))"
    )
    assert _fresh(code) == [True, True, True, "function"]


def test_the_command_line_imports_only_the_subcommand_it_runs():
    code = (
        "import sys, json\n"
        "from ncs_testbed.cli import build_parser\n"
        "build_parser(('table',)).parse_args(['table'])\n"
        "print(json.dumps([m for m in ('scipy', 'rclpy', 'ncs_testbed.cli.margin', "
        "'ncs_testbed.cli.run', 'ncs_testbed.cli.table') if m in sys.modules]))"
    )
    assert _fresh(code) == ["ncs_testbed.cli.table"]


def test_a_lockstep_run_parses_without_rclpy_or_scipy():
    code = (
        "import sys, json\n"
        "from ncs_testbed.cli import build_parser\n"
        "from ncs_testbed.cli.run import spec_from_args\n"
        "spec_from_args(build_parser(('run',)).parse_args(['run', '--time-mode', 'lockstep']))\n"
        "print(json.dumps([m for m in ('scipy', 'rclpy') if m in sys.modules]))"
    )
    assert _fresh(code) == []


def _subparsers(parser: argparse.ArgumentParser) -> argparse._SubParsersAction:
    (sub,) = (a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sub


def test_placeholder_help_lines_are_the_subcommands_own():
    from ncs_testbed.cli import SUBCOMMANDS, build_parser

    full = {a.dest: a.help for a in _subparsers(build_parser())._choices_actions}
    light = {a.dest: a.help for a in _subparsers(build_parser(()))._choices_actions}
    assert list(full) == list(SUBCOMMANDS) == list(light)
    assert full == light == {name: help_line for name, (_, help_line) in SUBCOMMANDS.items()}
