"""The four criteria together, each against the exact direct method; `ncs-testbed criteria`."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from dc_motor_sim.presets import get_motor
from ncs_testbed.cli import main
from ncs_testbed.margins.criteria.agreement import assess
from ncs_testbed.margins.direct_method import delay_margin
from ncs_testbed.margins.quasipoly import MarginError
from ncs_testbed.margins.rational import DelayedLoop, Rational, controller, motor_plant

MOTOR = DelayedLoop(motor_plant(get_motor("ayasun")), controller(0.3, 1.0))


@pytest.mark.parametrize(("delay", "stable"), [(0.0, True), (0.02, True), (0.06, False)])
def test_motor_loop(delay: float, stable: bool) -> None:
    # Document 000's loop: τ* = 47.12 ms, so stable at 0 and 20 ms, unstable at 60 ms.
    report = assess(MOTOR.with_delay(delay))
    assert report.stable is stable
    assert report.agree
    names = {v.name: v for v in report.verdicts}
    # The polynomial criteria apply without a delay only.
    assert names["Hurwitz"].applicable is (delay == 0.0)
    assert names["Mikhailov"].applicable is (delay == 0.0)
    assert names["Nyquist"].applicable
    assert names["Nyquist"].stable is stable
    assert "agree with the direct method" in report.agreement_line()
    assert len(report.approximations) == 1 + 6 + 10


def test_unstable_without_delay() -> None:
    # K/(s+1)³ is at its Routh limit at K = 8: K = 10 is unstable already at T = 0.
    loop = DelayedLoop(Rational.from_descending([1], [1, 3, 3, 1]), controller(kp=10.0))
    report = assess(loop, approximations=False)
    assert report.stable is False
    assert report.agree
    assert all(v.stable is False for v in report.verdicts if v.applicable)
    assert report.hurwitz.applicable


def test_open_loop_unstable_plant() -> None:
    # 2/(s − 1): stable under feedback; |L(jω)| = 1 at ω = √3 where ∠L = −2π/3, so
    # τ* = (π/3)/√3 = 0.6046 s. The simple Bode criterion is not proven with an open-loop
    # right-half-plane pole; Nyquist counts P₊ = 1 and one counter-clockwise encirclement.
    loop = DelayedLoop(Rational.from_descending([1], [1, -1]), controller(kp=2.0), 0.1)
    report = assess(loop, approximations=False)
    assert report.direct.tau_star == pytest.approx(math.pi / (3 * math.sqrt(3)), rel=1e-12)
    assert report.stable
    assert report.agree
    bode = next(v for v in report.verdicts if v.name == "Bode")
    assert not bode.applicable
    assert "inconclusive" in bode.note
    assert report.nyquist is not None
    assert report.nyquist.rhp_poles == 1
    assert report.nyquist.encirclements == -1


def test_a_neutral_loop_is_refused() -> None:
    loop = DelayedLoop(Rational.from_descending([1], [1, 1]), controller(1.0, 0.0, 0.5), 0.1)
    with pytest.raises(MarginError, match="not strictly proper"):
        assess(loop)


_POLE = st.floats(0.2, 5.0)


@st.composite
def _loops(draw: st.DrawFn) -> DelayedLoop:
    """A stable plant of order 1–3 (real poles or one lightly to well damped pair), P or PI."""
    kind = draw(st.sampled_from(["real", "pair"]))
    if kind == "real":
        den = Rational.constant(1.0)
        for _ in range(draw(st.integers(1, 3))):
            den = den * Rational([draw(_POLE), 1.0], [1.0])
    else:
        wn, zeta = draw(_POLE), draw(st.floats(0.05, 1.5))
        den = Rational([wn * wn, 2 * zeta * wn, 1.0], [1.0])
    plant = Rational([1.0], den.num)
    ki = draw(st.sampled_from([0.0, draw(st.floats(0.05, 2.0))]))
    return DelayedLoop(plant, controller(draw(st.floats(0.1, 20.0)), ki))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(loop=_loops(), fraction=st.floats(0.0, 2.5))
def test_every_criterion_that_applies_agrees(loop: DelayedLoop, fraction: float) -> None:
    # Delays drawn relative to the exact τ* (or an absolute range for delay-independent
    # loops), kept 1e-6 away from every crossing delay, where the loop is on the boundary.
    direct = delay_margin(loop.equation())
    scale = direct.tau_star if math.isfinite(direct.tau_star) else 1.0
    t = fraction * scale
    assume(all(abs(c.tau - t) > 1e-6 * max(c.tau, 1e-9) for c in direct.crossings))
    report = assess(loop.with_delay(t), approximations=False)
    assert report.agree, report.agreement_line() + "\n" + repr(report.verdicts)
    assert report.verdicts[2].applicable, "Nyquist must decide every loop off the boundary"


def test_cli_on_the_default_loop(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["criteria", "--delay", "0.02", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["agree"] is True
    assert out["direct_method"]["stable"] is True
    # The Bode delay margin left at T = 20 ms plus T is τ*: both refined to ~1e-14.
    assert out["bode"]["delay_limit"] == pytest.approx(out["direct_method"]["tau_star"], rel=1e-9)


@pytest.mark.parametrize(
    "words",
    [
        ("--motor", "lab-1", "--delay", "0.05"),
        ("--num", "1", "--den", "1", "2", "1", "--gain", "2", "--delay", "1.0"),
        ("--num", "1", "--den", "1", "1", "0", "--kp", "3", "--delay", "0.7"),
    ],
)
def test_cli_on_a_lab_motor_and_transfer_functions(
    capsys: pytest.CaptureFixture[str], words: tuple[str, ...]
) -> None:
    assert main(["criteria", *words]) == 0
    text = capsys.readouterr().out
    assert "agree with the direct method" in text
    assert "DISAGREE" not in text


def test_cli_draws_each_applicable_figure(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    assert main(["criteria", "--out", str(tmp_path), "--json"]) == 0
    figures = json.loads(capsys.readouterr().out)["figures"]
    assert set(figures) == {"hurwitz", "mikhailov", "nyquist", "bode"}
    for path in figures.values():
        assert Path(path).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
