"""A parameters file is checked before any node starts: one line, exit code 2, nothing ignored."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from ncs_testbed.cli import main
from ncs_testbed.params_file import MAX_BYTES, ParamsFileError, check_params_file

ROOT = Path(__file__).resolve().parents[1]


def _write(tmp_path: Path, text: str | bytes) -> Path:
    path = tmp_path / "params.yaml"
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    return path


def test_the_shipped_config_passes():
    data = check_params_file(ROOT / "config" / "testbed.yaml")
    assert "pi_controller" in data


def test_wildcards_namespaces_and_builtins_pass(tmp_path):
    path = _write(
        tmp_path,
        "/**:\n  ros__parameters:\n    use_sim_time: true\n    seed: 3\n"
        "/lab/feedback:\n  ros__parameters:\n    delay: 0.02\n    qos_overrides:\n"
        "      /x:\n        publisher:\n          depth: 5\n"
        "recorder:\n  ros__parameters:\n    output: run.mcap\n",
    )
    assert set(check_params_file(path)) == {"/**", "/lab/feedback", "recorder"}


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("dc_motor_sim: [1, 2\n", "not valid YAML"),
        ("- dc_motor_sim\n- pi_controller\n", "expected a mapping of node names"),
        (b"\x89PNG\r\n\x1a\n\x00\xff\xfe", "not UTF-8"),
        ("", "expected a mapping"),
        ("pi_controler:\n  ros__parameters:\n    kp: 0.3\n", "unknown node 'pi_controler'"),
        ("pi_controller:\n  ros__parameters:\n    kpp: 0.3\n", "has no parameter 'kpp'"),
        ("pi_controller:\n  kp: 0.3\n", "must hold one 'ros__parameters' map"),
        ("pi_controller:\n  ros__parameters: 3\n", "must hold one 'ros__parameters' map"),
        ("/**:\n  ros__parameters:\n    nonsense: 1\n", "has no parameter 'nonsense'"),
    ],
)
def test_bad_files_are_refused_with_the_reason(tmp_path, text, message):
    with pytest.raises(ParamsFileError, match=message):
        check_params_file(_write(tmp_path, text))


def test_a_fifo_or_a_huge_file_is_refused_without_reading_it(tmp_path):
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)
    with pytest.raises(ParamsFileError, match="not a regular file"):
        check_params_file(fifo)  # would block in open() if it were read
    big = tmp_path / "big.yaml"
    big.write_bytes(b"#" * (MAX_BYTES + 1))
    with pytest.raises(ParamsFileError, match="larger than"):
        check_params_file(big)


def test_run_refuses_a_bad_file_before_anything_starts(tmp_path, capsys):
    path = _write(tmp_path, "pi_controller:\n  ros__parameters:\n    kpp: 0.3\n")
    code = main(["run", "--params-file", str(path), "--out", str(tmp_path / "run")])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert "kpp" in err[0], err
    assert not (tmp_path / "run" / "logs").exists()  # no node was started


def test_a_model_key_given_twice_is_refused(tmp_path, capsys):
    code = main(["run", "--feedback-delay", "uniform:low=0.01,low=0.02,high=0.03",
                 "--out", str(tmp_path / "run")])  # fmt: skip
    assert code == 2
    assert "low is given twice" in capsys.readouterr().err
