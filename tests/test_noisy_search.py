"""The noisy onset search (ncs_testbed.experiments.noisy_search) on a synthetic σ(τ) with noise.

The synthetic loop is the reference one near its onset: σ(τ) = β·u + c·u², u = τ − τ_true, with
β = 140 1/s² (0.14 1/s per ms) and c = −2300 1/s³, and ω(τ) = 19 − 132·u rad/s: the slope,
half the second derivative and the ω slope of the rightmost characteristic root of the motor PI
loop at its delay margin (ncs_testbed.margins.spectral, finite differences over ±1 ms). Each
run's σ has Gaussian noise of 0.2 1/s (the wall-mode figure), its se drawn in 0.8–1.2 × that;
ω has noise 0.05 rad/s.

Coverage tolerance. Over 200 independent searches the number covering the truth is binomial; for
a 95 % interval it lies in [183, 196] (91.5–98 %) with probability 0.95, and the tests accept
90–99 %. A 90 % interval (about 1.6 standard errors wide instead of 1.96) would fail about half
the time, a 80 % interval always. Over 1000 searches the module measured 95.0 % (se right) and
93.1–93.5 % (se 2× too small): the searches are seeded, so the outcome does not change between
runs.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ncs_testbed.experiments.noisy_search import (
    NoisyCrossing,
    NoisySearchInputError,
    confidence_band,
    expected_runs,
    find_noisy_crossing,
)

TAU = 0.0465  # s, the root
SLOPE = 140.0  # dσ/dτ at the root, 1/s per s
CURV = -2300.0  # σ''/2, 1/s per s²
OMEGA = 19.0  # rad/s at the root
OMEGA_SLOPE = -132.0  # dω/dτ, rad/s per s
NOISE = 0.2  # 1/s, per-run scatter of σ
OMEGA_NOISE = 0.05  # rad/s
TARGET = 0.47e-3  # s: 1 % of the delay margin
SPAN = 2e-3  # s
TRIALS = 200
COVER = (0.90, 0.99)  # see the module docstring


def synthetic(rng, *, understate=1.0, noise=NOISE, slope=SLOPE, curv=CURV, log=None):
    """Batch evaluator of the synthetic loop; the se reported is the real noise / understate."""

    def evaluate(taus):
        t = np.asarray(taus, dtype=float)
        if log is not None:
            log.append(list(taus))
        u = t - TAU
        real = noise * rng.uniform(0.8, 1.2, t.size)
        sigma = slope * u + curv * u * u + rng.normal(0.0, 1.0, t.size) * real
        omega = OMEGA + OMEGA_SLOPE * u + rng.normal(0.0, OMEGA_NOISE, t.size)
        return list(zip(sigma, real / understate, omega, np.full(t.size, OMEGA_NOISE), strict=True))

    return evaluate


def searches(seed, understate):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(TRIALS):
        guess = TAU + rng.normal(0.0, 1.5e-3)  # the prediction is off by 1.5 ms rms
        evaluate = synthetic(rng, understate=understate)
        settings = {"budget_runs": 400, "target_halfwidth": TARGET, "initial_span": SPAN}
        out.append(find_noisy_crossing(evaluate, guess, batch=2, **settings))
    return out


@pytest.fixture(scope="module")
def honest():
    return searches(1, understate=1.0)


@pytest.fixture(scope="module")
def understated():
    return searches(2, understate=2.0)


def covered(results):
    return np.mean([r.ci_low <= TAU <= r.ci_high for r in results])


def omega_covered(results):
    return np.mean([r.omega_ci_low <= OMEGA <= r.omega_ci_high for r in results])


@pytest.mark.parametrize("case", ["honest", "understated"])
def test_interval_covers_the_root_at_the_stated_level(case, request):
    results = request.getfixturevalue(case)
    assert COVER[0] <= covered(results) <= COVER[1]
    assert COVER[0] <= omega_covered(results) <= COVER[1]


@pytest.mark.parametrize("case", ["honest", "understated"])
def test_width_stop_meets_the_target(case, request):
    results = request.getfixturevalue(case)
    # The budget (400) is far above what any search needs: all stop on the width.
    assert all(r.stopped_by == "width" for r in results)
    assert all(r.bounded and r.halfwidth <= TARGET for r in results)
    assert all(len(r.runs_used) >= 30 for r in results)  # the default min_runs
    assert all(r.ci_low < r.root < r.ci_high for r in results)


def test_extra_scatter_is_estimated_when_the_se_understate_the_noise(understated, honest):
    # Real variance 4·se² = se² + s² with s² = 3·se²: s ≈ √3 · 0.1 = 0.17 1/s (se drawn 0.8–1.2
    # × 0.1). The median over 200 searches of ~40 runs each is within a few % of it; ±20 %
    # allows for the window and the pilot floor. With honest se, s² is mostly zero.
    median = np.median([r.s_extra for r in understated])
    assert median == pytest.approx(math.sqrt(3) * NOISE / 2, rel=0.2)
    assert np.median([r.s_extra for r in honest]) < 0.05


def test_pilot_scatter_is_a_floor(understated):
    assert all(math.isfinite(r.s_extra_pilot) for r in understated)
    assert all(r.s_extra >= r.s_extra_pilot for r in understated)
    # ... and it binds in some searches, else it would be no guard at all.
    assert any(r.s_extra == r.s_extra_pilot > 0 for r in understated)


def test_runs_needed_agree_with_the_variance_formula(honest):
    predicted = expected_runs(NOISE, SLOPE, TARGET)
    # n = (t·s/(β·h))² + t²: (2.02·0.2/(140·0.47e-3))² + 2.02² = 37.8 + 4.1 → 42.
    assert predicted == 42
    # The search also pays for its exploration and for the scatter of the estimated width;
    # measured median 42. A search that wasted runs (or stopped early) by 25 % would fail.
    assert 0.8 * predicted <= np.median([r.runs_total for r in honest]) <= 1.25 * predicted


def test_expected_runs_is_the_smallest_n_meeting_the_formula():
    from scipy import stats

    def halfwidth(n, noise, slope, kappa):
        t = stats.t.ppf(0.975, n - 2)
        return t * (noise / slope) / math.sqrt(n - (t / kappa) ** 2)

    for noise, slope, h, kappa in [(0.2, 140, 0.47e-3, 1.0), (0.4, 100, 1e-3, 1.5)]:
        n = expected_runs(noise, slope, h, spread_factor=kappa)
        assert halfwidth(n, noise, slope, kappa) <= h < halfwidth(n - 1, noise, slope, kappa)


def test_budget_stop_uses_exactly_the_budget():
    log = []
    r = find_noisy_crossing(
        synthetic(np.random.default_rng(3), log=log), TAU + 1e-3,
        budget_runs=11, target_halfwidth=TARGET, batch=2, initial_span=SPAN,
    )  # fmt: skip
    # 11 runs cannot reach 0.47 ms (42 are needed): the last batch is cut to the budget.
    assert r.stopped_by == "budget"
    assert r.runs_total == 11 == len(r.evaluations) == sum(len(b) for b in log)
    assert [len(b) for b in log] == [2] * 5 + [1]
    assert r.halfwidth > TARGET


def test_unbounded_interval_is_reported_as_unbounded():
    # A flat σ: the slope is zero, so no delay is excluded and the root is not located.
    def flat(taus):
        return [(-1.0, NOISE, OMEGA, OMEGA_NOISE) for _ in taus]

    r = find_noisy_crossing(flat, TAU, budget_runs=8, target_halfwidth=TARGET, initial_span=SPAN)
    assert not r.bounded
    assert (r.ci_low, r.ci_high, r.halfwidth) == (-math.inf, math.inf, math.inf)
    assert r.slope == 0.0
    # With a zero slope there is no root at all, so neither is there an ω at it.
    assert math.isnan(r.root)
    assert math.isnan(r.omega)
    assert r.stopped_by == "budget"
    d = r.to_dict()
    assert (d["ci_low"], d["ci_high"], d["halfwidth"]) == (None, None, None)
    json.dumps(d, allow_nan=False)


def test_insignificant_slope_gives_an_unbounded_interval():
    # Slope 10 1/s² against noise 0.2 1/s: over ±8 ms and 8 runs the slope's t statistic is
    # about 0.5, far below t(0.975, 6) = 2.45; Fieller's set is then the whole line (or two
    # rays), never a finite interval, and the band then contains zero everywhere or outside.
    r = find_noisy_crossing(
        synthetic(np.random.default_rng(4), slope=10.0, curv=0.0), TAU,
        budget_runs=8, target_halfwidth=TARGET, initial_span=SPAN,
    )  # fmt: skip
    t_stat = abs(r.slope) / r.slope_se
    assert t_stat < r.quantile
    assert not r.bounded
    assert math.isinf(r.halfwidth)
    assert (r.ci_low, r.ci_high) == (-math.inf, math.inf)
    assert math.isfinite(r.root)  # a point estimate exists, but no interval around it
    assert (r.omega_ci_low, r.omega_ci_high) == (-math.inf, math.inf)
    assert r.stopped_by == "budget"
    low, high = confidence_band(r, np.linspace(TAU - 0.05, TAU + 0.05, 11))
    assert np.all((low <= 0.0) | (high >= 0.0))  # never excludes zero on one side only


def test_band_crosses_zero_at_the_interval_ends(honest):
    r = honest[0]
    low, high = confidence_band(r, [r.ci_low, r.root, r.ci_high])
    # σ rises with τ: the upper band is zero at the lower end, the lower band at the upper end
    # (the Fieller interval is where the band contains zero). 1e-9 1/s is rounding for values
    # of order 0.1 1/s.
    assert r.slope > 0
    assert high[0] == pytest.approx(0.0, abs=1e-9)
    assert low[2] == pytest.approx(0.0, abs=1e-9)
    assert low[1] < 0.0 < high[1]
    # The band is centred on the line and its half-width is t·sd of the line.
    taus = np.linspace(r.ci_low - 2e-3, r.ci_high + 2e-3, 7)
    low, high = confidence_band(r, taus)
    line = r.intercept + r.slope * (taus - r.line_center)
    np.testing.assert_allclose((low + high) / 2, line, rtol=0, atol=1e-12)
    (vaa, vab), (_, vbb) = r.covariance
    u = taus - r.line_center
    np.testing.assert_allclose(
        (high - low) / 2, r.quantile * np.sqrt(vaa + 2 * u * vab + u * u * vbb), rtol=1e-12
    )


def test_line_is_the_random_effects_fit_of_the_runs_used():
    # min_runs above the budget: no pilot, so s² is the Paule–Mandel estimate itself.
    r = find_noisy_crossing(
        synthetic(np.random.default_rng(5), understate=2.0), TAU - 1e-3,
        budget_runs=30, target_halfwidth=1e-6, initial_span=SPAN, min_runs=40,
    )  # fmt: skip
    assert math.isnan(r.s_extra_pilot)
    ev = np.array(r.evaluations)[list(r.runs_used)]
    tau, sigma, se = ev[:, 0], ev[:, 1], ev[:, 2]
    w = 1.0 / (se**2 + r.s_extra**2)
    design = np.column_stack([np.ones_like(tau), tau - r.line_center])
    cov = np.linalg.inv(design.T @ (design * w[:, None]))
    coef = cov @ (design.T @ (w * sigma))
    # Weighted least squares with weights 1/(se² + s²), to rounding.
    np.testing.assert_allclose(coef, [r.intercept, r.slope], rtol=1e-9)
    np.testing.assert_allclose(cov, np.array(r.covariance), rtol=1e-9)
    # Paule–Mandel: s² > 0 makes the weighted χ² equal its degrees of freedom (the root finder
    # stops at 1e-9 relative).
    chi2 = float(w @ (sigma - design @ coef) ** 2)
    assert r.s_extra > 0
    assert chi2 == pytest.approx(r.dof, rel=1e-6)
    assert r.dof == len(r.runs_used) - 2
    assert r.root == pytest.approx(r.line_center - r.intercept / r.slope, rel=1e-12)


def test_far_runs_are_left_out_of_the_fit():
    # σ saturates 3 ms beyond the root (|σ| ≤ 0.42 1/s), and the guess is 10 ms too high: the
    # first runs sit on the plateau. A line through every run would be badly biased; the
    # window keeps only runs near the root.
    def saturating(rng):
        def evaluate(taus):
            u = np.asarray(taus) - TAU
            sigma = SLOPE * np.clip(u, -3e-3, 3e-3) + rng.normal(0.0, 0.02, u.size)
            return [(s, 0.02, OMEGA, OMEGA_NOISE) for s in sigma]

        return evaluate

    r = find_noisy_crossing(
        saturating(np.random.default_rng(6)), TAU + 10e-3,
        budget_runs=60, target_halfwidth=0.05e-3, initial_span=SPAN,
    )  # fmt: skip
    tau = np.array([e[0] for e in r.evaluations])
    used = set(r.runs_used)
    assert used == {i for i in range(len(tau)) if abs(tau[i] - r.root) <= r.window}
    assert any(abs(t - TAU) > 3e-3 for t in tau)  # the search did visit the plateau
    assert all(abs(tau[i] - TAU) < 3e-3 for i in used)
    assert r.stopped_by == "width"
    assert r.ci_low <= TAU <= r.ci_high
    # A line through every run misses by several half-widths (0.05 ms).
    everything = np.polyfit(tau, [e[1] for e in r.evaluations], 1)
    assert abs(-everything[1] / everything[0] - TAU) > 3 * r.halfwidth


def test_rejected_runs_are_kept_but_not_fitted():
    rng = np.random.default_rng(7)
    inner = synthetic(rng)
    calls = []

    def evaluate(taus):
        calls.append(len(calls))
        rows = inner(taus)
        if len(calls) == 2:  # the second batch's fits were rejected
            rows = [(math.nan, math.nan, math.nan, math.nan) for _ in rows]
        return rows

    r = find_noisy_crossing(evaluate, TAU, budget_runs=30, target_halfwidth=1e-6, initial_span=SPAN)
    assert r.runs_total == 30
    assert not {2, 3} & set(r.runs_used)
    assert math.isnan(r.evaluations[2][1])
    assert r.bounded
    assert math.isfinite(r.omega)


def test_result_is_json_ready(honest):
    d = honest[0].to_dict()
    text = json.dumps(d, allow_nan=False)
    back = json.loads(text)
    assert back["root"] == pytest.approx(honest[0].root)
    assert len(back["evaluations"]) == honest[0].runs_total
    assert back["stopped_by"] == "width"
    assert isinstance(honest[0], NoisyCrossing)


def _ok(taus):
    return [(SLOPE * (t - TAU), NOISE, OMEGA, OMEGA_NOISE) for t in taus]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"guess": math.nan}, "guess"),
        ({"guess": -0.01}, "guess"),
        ({"budget_runs": 3}, "budget_runs"),
        ({"budget_runs": 10.0}, "budget_runs"),
        ({"target_halfwidth": 0.0}, "target_halfwidth"),
        ({"target_halfwidth": math.inf}, "target_halfwidth"),
        ({"batch": 0}, "batch"),
        ({"initial_span": 0.0}, "initial_span"),
        ({"confidence": 1.0}, "confidence"),
        ({"min_runs": 3}, "min_runs"),
        ({"spread_factor": 0.0}, "spread_factor"),
        ({"window_factor": 0.5}, "window_factor"),
        ({"bounds": (0.05, 0.06)}, "outside bounds"),
        ({"min_window": -1e-3}, "min_window"),
        ({"bounds": (0.06, 0.05)}, "low < high"),
    ],
)
def test_bad_arguments_are_rejected_with_a_reason(kwargs, match):
    args = {"guess": TAU, "budget_runs": 20, "target_halfwidth": TARGET, "initial_span": SPAN}
    args.update(kwargs)
    guess = args.pop("guess")
    with pytest.raises(NoisySearchInputError, match=match) as info:
        find_noisy_crossing(_ok, guess, **args)
    assert isinstance(info.value, ValueError)
    assert match in info.value.reason


@pytest.mark.parametrize(
    ("evaluate", "match"),
    [
        (lambda taus: _ok(taus)[:1], "results for 2 delays"),
        (lambda taus: [(0.1, 0.2) for _ in taus], r"\(σ, σ_se, ω, ω_se\)"),
        (lambda taus: [None for _ in taus], r"\(σ, σ_se, ω, ω_se\)"),
    ],
)
def test_malformed_evaluations_are_rejected(evaluate, match):
    with pytest.raises(NoisySearchInputError, match=match):
        find_noisy_crossing(
            evaluate, TAU, budget_runs=20, target_halfwidth=TARGET, initial_span=SPAN
        )


# ---------------------------------------------------------------- the delay the run really had

LATENCY = 1.0e-3  # s, mean extra delay a run gets on top of the one asked for
LATENCY_SPREAD = 0.2e-3  # s, its spread from run to run (the wall-mode figure)


def achieved_runs(rng, *, noise=0.02):
    """A caller that sets its delay for the latency measured so far, and runs that get more.

    The search asks for the delay τ a run should have; the caller configures τ − L̂, L̂ the
    mean extra latency of its runs so far (none before the first), and each run gets its own
    latency on top and reports the delay it had. σ follows that delay, with a small scatter
    of its own (0.02 1/s, about what wall-mode runs show once their latency is accounted for).
    """
    latencies: list[float] = []

    def evaluate(taus):
        configured = np.asarray(taus, dtype=float) - (np.mean(latencies) if latencies else 0.0)
        extra = rng.normal(LATENCY, LATENCY_SPREAD, len(taus))
        latencies.extend(extra)
        t = configured + extra
        u = t - TAU
        real = noise * rng.uniform(0.8, 1.2, t.size)
        sigma = SLOPE * u + CURV * u * u + rng.normal(0.0, 1.0, t.size) * real
        omega = OMEGA + OMEGA_SLOPE * u + rng.normal(0.0, OMEGA_NOISE, t.size)
        return list(zip(t, sigma, real, omega, np.full(t.size, OMEGA_NOISE), strict=True))

    return evaluate


@pytest.fixture(scope="module")
def achieved():
    rng = np.random.default_rng(3)
    out = []
    for _ in range(TRIALS):
        guess = TAU + rng.normal(0.0, 1.5e-3)
        settings = {"budget_runs": 400, "target_halfwidth": 0.1e-3, "initial_span": SPAN}
        out.append(find_noisy_crossing(achieved_runs(rng), guess, achieved=True, **settings))
    return out


def test_the_root_is_in_the_delay_the_runs_had(achieved):
    # Regressed on the delay asked for, the root would sit LATENCY (1 ms, 10 half-widths)
    # below TAU, and the run-to-run latency spread (0.2 ms · 140 = 0.028 1/s) would add to
    # the scatter; on the delay each run had, neither.
    assert COVER[0] <= covered(achieved) <= COVER[1]
    assert all(r.stopped_by == "width" and r.halfwidth <= 0.1e-3 for r in achieved)
    # The latency spread is in the abscissae, not in the scatter: s_extra stays far below
    # the 0.028 1/s it would add to σ.
    assert np.median([r.s_extra for r in achieved]) < 0.01


def test_min_window_keeps_the_runs_the_latency_spread_out():
    rng = np.random.default_rng(4)
    kwargs = {"budget_runs": 60, "target_halfwidth": 0.1e-3, "initial_span": SPAN}
    narrow = find_noisy_crossing(achieved_runs(rng), TAU, achieved=True, **kwargs)
    wide = find_noisy_crossing(achieved_runs(rng), TAU, achieved=True, min_window=1e-3, **kwargs)
    # Design spread d ≈ 0.02/140 s, clamped at 0.05·SPAN = 0.1 ms: a window of 3d = 0.3 ms,
    # narrower than the runs' latency spread (0.2 ms each way); the floor holds it at 1 ms.
    assert narrow.window < 1e-3 <= wide.window
    assert wide.runs_total < narrow.runs_total


def test_an_unmeasured_delay_is_kept_but_not_fitted():
    def evaluate(taus):
        rows = achieved_runs(np.random.default_rng(0))(taus)
        return [(math.nan, *row[1:]) if i == 0 else row for i, row in enumerate(rows)]

    result = find_noisy_crossing(
        evaluate, TAU, budget_runs=12, target_halfwidth=1e-9, initial_span=SPAN, achieved=True
    )
    assert result.runs_total == 12
    assert math.isnan(result.evaluations[0][1])
    assert 0 not in result.runs_used


def test_achieved_rows_must_carry_the_delay():
    with pytest.raises(NoisySearchInputError, match=r"\(τ_run, σ, σ_se, ω, ω_se\)"):
        find_noisy_crossing(
            _ok, TAU, budget_runs=20, target_halfwidth=TARGET, initial_span=SPAN, achieved=True
        )
