"""Rational plants, the delayed loop built from them, and the loop options of the CLI."""

from __future__ import annotations

import argparse
import math

import numpy as np
import pytest

from dc_motor_sim.presets import get_motor
from ncs_testbed.cli.loop_options import add_plant_options, loop_from_args
from ncs_testbed.margins.characteristic import loop_equation
from ncs_testbed.margins.direct_method import delay_margin
from ncs_testbed.margins.quasipoly import MarginError
from ncs_testbed.margins.rational import DelayedLoop, Rational, controller, motor_plant

# Products and sums of small integer-coefficient polynomials are exact in floating point, so
# the algebra below is compared exactly; evaluations get 1e-12 relative (a few roundings).
_EVAL = 1e-12


def test_descending_and_ascending_agree() -> None:
    g = Rational.from_descending([2, 1], [1, 3, 2])
    assert g.num.tolist() == [1.0, 2.0]
    assert g.den.tolist() == [2.0, 3.0, 1.0]
    assert g.relative_degree == 1
    s = 0.3 + 1.7j
    assert g(s) == pytest.approx((2 * s + 1) / (s * s + 3 * s + 2), rel=_EVAL)


def test_leading_zeros_are_dropped() -> None:
    # A user's "--den 0 1 2 1" is the same second-order denominator.
    g = Rational.from_descending([1], [0, 1, 2, 1])
    assert g.den.tolist() == [1.0, 2.0, 1.0]


@pytest.mark.parametrize(
    ("num", "den"),
    [([0], [1, 1]), ([1], [0, 0]), ([math.nan], [1, 1]), ([1], [1, math.inf]), ([], [1])],
)
def test_bad_coefficients_are_refused(num: list[float], den: list[float]) -> None:
    with pytest.raises(MarginError):
        Rational.from_descending(num, den)


def test_block_algebra() -> None:
    # Document 003, eqs. 3.27–3.30: series, parallel, negative and positive feedback.
    g = Rational.from_descending([1], [1, 1])
    h = Rational.from_descending([1], [1, 0])
    assert (g * h).den.tolist() == [0.0, 1.0, 1.0]
    assert (g + h).num.tolist() == [1.0, 2.0]  # 1/(s+1) + 1/s = (2s + 1)/(s(s+1))
    neg, pos = g.feedback(h), g.feedback(h, sign=+1)
    assert neg.num.tolist() == [0.0, 1.0]
    assert neg.den.tolist() == [1.0, 1.0, 1.0]
    assert pos.den.tolist() == [-1.0, 1.0, 1.0]
    s = 0.7 - 0.2j
    assert neg(s) == pytest.approx(g(s) / (1 + g(s) * h(s)), rel=_EVAL)
    with pytest.raises(MarginError):
        g.feedback(h, sign=0)


def test_motor_loop_equals_the_document_000_equation() -> None:
    # The rational path must give document 000's P + Q e^{-sτ} (eqs. 5–7) coefficient for
    # coefficient: both are the same products, so only the order of roundings may differ.
    motor = get_motor("ayasun")
    loop = DelayedLoop(motor_plant(motor), controller(0.3, 1.0))
    ours, ref = loop.equation(), loop_equation(motor, 0.3, 1.0)
    np.testing.assert_allclose(ours.p.coef, ref.p.coef, rtol=1e-15)
    np.testing.assert_allclose(ours.q.coef, ref.q.coef, rtol=1e-15)


def test_second_order_loop_margin_is_closed_form() -> None:
    # 2/(s+1)²: |L(jω)| = 1 at ω = 1, where ∠L = −π/2, so τ* = (π − π/2)/1 = π/2 exactly.
    loop = DelayedLoop(Rational.from_descending([1], [1, 2, 1]), controller(kp=2.0))
    result = delay_margin(loop.equation())
    assert result.tau_star == pytest.approx(math.pi / 2, rel=1e-12)
    assert result.omega_c == pytest.approx(1.0, rel=1e-12)


def test_non_strictly_proper_loop_is_refused_with_a_reason() -> None:
    loop = DelayedLoop(Rational.from_descending([1], [1, 1]), controller(1.0, 0.0, 0.5))
    with pytest.raises(MarginError, match="not strictly proper"):
        loop.equation()


def test_frequency_response_and_scaling() -> None:
    loop = DelayedLoop(Rational.from_descending([1], [1, 1]), controller(kp=3.0), delay=0.5)
    w = 2.0
    expected = 3.0 / (1j * w + 1) * np.exp(-1j * w * 0.5)
    assert loop.frequency_response(w) == pytest.approx(expected, rel=_EVAL)
    assert loop.scaled(2.0).frequency_response(w) == pytest.approx(2 * expected, rel=_EVAL)
    assert loop.with_delay(0.0).frequency_response(w) == pytest.approx(3 / (1j * w + 1))
    with pytest.raises(MarginError):
        loop.with_delay(-1.0)


def test_python_control_round_trip() -> None:
    g = Rational.from_descending([1, 2], [1, 3, 5, 7])
    back = Rational.from_control(g.to_control())
    assert back.num.tolist() == g.num.tolist()
    assert back.den.tolist() == g.den.tolist()


def _parse(*words: str) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    add_plant_options(p)
    return p.parse_args(list(words))


def test_default_loop_is_document_000() -> None:
    loop = loop_from_args(_parse())
    assert loop.label == "ayasun, PI Kp = 0.3, Ki = 1"
    ref = loop_equation(get_motor("ayasun"), 0.3, 1.0)
    np.testing.assert_allclose(loop.equation().q.coef, ref.q.coef, rtol=1e-15)


def test_transfer_function_defaults_to_unity_feedback() -> None:
    loop = loop_from_args(_parse("--num", "1", "--den", "1", "2", "1", "--delay", "0.2"))
    assert loop.open_loop.num.tolist() == [1.0]
    assert loop.delay == 0.2
    assert "K = 1" in loop.label


def test_transfer_function_with_pi() -> None:
    loop = loop_from_args(_parse("--num", "1", "--den", "1", "1", "--ki", "2"))
    # An unset Kp is 0 on a transfer function: C = 2/s.
    assert loop.open_loop.num.tolist() == [2.0]
    assert loop.open_loop.den.tolist() == [0.0, 1.0, 1.0]


@pytest.mark.parametrize(
    ("words", "message"),
    [
        (("--num", "1"), "go together"),
        (("--motor", "lab-1", "--num", "1", "--den", "1", "1"), "not both"),
        (("--gain", "2", "--kp", "1"), "cannot be combined"),
    ],
)
def test_contradictory_options_are_refused(words: tuple[str, ...], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        loop_from_args(_parse(*words))
