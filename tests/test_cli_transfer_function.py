"""The theory commands on a plant given by its transfer function (``--num/--den``)."""

from __future__ import annotations

import json
import math

import pytest

from ncs_testbed.cli import main


def _json(capsys: pytest.CaptureFixture[str], *words: str) -> dict:
    assert main(list(words)) == 0
    return json.loads(capsys.readouterr().out)


def test_margin_of_a_transfer_function(capsys: pytest.CaptureFixture[str]) -> None:
    # 2/(s+1)²: the gain crossover is ω = 1, where ∠L = −π/2, so τ* = π/2 exactly; 1e-12
    # relative is the direct method's polishing accuracy.
    out = _json(capsys, "margin", "--num", "1", "--den", "1", "2", "1", "--gain", "2", "--json")
    assert out["tau_star"] == pytest.approx(math.pi / 2, rel=1e-12)
    assert out["plant"] == "G(s) = (1)/(s^2 + 2s + 1), K = 2"
    assert out["frequency_margins"]["delay_margin"] == pytest.approx(math.pi / 2, rel=1e-12)


def test_approximations_of_a_transfer_function(capsys: pytest.CaptureFixture[str]) -> None:
    # Padé 1 replaces the phase −ωT by −2·atan(ωT/2) (document 002, eq. 1.12): at ω = 1 it
    # must supply the π/2 left by the plant, so T = 2 exactly.
    rows = _json(
        capsys, "approximations", "--num", "1", "--den", "1", "2", "1", "--gain", "2", "--json"
    )
    pade1 = next(r for r in rows if r["kind"] == "pade" and r["order"] == 1)
    assert pade1["tau_limit"] == pytest.approx(2.0, rel=1e-10)


@pytest.mark.parametrize(
    "words",
    [
        ("margin", "--num", "1", "--den", "1", "1", "--sample-period", "0.001"),
        ("margin", "--gain", "2"),
        ("margin", "--num", "1", "--den", "1", "1", "--coefficients", "paper"),
        ("margin", "--num", "1", "--den", "1", "1", "--kd", "1"),
    ],
)
def test_refusals_name_the_reason(
    capsys: pytest.CaptureFixture[str], words: tuple[str, ...]
) -> None:
    assert main(list(words)) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"ncs-testbed {words[0]}: error: ")
    assert len(err.strip().splitlines()) == 1


def test_critical_gain_of_a_first_order_plant(capsys: pytest.CaptureFixture[str]) -> None:
    # K/(s+1) at T = 1 s: the phase −atan ω − ω = −π at ω* and K* = √(1 + ω*²) (document 002,
    # ch. IV's first plant). Solved here independently; 1e-10 relative is brentq's accuracy
    # on both sides.
    from scipy.optimize import brentq

    w = brentq(lambda x: math.atan(x) + x - math.pi, 0.1, 3.0, xtol=1e-15)
    out = _json(capsys, "critical-gain", "--num", "1", "--den", "1", "1", "--delay", "1", "--json")
    assert out["exact"]["k"] == pytest.approx(math.hypot(1.0, w), rel=1e-10)
    assert out["exact"]["omega"] == pytest.approx(w, rel=1e-10)
    methods = [r["method"] for r in out["rows"]]
    assert methods == [f"pade-{n}" for n in range(1, 7)] + [f"lag-{n}" for n in range(1, 11)]
    # Padé 1 on K/(s+1): (s + 1)(2 + Ts) + K(2 − Ts) = Ts² + (2 + T − KT)s + 2 + 2K, stable
    # while 2 + T − KT > 0, so K* = 1 + 2/T = 3 at T = 1; exact up to rounding.
    assert out["rows"][0]["k"] == pytest.approx(3.0, rel=1e-12)


def test_critical_gain_needs_a_delay(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["critical-gain", "--num", "1", "--den", "1", "1"])
    assert "--delay" in capsys.readouterr().err


def test_critical_gain_of_the_default_loop_at_its_delay_margin(
    capsys: pytest.CaptureFixture[str],
) -> None:
    # At T = τ* the loop is at its limit with its own gains, so K* = 1 and ω = ω_c: two
    # independent computations (critical gain, direct method) meet; τ* is given to 12 digits,
    # so 1e-9 relative.
    margin = _json(capsys, "margin", "--json")
    tau = f"{margin['tau_star']:.12f}"
    out = _json(capsys, "critical-gain", "--delay", tau, "--json")
    assert out["exact"]["k"] == pytest.approx(1.0, rel=1e-9)
    assert out["exact"]["omega"] == pytest.approx(margin["omega_c"], rel=1e-9)


def test_critical_gain_of_a_lab_motor(capsys: pytest.CaptureFixture[str]) -> None:
    # The K* found is checked internally against the direct method (stable just below,
    # unstable just above); here it must also scale the loop to the limit: the scaled loop's
    # delay margin is the delay asked for.
    out = _json(capsys, "critical-gain", "--motor", "lab-1", "--delay", "0.01", "--json")
    k = out["exact"]["k"]
    margin = _json(
        capsys, "margin", "--motor", "lab-1", "--kp", str(0.3 * k), "--ki", str(k), "--json"
    )
    assert margin["tau_star"] == pytest.approx(0.01, rel=1e-9)
