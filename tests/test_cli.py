"""The ``ncs-testbed`` subcommands, run in-process through ``main`` (no DDS involved)."""

import csv
import io
import json

import pytest

from ncs_testbed.cli import main


def run_json(capsys, *argv):
    assert main(list(argv)) == 0
    return json.loads(capsys.readouterr().out)


def test_margin_json_fields(capsys):
    out = run_json(
        capsys, "margin", "--kp", "0.3", "--ki", "1.0", "--coefficients", "paper", "--json"
    )
    # Document 000 §4.1: τ* = 0.04713 s at 18.944 rad/s, RT = +1 (half a printed unit).
    assert out["tau_star"] == pytest.approx(0.04713, abs=5e-6)
    assert out["omega_c"] == pytest.approx(18.944, abs=5e-4)
    assert out["root_tendency"] == 1
    assert out["classification"] == "delay-dependent"
    assert out["crossings"][0] == {
        "omega": out["omega_c"],
        "tau": out["tau_star"],
        "root_tendency": 1,
    }
    assert out["intervals"][0] == [0.0, out["tau_star"]]
    assert out["crosscheck"]["confirms"] is True
    assert out["crosscheck"]["root_imag"] == pytest.approx(out["omega_c"], abs=1e-8)
    assert out["frequency_margins"]["delay_margin"] == pytest.approx(out["tau_star"], rel=1e-8)


def test_margin_default_motor_text(capsys):
    assert main(["margin"]) == 0
    text = capsys.readouterr().out
    for step in ("Step 1.", "Step 2.", "Step 3.", "Step 4.", "Classification: delay-dependent"):
        assert step in text
    assert "confirmed" in text


def test_margin_p_control_has_no_spurious_zero_root(capsys):
    # Ki = 0: the controller has no integrator, so P = D(s), not s·D(s).
    out = run_json(capsys, "margin", "--ki", "0", "--json")
    assert out["classification"] != "zero-root"
    assert len(out["p"]) == 3


def test_margin_delay_independent_json_uses_null(capsys):
    # A tiny P gain on the Ayasun motor: |L| < 1 everywhere, so τ* is infinite → JSON null.
    out = run_json(capsys, "margin", "--kp", "0.001", "--ki", "0", "--json")
    assert out["classification"] == "delay-independent"
    assert out["tau_star"] is None
    assert out["intervals"] == [[0.0, None]]


def test_margin_lab_motor(capsys):
    out = run_json(capsys, "margin", "--motor", "lab-3", "--kp", "1.0", "--ki", "5.0", "--json")
    assert out["classification"] in ("delay-dependent", "delay-independent", "unstable-at-zero")
    if out["classification"] == "delay-dependent":
        assert out["crosscheck"]["confirms"] is True


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["margin", "--kp", "nan"], "must be finite"),
        (["margin", "--motor", "lab-13"], "invalid choice"),
        (["margin", "--kp", "abc"], "not a number"),
    ],
)
def test_margin_bad_options_exit_2(capsys, argv, message):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert message in capsys.readouterr().err


def test_margin_all_zero_gains(capsys):
    assert main(["margin", "--kp", "0", "--ki", "0"]) == 2
    assert "no feedback" in capsys.readouterr().err


def test_paper_coefficients_only_for_ayasun(capsys):
    assert main(["margin", "--motor", "lab-1", "--coefficients", "paper"]) == 2
    assert "ayasun" in capsys.readouterr().err


def test_table_json(capsys):
    rows = run_json(capsys, "table", "--coefficients", "paper", "--json")
    assert len(rows) == 150
    assert set(rows[0]) >= {"kp", "ki", "tau_star", "omega_c", "paper"}
    assert sum(r["agrees"] for r in rows) == 149


def test_table_text_names_the_disagreement(capsys):
    assert main(["table"]) == 0
    text = capsys.readouterr().out
    assert "149 of 150 entries agree" in text
    assert "Kp = 0.9, Ki = 0.2" in text
    assert "misprint" in text


def test_table_csv(capsys):
    assert main(["table", "--csv"]) == 0
    rows = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    assert len(rows) == 150
    assert float(rows[0]["paper"]) == 0.20612


def test_approximations(capsys):
    rows = run_json(capsys, "approximations", "--coefficients", "paper", "--json")
    pade = [r for r in rows if r["kind"] == "pade"]
    lag = [r for r in rows if r["kind"] == "lag"]
    assert [r["order"] for r in pade] == [1, 2, 3, 4, 5, 6]
    assert [r["order"] for r in lag] == list(range(1, 11))
    assert abs(pade[-1]["relative_error"]) < abs(pade[0]["relative_error"])
    assert main(["approximations"]) == 0
    assert "Padé 6" in capsys.readouterr().out


def test_margin_sample_period_adds_tau_star_sampled(capsys):
    from dc_motor_sim.model import AYASUN_2013
    from ncs_testbed.margins.sampled import sampled_delay_margin

    out = run_json(capsys, "margin", "--sample-period", "0.001", "--integrator", "tustin",
                   "--json")  # fmt: skip
    expected = sampled_delay_margin(AYASUN_2013, 0.3, 1.0, h=0.001, integrator="tustin")
    assert out["tau_star_sampled"] == expected.tau_star_sampled
    assert out["sample_period"] == 0.001
    assert out["integrator"] == "tustin"
    # Sampling with a hold costs delay margin, less than one period (the ZOH's h/2 plus the
    # discrete integrator's phase; tests/test_sampled.py checks the size per integrator).
    assert 0.0 < out["tau_star"] - out["tau_star_sampled"] < 0.001


def test_margin_without_sample_period_has_null_sampled(capsys):
    out = run_json(capsys, "margin", "--json")
    assert out["tau_star_sampled"] is None


def test_margin_sample_period_needs_physical_coefficients(capsys):
    assert main(["margin", "--sample-period", "0.001", "--coefficients", "paper"]) == 2
    assert "physical" in capsys.readouterr().err


# -- run: delay flags (parsed and validated in-process; nothing is started) --------------------


def run_spec(*argv):
    from ncs_testbed.cli import build_parser
    from ncs_testbed.cli.run import spec_from_args

    return spec_from_args(build_parser().parse_args(["run", *argv]))


@pytest.mark.parametrize(
    ("argv", "model", "fields"),
    [
        (["--feedforward-delay", "0.02"], "constant", {"delay": 0.02}),
        (["--feedforward-delay", "constant:delay=0.02"], "constant", {"delay": 0.02}),
        (["--feedforward-delay", "uniform:low=0.01,high=0.03"], "uniform",
         {"delay_low": 0.01, "delay_high": 0.03}),
        (["--feedforward-delay", "2e-2"], "constant", {"delay": 0.02}),
    ],
)  # fmt: skip
def test_run_delay_is_a_number_or_a_model(capsys, argv, model, fields):
    spec = run_spec(*argv)
    assert spec.feedforward.delay_model == model
    for name, value in fields.items():
        assert getattr(spec.feedforward, name) == value
    assert spec.feedback.delay_model == "constant"
    assert spec.feedback.delay == 0.0
    assert capsys.readouterr().err == ""  # the new names never warn


@pytest.mark.parametrize("path", ["feedback", "feedforward"])
def test_run_deprecated_delay_alias_warns_once_and_still_works(capsys, path):
    old = run_spec(f"--delay-{path}", "0.03")
    err = capsys.readouterr().err
    assert err == f"ncs-testbed run: warning: --delay-{path} is deprecated, use --{path}-delay S\n"
    assert getattr(old, path) == getattr(run_spec(f"--{path}-delay", "0.03"), path)
    assert getattr(old, path).delay == 0.03


def test_run_delay_and_its_alias_together_are_refused(capsys):
    from ncs_testbed.spec import SpecError

    with pytest.raises(SpecError, match="deprecated alias"):
        run_spec("--feedback-delay", "0.01", "--delay-feedback", "0.02")


@pytest.mark.parametrize(
    ("value", "message"),
    [("-0.1", "delay"), ("nan", "delay"), ("warp:speed=9", "unknown model"), ("0.1s", "unknown")],
)
def test_run_bad_delay_refused(value, message):
    from ncs_testbed.spec import SpecError

    with pytest.raises(SpecError, match=message):
        run_spec("--feedback-delay", value)


def test_replay_start_delay_and_its_deprecated_alias(capsys):
    from ncs_testbed.cli import build_parser

    parser = build_parser()
    assert parser.parse_args(["replay", "x.mcap", "--start-delay", "2.5"]).start_delay == 2.5
    assert capsys.readouterr().err == ""
    assert parser.parse_args(["replay", "x.mcap", "--delay", "2.5"]).start_delay == 2.5
    err = capsys.readouterr().err
    assert err == "ncs-testbed replay: warning: --delay is deprecated, use --start-delay S\n"
    assert parser.parse_args(["replay", "x.mcap"]).start_delay == 1.0
