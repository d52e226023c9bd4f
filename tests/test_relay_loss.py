"""Tests of the relay's loss models (delay_relay.loss).

Statistical tolerances are 99.9 % intervals with seeded generators, so the tests are
deterministic and a correct model fails for at most one seed in a thousand:

- Bernoulli: the exact binomial 99.9 % interval of the drop count (scipy.stats.binom).
- Gilbert–Elliott loss rate: the losses are correlated, so the binomial variance is wrong. The
  interval uses the exact asymptotic variance of the mean of the loss indicators of the chain,
  σ² = r(1 − r) + 2·V·λ/(1 − λ) with λ = 1 − a − b and V = π_G·π_B·(h_B − h_G)² (the lag-k
  autocovariance is V·λᵏ), itself checked against a brute-force sum over matrix powers.
  The chain starts in the good state, not in stationarity; the resulting bias of the mean is
  below π_B/((a + b)·N) ≈ 1e-4 of a standard error here and is ignored.
- Mean burst length: batch means (40 batches of consecutive bursts, Student t with 39 degrees
  of freedom), which allows for the weak dependence between successive bursts through the
  state in which the previous one ended.

The closed forms of loss.py are checked against an independent brute-force computation on the
four-state chain (state, lost) and, for the burst length, against the explicit series
Σ k·P(burst length = k).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from delay_relay import (
    LOSS_KINDS,
    BernoulliLoss,
    ChannelConfigError,
    GilbertElliottLoss,
    LossModel,
    NoLoss,
    make_loss_model,
)

Z999 = 3.2905


def run(model: LossModel, n: int, seed: int = 5) -> np.ndarray:
    rng = np.random.default_rng(seed)
    model.reset()
    return np.array([model.drop(rng) for _ in range(n)], dtype=bool)


def burst_lengths(lost: np.ndarray) -> np.ndarray:
    """Lengths of the maximal runs of True."""
    padded = np.concatenate(([False], lost, [False])).astype(np.int8)
    edges = np.diff(padded)
    return np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)


# ---------------------------------------------------------------- brute force


def augmented_chain(model: GilbertElliottLoss) -> tuple[np.ndarray, np.ndarray]:
    """Transition matrix and stationary distribution of the chain on (state, lost).

    States 0..3 are (G, kept), (G, lost), (B, kept), (B, lost). Per message: transition of the
    Gilbert–Elliott state, then loss with the new state's probability.
    """
    a, b = model.p_good_to_bad, model.p_bad_to_good
    p = np.array([[1 - a, a], [b, 1 - b]])
    h = np.array([model.loss_in_good, model.loss_in_bad])
    t = np.zeros((4, 4))
    for s in range(2):
        for lost_before in range(2):
            for u in range(2):
                t[2 * s + lost_before, 2 * u + 1] = p[s, u] * h[u]
                t[2 * s + lost_before, 2 * u] = p[s, u] * (1 - h[u])
    # Stationary distribution: solve πT = π, Σπ = 1 by least squares on the stacked system.
    lhs = np.vstack([t.T - np.eye(4), np.ones(4)])
    rhs = np.concatenate([np.zeros(4), [1.0]])
    pi = np.linalg.lstsq(lhs, rhs, rcond=None)[0]
    return t, pi


def brute_force(model: GilbertElliottLoss) -> dict[str, float]:
    t, pi = augmented_chain(model)
    lost = np.array([0.0, 1.0, 0.0, 1.0])
    rate = float(pi @ lost)
    # Burst starts: a kept message followed by a lost one.
    starts = sum(pi[i] * t[i, j] for i in (0, 2) for j in (1, 3))
    # Series: distribution of the first message of a burst, then keep multiplying by the
    # lost-to-lost block of T; P(length >= k) is the remaining mass.
    start = np.array([sum(pi[i] * t[i, j] for i in (0, 2)) for j in (1, 3)]) / starts
    m = t[np.ix_([1, 3], [1, 3])]
    survive, series = start, 0.0
    for _ in range(20_000):
        series += survive.sum()
        survive = survive @ m
    # Asymptotic variance of the mean loss indicator: Var + 2 Σ_k Cov(L_0, L_k).
    centred = lost - rate
    var = float(pi @ centred**2)
    vec = pi * centred
    for _ in range(5_000):
        vec = vec @ t
        var += 2.0 * float(vec @ centred)
    return {
        "rate": rate,
        "bad": float(pi[2] + pi[3]),
        "burst_by_rates": rate / starts,
        "burst_by_series": series,
        "asymptotic_var": var,
    }


def asymptotic_var(model: GilbertElliottLoss) -> float:
    """Closed form of the asymptotic variance (see the module docstring)."""
    r = model.stationary_loss_rate()
    pi_b = model.stationary_bad_fraction()
    lam = 1.0 - model.p_good_to_bad - model.p_bad_to_good
    v = (1 - pi_b) * pi_b * (model.loss_in_bad - model.loss_in_good) ** 2
    return r * (1 - r) + 2 * v * lam / (1 - lam)


GE_CASES = [
    GilbertElliottLoss(0.05, 0.3),  # Gilbert: h_G = 0, h_B = 1
    GilbertElliottLoss(0.02, 0.25, loss_in_good=0.01, loss_in_bad=0.7),
    GilbertElliottLoss(0.1, 0.1, loss_in_good=0.2, loss_in_bad=0.9),
    GilbertElliottLoss(0.7, 0.6, loss_in_good=0.05, loss_in_bad=0.5),  # λ < 0: alternating
    GilbertElliottLoss(0.3, 1.0, loss_in_good=0.0, loss_in_bad=1.0),
]


@pytest.mark.parametrize("model", GE_CASES, ids=repr)
def test_ge_formulas_match_brute_force(model):
    ref = brute_force(model)
    assert model.stationary_loss_rate() == pytest.approx(ref["rate"], rel=1e-10)
    assert model.stationary_bad_fraction() == pytest.approx(ref["bad"], rel=1e-10)
    assert model.mean_burst_length() == pytest.approx(ref["burst_by_rates"], rel=1e-10)
    assert model.mean_burst_length() == pytest.approx(ref["burst_by_series"], rel=1e-9)
    assert asymptotic_var(model) == pytest.approx(ref["asymptotic_var"], rel=1e-9)


def test_gilbert_burst_is_one_over_p_bad_to_good():
    assert GilbertElliottLoss(0.05, 0.3).mean_burst_length() == pytest.approx(1 / 0.3)
    assert GilbertElliottLoss(0.5, 0.125).mean_burst_length() == pytest.approx(8.0)


def test_ge_edge_cases():
    assert GilbertElliottLoss(0.1, 0.2, loss_in_bad=0.0).mean_burst_length() == 0.0
    absorbing = GilbertElliottLoss(0.1, 0.0)  # bad is absorbing and loses everything
    assert absorbing.stationary_loss_rate() == 1.0
    assert absorbing.mean_burst_length() == math.inf
    leaky = GilbertElliottLoss(0.1, 0.0, loss_in_bad=0.5)
    assert leaky.mean_burst_length() == pytest.approx(2.0)  # Bernoulli(0.5) in the end


# ---------------------------------------------------------------- simulation


def test_bernoulli_drop_fraction_in_binomial_interval():
    n, p = 50_000, 0.3
    lost = run(BernoulliLoss(p), n)
    low, high = stats.binom.interval(0.999, n, p)
    assert low <= lost.sum() <= high
    # Power: the interval of p = 0.31 does not contain the count (the test could fail).
    low_alt, high_alt = stats.binom.interval(0.999, n, 0.31)
    assert not low_alt <= lost.sum() <= high_alt
    # Burst lengths of Bernoulli losses are geometric with mean 1/(1 − p).
    assert BernoulliLoss(p).mean_burst_length() == pytest.approx(1 / 0.7)


def test_bernoulli_extremes_and_no_loss():
    assert not run(BernoulliLoss(0.0), 1000).any()
    assert run(BernoulliLoss(1.0), 1000).all()
    assert not run(NoLoss(), 1000).any()
    assert BernoulliLoss(1.0).mean_burst_length() == math.inf
    assert NoLoss().stationary_loss_rate() == 0.0
    assert NoLoss().mean_burst_length() == 0.0


@pytest.mark.parametrize("model", GE_CASES[:3], ids=repr)
def test_ge_loss_rate_and_burst_length_over_long_run(model):
    n = 120_000
    lost = run(model, n)
    r = model.stationary_loss_rate()
    assert abs(lost.mean() - r) <= Z999 * math.sqrt(asymptotic_var(model) / n)

    bursts = burst_lengths(lost)
    batches = np.array_split(bursts, 40)
    means = np.array([b.mean() for b in batches])
    se = means.std(ddof=1) / math.sqrt(len(means))
    t999 = stats.t.ppf(0.9995, len(means) - 1)
    assert abs(bursts.mean() - model.mean_burst_length()) <= t999 * se


def test_ge_general_burst_formula_has_power():
    # The general formula differs from the naive Gilbert 1/p_bad_to_good (4.0 here) and the
    # simulation tells them apart, so the burst test above could fail.
    model = GE_CASES[1]
    naive = 1.0 / model.p_bad_to_good
    bursts = burst_lengths(run(model, 120_000))
    means = np.array([b.mean() for b in np.array_split(bursts, 40)])
    se = means.std(ddof=1) / math.sqrt(len(means))
    assert abs(bursts.mean() - naive) > stats.t.ppf(0.9995, 39) * se


def test_ge_transition_happens_before_the_drop():
    # Certain transition into a state that always loses: the very first message is lost.
    assert run(GilbertElliottLoss(1.0, 0.0), 3).tolist() == [True, True, True]
    # Alternating chain: bad, good, bad, ... from the first message on.
    assert run(GilbertElliottLoss(1.0, 1.0), 6).tolist() == [True, False] * 3


def test_ge_reset_returns_to_good():
    model = GilbertElliottLoss(1.0, 0.0)
    model.drop(np.random.default_rng(0))
    assert model.in_bad_state
    model.reset()
    assert not model.in_bad_state


def test_ge_degenerate_chain_stays_good():
    # a = b = 0: documented as Bernoulli(loss_in_good), the chain never leaves the good state.
    model = GilbertElliottLoss(0.0, 0.0, loss_in_good=0.2)
    assert model.stationary_bad_fraction() == 0.0
    assert model.stationary_loss_rate() == 0.2
    assert model.mean_burst_length() == pytest.approx(1 / 0.8)
    n = 20_000
    lost = run(model, n)
    assert not model.in_bad_state
    low, high = stats.binom.interval(0.999, n, 0.2)
    assert low <= lost.sum() <= high


@pytest.mark.parametrize(
    "model",
    [BernoulliLoss(0.3), GilbertElliottLoss(0.05, 0.3, loss_in_good=0.01)],
    ids=repr,
)
def test_loss_determinism(model):
    a, b, c = run(model, 500, seed=1), run(model, 500, seed=1), run(model, 500, seed=2)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


# ---------------------------------------------------------------- validation and factory


@pytest.mark.parametrize(
    ("factory", "name", "value"),
    [
        (lambda v: BernoulliLoss(v), "p", 1.5),
        (lambda v: BernoulliLoss(v), "p", -0.1),
        (lambda v: BernoulliLoss(v), "p", math.nan),
        (lambda v: BernoulliLoss(v), "p", True),
        (lambda v: BernoulliLoss(v), "p", "0.1"),
        (lambda v: GilbertElliottLoss(v, 0.1), "p_good_to_bad", 2.0),
        (lambda v: GilbertElliottLoss(0.1, v), "p_bad_to_good", -1e-9),
        (lambda v: GilbertElliottLoss(0.1, 0.1, loss_in_good=v), "loss_in_good", math.inf),
        (lambda v: GilbertElliottLoss(0.1, 0.1, loss_in_bad=v), "loss_in_bad", 1.01),
    ],
)
def test_invalid_probability_names_parameter(factory, name, value):
    with pytest.raises(ChannelConfigError) as info:
        factory(value)
    assert f"{name}=" in str(info.value)


@pytest.mark.parametrize(
    ("kind", "params", "expected"),
    [
        ("none", {}, NoLoss()),
        ("bernoulli", {"p": 0.3}, BernoulliLoss(0.3)),
        (
            "gilbert_elliott",
            {"p_good_to_bad": 0.1, "p_bad_to_good": 0.4},
            GilbertElliottLoss(0.1, 0.4),
        ),
        (
            "gilbert_elliott",
            {"p_good_to_bad": 0.1, "p_bad_to_good": 0.4, "loss_in_good": 0.1, "loss_in_bad": 0.5},
            GilbertElliottLoss(0.1, 0.4, 0.1, 0.5),
        ),
    ],
)
def test_make_loss_model_and_round_trip(kind, params, expected):
    assert kind in LOSS_KINDS
    model = make_loss_model(kind, **params)
    assert model == expected
    assert isinstance(model, LossModel)
    assert make_loss_model(**model.describe()) == model


def test_make_loss_model_errors_list_valid_choices():
    with pytest.raises(ChannelConfigError) as info:
        make_loss_model("burst", p=0.1)
    for kind in LOSS_KINDS:
        assert kind in str(info.value)
    with pytest.raises(ChannelConfigError, match=r"missing p; valid parameters: p"):
        make_loss_model("bernoulli")
    with pytest.raises(ChannelConfigError, match=r"unexpected p; valid parameters: none"):
        make_loss_model("none", p=0.1)
    with pytest.raises(ChannelConfigError, match="missing p_bad_to_good"):
        make_loss_model("gilbert_elliott", p_good_to_bad=0.1)
