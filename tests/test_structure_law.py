"""The structure law of structure_controller.law against hand-computed sequences and PILaw.

Document 001 (Udwadia & Kumar 1994) eq. 7 with the PID controller of eq. 24, sampled per the
timing contract (item 3): on a sample of channel k its PI form (pi_controller.law, Kp → K0,
Ki → K2) runs one step on e = x_{s_k} with channel k's own interval h, c_k = a_k·(PI_k + K1·ẋ),
u = −μ·Σ c_k over the latest contributions, stamped with the oldest latest stamp.

Tolerance of the hand-computed cases: the expected values are exact decimals of magnitude
<= 10; the law's h carries one rounding (ns → s, relative 1.1e-16) and each output a handful
of further roundings, so the error is below 1e-14; 1e-12 is asserted. The cross-checks against
independent PILaw instances are bit for bit (the same operations on the same numbers).
"""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pi_controller.law import ControllerConfigError, PILaw
from pi_controller.law import InvalidSampleError as PIInvalidSampleError
from structure_controller import (
    DEFAULT_INTEGRATOR,
    INTEGRATORS,
    Channel,
    Command,
    InvalidSampleError,
    StampOrderError,
    StructureConfigError,
    StructureLaw,
    check_settings,
)

TOL = 1e-12  # see the module docstring
MS = 1_000_000  # ns

# One channel, μ = a = 1, K0 = 2 N/m, K1 = 0.25 N·s/m, K2 = 4 N/(m·s); stamps 0, 0.5, 1, 2 s
# (h = 0.5, 0.5, 1 s), x = 1, 2, −1, 0.5 m, ẋ = 4, 0, −4, 8 m/s (K1·ẋ = 1, 0, −1, 2 N).
STAMPS = [0, 500 * MS, 1000 * MS, 2000 * MS]
XS = [1.0, 2.0, -1.0, 0.5]
VS = [4.0, 0.0, -4.0, 8.0]
# By hand, I_i from the module docstring's equations, PI = 2·x + I, u = −(PI + 0.25·ẋ):
#   forward  I = 0, 4·0.5·1 = 2, 2 + 4·0.5·2 = 6, 6 + 4·1·(−1) = 2;   PI = 2, 6, 4, 3
#   backward I = 0, 4·0.5·2 = 4, 4 + 4·0.5·(−1) = 2, 2 + 4·1·0.5 = 4; PI = 2, 8, 0, 5
#   tustin   I = 0, 4·0.5·1.5 = 3, 3 + 4·0.5·0.5 = 4, 4 + 4·1·(−0.25) = 3; PI = 2, 7, 2, 4
HAND = {
    "forward": ([0.0, 2.0, 6.0, 2.0], [-3.0, -6.0, -3.0, -5.0]),
    "backward": ([0.0, 4.0, 2.0, 4.0], [-3.0, -8.0, 1.0, -7.0]),
    "tustin": ([0.0, 3.0, 4.0, 3.0], [-3.0, -7.0, -1.0, -6.0]),
}


def one_channel(integrator: str, **kwargs) -> StructureLaw:
    settings_ = {"mu": 1.0, "k0": 2.0, "k1": 0.25, "k2": 4.0, **kwargs}
    return StructureLaw([Channel(4, 1.0)], integrator=integrator, **settings_)


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_one_channel_hand_computed_for_every_form(integrator):
    law = one_channel(integrator)
    integrals, forces = HAND[integrator]
    for t, x, v, i_exp, u_exp in zip(STAMPS, XS, VS, integrals, forces, strict=True):
        command = law.on_sample(1, t, x, v)
        assert isinstance(command, Command)
        assert command.force == pytest.approx(u_exp, abs=TOL)
        assert command.stamp_ns == t
        assert law.integral(1) == pytest.approx(i_exp, abs=TOL)
        assert law.contribution(1) == pytest.approx(-u_exp, abs=TOL)
        assert not law.saturated


def test_the_default_form_is_pi_controllers():
    assert DEFAULT_INTEGRATOR == "backward"
    assert one_channel(DEFAULT_INTEGRATOR).integrator == "backward"


def test_two_channels_with_unequal_timing_hand_computed():
    # μ = 2, a = (1, −0.5), K0 = 1 N/m, K1 = 2 N·s/m, K2 = 10 N/(m·s), backward. Channel 1
    # every 10 ms from 0, channel 2 at 5, 20 and 35 ms (intervals 15 ms): each integrates over
    # its own interval, and the other channel's latest contribution is held.
    law = StructureLaw(
        [Channel(4, 1.0), Channel(2, -0.5)], mu=2.0, k0=1.0, k1=2.0, k2=10.0, integrator="backward"
    )
    events = [
        # (channel, t ms, x, ẋ, I_k, c_k, u, stamp ms), by hand:
        # c1 = 0.1 + 2·0.5 = 1.1; channel 2 unheard contributes 0: u = −2·1.1
        (1, 0, 0.1, 0.5, 0.0, 1.1, -2.2, 0),
        # c2 = −0.5·(0.2 + 2·(−0.25)) = 0.15; u = −2·(1.1 + 0.15); stamp min(0, 5)
        (2, 5, 0.2, -0.25, 0.0, 0.15, -2.5, 0),
        # h1 = 10 ms: I1 = 10·0.01·0.3 = 0.03, c1 = 0.33; u = −2·(0.33 + 0.15); min(10, 5)
        (1, 10, 0.3, 0.0, 0.03, 0.33, -0.96, 5),
        # I1 = 0.03 + 10·0.01·(−0.1) = 0.02, c1 = −0.1 + 0.02 + 0.2 = 0.12; u = −2·0.27
        (1, 20, -0.1, 0.1, 0.02, 0.12, -0.54, 5),
        # h2 = 15 ms (its own interval): I2 = 10·0.015·0.4 = 0.06, c2 = −0.5·0.46 = −0.23;
        # u = −2·(0.12 − 0.23); stamp min(20, 20)
        (2, 20, 0.4, 0.0, 0.06, -0.23, 0.22, 20),
        # I2 = 0.06 + 10·0.015·0 = 0.06, c2 = −0.5·(0.06 + 2) = −1.03; u = −2·(0.12 − 1.03)
        (2, 35, 0.0, 1.0, 0.06, -1.03, 1.82, 20),
    ]
    for k, t, x, v, i_exp, c_exp, u_exp, stamp in events:
        command = law.on_sample(k, t * MS, x, v)
        assert command.force == pytest.approx(u_exp, abs=TOL), (k, t)
        assert command.stamp_ns == stamp * MS, (k, t)
        assert law.integral(k) == pytest.approx(i_exp, abs=TOL)
        assert law.contribution(k) == pytest.approx(c_exp, abs=TOL)
        assert law.last_stamp_ns(k) == t * MS
    assert law.integral(1) == pytest.approx(0.02, abs=TOL)


def test_the_stamp_is_the_oldest_latest_stamp_of_the_channels_heard():
    law = StructureLaw([Channel(1, 1.0), Channel(2, 1.0), Channel(3, 1.0)], mu=1.0, k0=1.0)
    assert law.last_stamp_ns(3) is None
    assert law.on_sample(2, 40 * MS, 0.0, 0.0).stamp_ns == 40 * MS  # 1 and 3 unheard
    assert law.on_sample(1, 30 * MS, 0.0, 0.0).stamp_ns == 30 * MS  # an older channel
    assert law.on_sample(1, 50 * MS, 0.0, 0.0).stamp_ns == 40 * MS  # now 2 is the oldest
    assert law.on_sample(3, 45 * MS, 0.0, 0.0).stamp_ns == 40 * MS
    assert law.on_sample(2, 60 * MS, 0.0, 0.0).stamp_ns == 45 * MS
    assert law.contribution(3) == 0.0


def test_an_unheard_channel_contributes_nothing():
    law = StructureLaw([Channel(1, 1.0), Channel(2, 1.0)], mu=3.0, k0=2.0)
    assert law.contribution(2) == 0.0
    assert law.on_sample(1, 0, 0.5, 0.0).force == -3.0  # −3·(2·0.5), exact


def test_unlimited_output_is_the_sum_of_independent_pi_laws_bit_for_bit():
    # The second code path: one PILaw per channel fed directly, summed in channel order.
    channels = [Channel(5, 0.7), Channel(3, -1.3), Channel(4, 2.1)]
    mu, k0, k1, k2 = 1.7, 3.1, 0.9, 11.0
    law = StructureLaw(channels, mu=mu, k0=k0, k1=k1, k2=k2, integrator="tustin")
    ref = [PILaw(k0, k2, integrator="tustin") for _ in channels]
    latest = [0.0] * 3
    last = [None] * 3
    sequence = [(0, 0), (1, 3), (0, 10), (2, 11), (1, 17), (0, 20), (2, 26), (2, 41), (1, 42)]
    for n, (j, t_ms) in enumerate(sequence):
        x, v = math.sin(n + j), math.cos(3 * n - j)
        t = t_ms * MS
        h = 0.0 if last[j] is None else (t - last[j]) * 1e-9
        latest[j] = channels[j].weight * (ref[j].update(x, h) + k1 * v)
        last[j] = t
        total = 0.0
        for c in latest:
            total += c
        assert law.on_sample(j + 1, t, x, v).force == -mu * total


@settings(max_examples=100, deadline=None)
@given(
    st.sampled_from(INTEGRATORS),
    st.lists(
        st.tuples(
            st.integers(1, 2),
            st.integers(1, 50_000_000),
            st.floats(-1.0, 1.0),
            st.floats(-5.0, 5.0),
        ),
        min_size=1,
        max_size=40,
    ),
)
def test_the_limit_always_holds_and_is_inert_when_not_reached(integrator, samples):
    kwargs = {"mu": 2.0, "k0": 3.0, "k1": 0.5, "k2": 40.0, "integrator": integrator}
    channels = [Channel(1, 1.0), Channel(2, -0.6)]
    limited = StructureLaw(channels, force_limit=2.5, **kwargs)
    free = StructureLaw(channels, **kwargs)
    clock = [0, 0]
    reached = False
    for k, dt, x, v in samples:
        clock[k - 1] += dt
        u = limited.on_sample(k, clock[k - 1], x, v).force
        u_free = free.on_sample(k, clock[k - 1], x, v).force
        assert -2.5 <= u <= 2.5
        # Within a few roundings of the limit the two may round the test differently.
        reached = reached or abs(u_free) >= 2.5 * (1.0 - 1e-12)
        if not reached:  # the limit never acted: the same law, bit for bit
            assert u == u_free
            assert limited.integral(k) == free.integral(k)
        assert limited.saturated == (abs(u) == 2.5)


def _pure_integral(weight: float, force_limit: float) -> StructureLaw:
    """A pure integral law, K2 = 1 N/(m·s) and μ = 1: u = −a·I = −a·∫x."""
    return StructureLaw(
        [Channel(1, weight)], mu=1.0, k2=1.0, integrator="backward", force_limit=force_limit
    )


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_anti_windup_cuts_the_integral_at_the_limit_and_leaves_at_once(sign):
    # a = −sign, so u = sign·I. x = 1 m for h = 0.4 s each: I = 0, 0.4, 0.8, then 1.2 would
    # pass the 1 N limit: the increment is cut at I = 1.0 (θ = 0.5), then held (θ = 0).
    law = _pure_integral(-sign, 1.0)
    forces = [law.on_sample(1, i * 400 * MS, 1.0, 0.0).force for i in range(5)]
    assert forces == pytest.approx([0.0, 0.4 * sign, 0.8 * sign, sign, sign], abs=TOL)
    assert forces[3] == forces[4] == sign  # at the limit exactly
    assert law.saturated
    assert law.integral(1) == pytest.approx(1.0, abs=TOL)  # not wound up to 1.6
    # Reversed error: the integral falls at once (1.0 − 0.4), the output leaves the limit.
    assert law.on_sample(1, 5 * 400 * MS, -1.0, 0.0).force == pytest.approx(0.6 * sign, abs=TOL)
    assert not law.saturated
    # Without a limit the same inputs wind the integral up to 1.6, and after the reversal the
    # output would still be beyond the limit (1.2 N).
    free = _pure_integral(-sign, math.inf)
    for i in range(5):
        free.on_sample(1, i * 400 * MS, 1.0, 0.0)
    assert free.integral(1) == pytest.approx(1.6, abs=TOL)
    assert free.on_sample(1, 2000 * MS, -1.0, 0.0).force == pytest.approx(1.2 * sign, abs=TOL)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_a_channel_integral_is_frozen_while_another_saturates_the_total(sign):
    # K0 = K2 = 1, μ = 1, a = (−sign, −sign): u = sign·(PI_1 + PI_2), limit 1 N. Channel 1's
    # proportional term alone gives sign·2 N: saturated.
    law = StructureLaw(
        [Channel(1, -sign), Channel(2, -sign)], mu=1.0, k0=1.0, k2=1.0, force_limit=1.0
    )
    assert law.on_sample(1, 0, 2.0, 0.0).force == sign
    # Channel 2's x = 1 m pushes further: its increments (1·1 s·1 m each) are not integrated.
    for t_s in (0, 1, 2):
        assert law.on_sample(2, t_s * 1000 * MS, 1.0, 0.0).force == sign
        assert law.integral(2) == 0.0
        assert law.saturated
    # x = −1 m pushes away from the limit: integrated in full, I2 = −1, u = sign·(2 − 1 − 1).
    assert law.on_sample(2, 3000 * MS, -1.0, 0.0).force == pytest.approx(0.0, abs=TOL)
    assert law.integral(2) == pytest.approx(-1.0, abs=TOL)
    assert not law.saturated
    assert law.integral(1) == 0.0  # channel 1 was never sampled again


def test_saturation_from_the_proportional_terms_alone_is_clamped():
    law = StructureLaw([Channel(1, 1.0)], mu=10.0, k0=1.0, k1=1.0, force_limit=3.0)
    assert law.on_sample(1, 0, 1.0, 1.0).force == -3.0  # −10·2 clamped
    assert law.saturated
    assert law.on_sample(1, MS, 0.1, 0.0).force == pytest.approx(-1.0, abs=TOL)
    assert not law.saturated


def test_bad_samples_raise_and_leave_the_law_unchanged():
    law = one_channel("tustin")
    law.on_sample(1, STAMPS[0], XS[0], VS[0])
    bad = [
        (STAMPS[1], math.nan, 0.0),
        (STAMPS[1], 0.0, math.inf),
        (STAMPS[1], -math.inf, 0.0),
        (float(STAMPS[1]), 1.0, 0.0),  # a stamp must be integer ns
        (True, 1.0, 0.0),
    ]
    for t, x, v in bad:
        with pytest.raises(InvalidSampleError) as info:
            law.on_sample(1, t, x, v)
        assert not isinstance(info.value, StampOrderError)
    for t in (STAMPS[0], STAMPS[0] - 1):  # a duplicate, then a reordered one
        with pytest.raises(StampOrderError, match="not after the previous one"):
            law.on_sample(1, t, 1.0, 0.0)
    # Nothing changed: the rest of the hand-computed tustin sequence follows exactly.
    _, forces = HAND["tustin"]
    for t, x, v, u_exp in zip(STAMPS[1:], XS[1:], VS[1:], forces[1:], strict=True):
        assert law.on_sample(1, t, x, v).force == pytest.approx(u_exp, abs=TOL)


def test_the_sample_errors_are_the_pi_controllers_kind():
    # A node that already catches pi_controller's InvalidSampleError counts these too.
    assert issubclass(StampOrderError, InvalidSampleError)
    assert issubclass(InvalidSampleError, PIInvalidSampleError)
    assert issubclass(StructureConfigError, ControllerConfigError)
    assert not issubclass(InvalidSampleError, StructureConfigError)


@pytest.mark.parametrize("channel", [0, 3, -1, True, 1.0])
def test_an_unknown_channel_is_an_index_error(channel):
    law = StructureLaw([Channel(1, 1.0), Channel(2, 1.0)], mu=1.0, k0=1.0)
    with pytest.raises(IndexError, match=r"1\.\.2"):
        law.on_sample(channel, 0, 0.0, 0.0)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"mu": -1.0}, "mu must be finite and >= 0"),
        ({"mu": math.nan}, "mu must be finite"),
        ({"mu": True}, "mu must be a real number"),
        ({"k0": -0.5}, r"k0 must be finite and >= 0 \(N/m\)"),
        ({"k1": math.inf}, r"k1 must be finite and >= 0 \(N·s/m\)"),
        ({"k2": "1"}, "k2 must be a real number"),
        ({"integrator": "euler"}, "integrator must be one of"),
        ({"force_limit": 0.0}, "force_limit must be > 0"),
        ({"force_limit": -1.0}, "force_limit must be > 0"),
        ({"force_limit": math.nan}, "force_limit must be > 0"),
    ],
)
def test_bad_settings_are_refused_with_the_reason(kwargs, message):
    settings_ = {"mu": 1.0, "k0": 1.0, "k1": 0.0, "k2": 0.0, "integrator": "backward"}
    settings_["force_limit"] = math.inf
    settings_.update(kwargs)
    with pytest.raises(StructureConfigError, match=message):
        check_settings(**settings_)
    with pytest.raises(StructureConfigError, match=message):
        StructureLaw([Channel(1, 1.0)], **settings_)


@pytest.mark.parametrize(
    ("storey", "weight", "message"),
    [
        (0, 1.0, "storey must be an integer >= 1"),
        (True, 1.0, "storey must be an integer"),
        (1.0, 1.0, "storey must be an integer"),
        (1, math.nan, "weight must be a finite number"),
        (1, math.inf, "weight must be a finite number"),
    ],
)
def test_bad_channels_are_refused(storey, weight, message):
    with pytest.raises(StructureConfigError, match=message):
        Channel(storey, weight)


def test_a_law_needs_a_channel():
    with pytest.raises(StructureConfigError, match="at least one channel"):
        StructureLaw([], mu=1.0)
    with pytest.raises(StructureConfigError, match="Channel objects"):
        StructureLaw([(1, 1.0)], mu=1.0)


def test_setters_refuse_bad_values_and_keep_the_old_ones():
    law = one_channel("backward", force_limit=5.0)
    for call, message in [
        (lambda: law.set_mu(-2.0), "mu"),
        (lambda: law.set_gains(k0=1.0, k2=-1.0), "k2"),
        (lambda: law.set_integrator("rk4"), "integrator"),
        (lambda: law.set_force_limit(math.nan), "force_limit"),
    ]:
        with pytest.raises(StructureConfigError, match=message):
            call()
    assert (law.mu, law.k0, law.k1, law.k2) == (1.0, 2.0, 0.25, 4.0)
    assert law.integrator == "backward"
    assert law.force_limit == 5.0


def test_mu_applies_to_the_next_output_gains_to_each_channel_s_next_sample():
    law = StructureLaw([Channel(1, 1.0), Channel(2, 1.0)], mu=1.0, k0=1.0, k1=1.0)
    law.on_sample(1, 0, 1.0, 0.0)  # c1 = 1
    assert law.on_sample(2, MS, 2.0, 0.0).force == -3.0  # c2 = 2
    law.set_mu(2.0)
    law.set_gains(k0=10.0)
    # Channel 1's new sample uses K0 = 10: c1 = 10·1 + 1·0.5; c2 = 2 as computed; μ = 2 at once.
    assert law.on_sample(1, 2 * MS, 1.0, 0.5).force == pytest.approx(-2.0 * (10.5 + 2.0), abs=TOL)
    assert law.contribution(2) == 2.0
    assert (law.mu, law.k0, law.k1, law.k2) == (2.0, 10.0, 1.0, 0.0)


def test_an_integrator_switch_applies_from_the_next_interval():
    # Backward for the first interval (I = 4·0.5·2 = 4), then forward for the second
    # (I = 4 + 4·0.5·x_1 = 4 + 4) and the third (8 + 4·1·(−1) = 4): PI = 2·x + I.
    law = one_channel("backward", k1=0.0)
    law.on_sample(1, STAMPS[0], XS[0], 0.0)
    law.on_sample(1, STAMPS[1], XS[1], 0.0)
    assert law.integral(1) == pytest.approx(4.0, abs=TOL)
    law.set_integrator("forward")
    assert law.integrator == "forward"
    assert law.on_sample(1, STAMPS[2], XS[2], 0.0).force == pytest.approx(-(-2.0 + 8.0), abs=TOL)
    assert law.on_sample(1, STAMPS[3], XS[3], 0.0).force == pytest.approx(-(1.0 + 4.0), abs=TOL)


def test_reset_forgets_every_channel():
    law = one_channel("tustin")
    for t, x, v in zip(STAMPS, XS, VS, strict=True):
        law.on_sample(1, t, x, v)
    law.reset()
    assert law.last_stamp_ns(1) is None
    assert law.integral(1) == 0.0
    assert law.contribution(1) == 0.0
    # An older stamp is accepted again, and the sequence repeats from its start.
    _, forces = HAND["tustin"]
    for t, x, v, u_exp in zip(STAMPS, XS, VS, forces, strict=True):
        assert law.on_sample(1, t, x, v).force == pytest.approx(u_exp, abs=TOL)
