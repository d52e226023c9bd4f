"""The exact root locus against μ, as in document 001 Figs. 2, 3, 7, 8, 9 and 13 (unit, pure).

The locus (tracking by predictor and Newton, collocation for roots entering the box) is checked
against three independent routes: the gain-margin engine's crossings (a frequency sweep with no
μ grid), the argument-principle count, and the collocation roots at sample gains.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ncs_testbed.margins.structure.characteristic import characteristic
from ncs_testbed.margins.structure.counting import rhp_count
from ncs_testbed.margins.structure.gain_margin import gain_margin
from ncs_testbed.margins.structure.layout import LayoutError, Pid, Sensor, StructureLayout
from ncs_testbed.margins.structure.root_locus import root_locus
from ncs_testbed.margins.structure.spectral import rightmost_roots
from shear_frame_sim.model import ShearFrame, get_frame

UNDAMPED = get_frame("udwadia5-undamped")
DAMPED = get_frame("udwadia5")
VELOCITY = Pid(K1=1.0)
LAMBDA = UNDAMPED.modes.frequencies


def layout(frame: ShearFrame, actuator: int, *sensors: tuple[int, float, float]):
    return StructureLayout(frame, actuator, tuple(Sensor(*s) for s in sensors), VELOCITY)


# Document 001 §6 root-locus figures (undamped frame, μ from 0 to 100, K1 = 1).
FIGURES = {
    "fig2": ((4, (4, 1.0, 0.025)), "Ex. 6.1, T_4 = 0.025 s"),
    "fig3": ((4, (4, 1.0, 0.018)), "Ex. 6.1, T_4 = 0.018 s"),
    "fig7": ((4, (4, 1.0, 0.0), (2, 0.5, 0.0)), "Ex. 6.2, sensors 4 and 2, T = 0"),
    "fig8": ((4, (5, 1.0, 0.0)), "Ex. 6.2, sensor 5, T_5 = 0"),
    "fig9": ((4, (5, 1.0, 0.04)), "Ex. 6.2, sensor 5, T_5 = 0.04 s"),
    "fig13": ((3, (2, 1.0, 0.025), (4, -1.0, 0.0835), (5, 1.0, 0.055)), "three sensors"),
}


def figure(name: str, frame: ShearFrame = UNDAMPED) -> StructureLayout:
    actuator, *sensors = FIGURES[name][0]
    return layout(frame, actuator, *sensors)


@pytest.fixture(scope="module")
def loci():
    # μ in steps of 1 from 0 to 100 (the paper's range); each locus ~0.3-0.6 s.
    return {
        (name, frame.name): root_locus(figure(name, frame), points=101)
        for name in FIGURES
        for frame in (UNDAMPED, DAMPED)
    }


@pytest.mark.parametrize("frame", [UNDAMPED, DAMPED], ids=["undamped", "damped"])
@pytest.mark.parametrize("name", list(FIGURES))
def test_locus_agrees_with_the_gain_margin_engine_and_both_counts(loci, name, frame):
    lay = figure(name, frame)
    loc = loci[(name, frame.name)]
    # Every crossing of the locus is one the frequency sweep finds, and vice versa (η < ω_max
    # for all of them here), to 1e-9: both are Newton-refined on the same Δ, from different
    # starting points (a μ grid here, an η grid there).
    exact = sorted(gain_margin(lay, mu_max=100.0).crossings, key=lambda c: c[1])
    got = [(c.eta, c.mu) for c in loc.crossings]
    assert len(got) == len(exact)
    for (eta, mu), (eta_e, mu_e) in zip(got, exact, strict=True):
        assert eta == pytest.approx(eta_e, rel=1e-9)
        assert mu == pytest.approx(mu_e, rel=1e-9)
    # The right-half-plane count read off the locus equals the argument principle's.
    char = characteristic(lay)
    for i in range(5, 101, 19):
        assert loc.rhp_count(i) == rhp_count(char, loc.mu[i])
    # Each crossing moves the count by 2·direction.
    for c in loc.crossings:
        i = int(np.searchsorted(loc.mu, c.mu))
        assert loc.rhp_count(i) - loc.rhp_count(i - 1) == 2 * c.direction
    # The roots in the box are the collocation's, to 1e-9 rad/s, at three gains.
    for i in (10, 55, 100):
        ref = rightmost_roots(lay, loc.mu[i], count=40)
        ref = np.where(ref.imag < 0, np.conj(ref), ref)
        ref = ref[(ref.real >= -loc.sigma_min) & (ref.imag <= loc.omega_max)]
        ref = np.unique(np.round(ref, 9))
        row = loc.roots[i][np.isfinite(loc.roots[i])]
        np.testing.assert_allclose(np.sort_complex(row), np.sort_complex(ref), atol=1e-9)


def test_fig2_is_unstable_for_every_gain(loci):
    # Document 001 Fig. 2: T_4 = 0.025 s, "unstable for all μ > 0": the poles of modes 4 and 5
    # move right from μ = 0+ and never come back for μ ≤ 100 (no crossing).
    loc = loci[("fig2", UNDAMPED.name)]
    assert loc.crossings == ()
    assert all(loc.rhp_count(i) == 4 for i in range(1, 101))
    moving_right = [b for b in range(5) if loc.roots[1, b].real > 0]
    starts = loc.roots[0, moving_right].imag
    np.testing.assert_allclose(np.sort(starts), LAMBDA[3:], rtol=1e-12)


@pytest.mark.parametrize(
    ("name", "mode", "mu", "eta"),
    [
        # Document 001 Fig. 3: "the fifth pole crosses the imaginary axis at η = 87.27 rad/s",
        # μ = 37.9 (printed to half a unit of the last digit: ±0.05, ±0.005).
        ("fig3", 5, 37.9, (87.27, 0.005)),
        # Document 001 Fig. 9: "the second pole crosses ... at η = 39.24 rad/s", μ = 39.0. The
        # exact crossing is 39.1035 at π/(2T_5) = 39.270 rad/s, held to the discrepancy the
        # paper's own Result 5.11 shows (0.15 and 0.04 rad/s; see test_structure_theory).
        ("fig9", 2, 39.0, (39.24, 0.04)),
    ],
)
def test_the_pole_that_crosses_is_the_papers(loci, name, mode, mu, eta):
    loc = loci[(name, UNDAMPED.name)]
    first = loc.crossings[0]
    assert first.direction == 1
    assert loc.roots[0, first.branch] == pytest.approx(1j * LAMBDA[mode - 1], abs=1e-9)
    assert abs(first.mu - mu) <= (0.05 if name == "fig3" else 0.15)
    assert abs(first.eta - eta[0]) <= eta[1]
    assert all(loc.rhp_count(i) == 0 for i in range(1, int(first.mu)))


def test_fig7_fig8_and_fig13_small_gain_behaviour(loci):
    # Document 001 Fig. 7 (Remark 5.2): with sensors 4 and 2 the pole of mode 2 moves right.
    fig7 = loci[("fig7", UNDAMPED.name)]
    right = [b for b in range(5) if fig7.roots[1, b].real > 0]
    assert len(right) == 1
    assert fig7.roots[0, right[0]] == pytest.approx(1j * LAMBDA[1], abs=1e-9)
    # Fig. 8 (Result 5.6): non-collocated without delay, unstable at once (3 pairs right).
    assert loci[("fig8", UNDAMPED.name)].rhp_count(1) == 6
    # Fig. 13: three delayed sensors, stable for small μ, up to the first crossing at 25.0.
    fig13 = loci[("fig13", UNDAMPED.name)]
    assert fig13.crossings[0].mu == pytest.approx(25.003, abs=1e-3)
    assert all(fig13.rhp_count(i) == 0 for i in range(1, 26))


def test_one_storey_locus_breaks_into_the_real_axis():
    # Known answer: one storey (k = 100 N/m, m = 1 kg) with undelayed collocated velocity
    # feedback, s² + μ s + 100: a complex pair until μ = 20, two real roots after (break-in
    # at s = −10). The locus follows the pair, then the real roots (found by collocation).
    frame = ShearFrame((1.0,), (100.0,), (0.0,))
    lay = StructureLayout(frame, 1, (Sensor(1, 1.0, 0.0),), VELOCITY)
    loc = root_locus(lay, mu=np.linspace(0.0, 40.0, 81), sigma_min=200.0, discover_every=1)
    for mu, row in zip(loc.mu, loc.roots, strict=True):
        exact = np.roots([1.0, mu, 100.0])
        exact = np.unique(np.round(np.where(exact.imag < 0, np.conj(exact), exact), 9))
        got = row[np.isfinite(row)]
        if mu == 20.0:
            continue  # the double root: Newton converges only to about 1e-8 there
        np.testing.assert_allclose(np.sort_complex(got), np.sort_complex(exact), atol=1e-8)
    assert loc.crossings == ()


def test_both_halves_and_json(loci):
    # Fig. 3 has the five modes' poles and, from μ ≈ 49 on, a real root that the delay brings
    # in from Re s = −∞ (−4.17/s at μ = 100): it is not mirrored.
    loc = loci[("fig3", UNDAMPED.name)]
    real = np.all(np.isnan(loc.roots) | (loc.roots.imag == 0), axis=0)
    assert real.tolist() == [False] * 5 + [True]
    assert loc.roots[100, 5].real == pytest.approx(-4.1706, abs=1e-4)
    both = loc.all_roots()
    assert both.shape == (101, 11)
    np.testing.assert_array_equal(both[:, 6:], np.conj(loc.roots[:, :5]))
    d = json.loads(json.dumps(loc.as_dict(), allow_nan=False))
    assert len(d["mu"]) == 101
    assert d["crossings"][0]["direction"] == 1
    absent = np.argwhere(np.isnan(loc.roots.real))
    if absent.size:
        i, b = absent[0]
        assert d["roots_real"][i][b] is None


def test_default_grid_is_the_papers_range():
    loc = root_locus(figure("fig3"), points=3, discover_every=1)
    np.testing.assert_array_equal(loc.mu, [0.0, 50.0, 100.0])
    assert loc.omega_max == pytest.approx(1.5 * LAMBDA.max())
    assert math.isclose(loc.sigma_min, LAMBDA.max() / 4)


def test_bad_input_is_refused_with_a_reason():
    lay = figure("fig3")
    with pytest.raises(LayoutError, match="increasing"):
        root_locus(lay, mu=[0.0, 2.0, 1.0])
    with pytest.raises(LayoutError, match="mu must hold"):
        root_locus(lay, mu=[-1.0, 2.0])
    with pytest.raises(LayoutError, match="points"):
        root_locus(lay, points=1)
    with pytest.raises(LayoutError, match="sigma_min"):
        root_locus(lay, sigma_min=0.0)
    with pytest.raises(LayoutError, match="discover_every"):
        root_locus(lay, discover_every=0)
