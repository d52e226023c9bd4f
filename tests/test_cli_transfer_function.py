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
