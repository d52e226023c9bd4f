"""The discrete PI law of pi_controller.law against its written-out contract and theory.

The law is checked against (i) its difference equations, written out again here, bit for bit,
(ii) its state-space form (A, B, C, D) and (iii) its pulse transfer function, which must tend to
the continuous PI of document 000 eq. (3), Gc(s) = Kp + Ki/s, as h → 0 at the order of the rule.
Then closed-loop behaviour: zero steady-state error, clamping anti-windup, runtime changes, and
the refusal of bad configuration and bad samples.
"""

import cmath
import itertools
import math
import random
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pi_controller import (
    DEFAULT_INTEGRATOR,
    INTEGRATORS,
    ControllerConfigError,
    InvalidSampleError,
    PILaw,
    discrete_state_space,
    is_valid_sample,
    transfer_function_z,
)

EPS = sys.float_info.epsilon
KP, KI = 0.3, 1.0  # the gain pair of document 000's simulated onset (τ* = 0.04726 s)


def difference_equations(
    kp: float, ki: float, integrator: str, errors: list[float], hs: list[float], i0: float = 0.0
) -> list[float]:
    """The module docstring's equations, without limits, written out independently of the law.

    k = 0 integrates nothing; at k >= 1 the interval (t_{k-1}, t_k] of length h_k is integrated
    by the rule of the form, then u_k = Kp·e_k + I_k.
    """
    integral, e_prev, out = i0, 0.0, []
    for k, (e, h) in enumerate(zip(errors, hs, strict=True)):
        if k > 0:
            if integrator == "forward":
                integral = integral + ki * h * e_prev
            elif integrator == "backward":
                integral = integral + ki * h * e
            else:
                integral = integral + ki * h * (e + e_prev) / 2
        out.append(kp * e + integral)
        e_prev = e
    return out


def run_law(law: PILaw, errors: list[float], hs: list[float]) -> list[float]:
    return [law.update(e, h) for e, h in zip(errors, hs, strict=True)]


def random_errors(n: int, seed: int) -> list[float]:
    rng = random.Random(seed)
    return [rng.uniform(-50.0, 50.0) for _ in range(n)]


def zoh_first_order(a: float, b: float, h: float) -> tuple[float, float]:
    """Exact ZOH discretisation of dx/dt = −a·x + b·u: x_{k+1} = φ·x_k + γ·u_k."""
    phi = math.exp(-a * h)
    return phi, b * (1.0 - phi) / a


# --- the contract: difference equations, state space, transfer function -----------------------


@pytest.mark.parametrize("integrator", INTEGRATORS)
@pytest.mark.parametrize("jitter", [0.0, 0.5])
def test_law_is_the_difference_equations_bit_for_bit(integrator, jitter):
    # Without limits the law must be these equations exactly (==, not approx), also with a
    # jittered h: the forward form then integrates each interval with its own measured length.
    rng = random.Random(7)
    errors = random_errors(300, seed=1)
    hs = [1e-3 * (1.0 + jitter * rng.uniform(-1.0, 1.0)) for _ in errors]
    law = PILaw(KP, KI, integrator=integrator)
    assert run_law(law, errors, hs) == difference_equations(KP, KI, integrator, errors, hs)


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_first_sample_ignores_h(integrator):
    # No previous sample, no interval: u_0 = Kp·e_0 + I_0 whatever h is.
    for h in (0.0, 1e-3, 123.0):
        law = PILaw(KP, KI, integrator=integrator)
        assert law.update(2.0, h) == KP * 2.0
        assert law.integral == 0.0


@pytest.mark.parametrize(
    ("integrator", "d"),
    [("forward", KP), ("backward", KP + KI * 1e-3), ("tustin", KP + KI * 1e-3 / 2)],
)
def test_state_space_matrices(integrator, d):
    a, b, c, dd = discrete_state_space(KP, KI, integrator, 1e-3)
    assert (a, b, c) == (1.0, KI * 1e-3, 1.0)
    assert dd == d


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_law_equals_state_space_simulation(integrator):
    h, n = 1e-3, 400
    errors = random_errors(n, seed=2)
    law = PILaw(KP, KI, integrator=integrator)
    u_law, integrals = [], []
    for e in errors:
        u_law.append(law.update(e, h))
        integrals.append(law.integral)
    a, b, c, d = discrete_state_space(KP, KI, integrator, h)
    # The first sample only sets z_1 (module docstring); u_0 = Kp·e_0 + I_0 with I_0 = 0.
    z = {"forward": b * errors[0], "backward": 0.0, "tustin": b * errors[0] / 2}[integrator]
    assert u_law[0] == KP * errors[0]
    drift_bound = 0.0
    for k in range(1, n):
        u_ss = c * z + d * errors[k]
        # Each step rounds at most ~4 times on quantities <= |z| + |D·e|; A = 1 neither damps nor
        # amplifies a state difference, so differences can at most add up: the bound is 4·eps
        # times the running sum of those scales (≈ 1e-15 relative for one step, and 400 steps
        # stay below 1e-13 relative). Forward and backward are tighter, asserted below.
        drift_bound += 4 * EPS * (abs(z) + abs(d * errors[k]))
        assert abs(u_law[k] - u_ss) <= drift_bound
        if integrator == "forward":
            assert u_law[k] == u_ss  # the same two operations in the same order
            assert integrals[k] == z
        elif integrator == "backward":
            assert integrals[k - 1] == z  # z_k = I_{k-1}, computed as z + (Ki·h)·e both ways
            assert abs(u_law[k] - u_ss) <= 4 * EPS * (abs(z) + abs(d * errors[k]))
        else:
            # One step from the law's own state, z_k = I_{k-1} + Ki·h·e_{k-1}/2: a few roundings.
            z_k = integrals[k - 1] + b * errors[k - 1] / 2
            scale = abs(integrals[k - 1]) + abs(b * errors[k - 1]) + abs(d * errors[k])
            assert abs(u_law[k] - (c * z_k + d * errors[k])) <= 4 * EPS * scale
        z = a * z + b * errors[k]


@pytest.mark.parametrize("integrator", INTEGRATORS)
@pytest.mark.parametrize("h", [1e-3, 0.05])
def test_transfer_function_matches_state_space(integrator, h):
    # C·B/(z − A) + D against (num[0]·z + num[1])/(z − 1): two closed forms of one rational
    # function, equal to rounding (1e-12 relative), at points of the unit circle away from z = 1.
    a, b, c, d = discrete_state_space(KP, KI, integrator, h)
    num, den = transfer_function_z(KP, KI, integrator, h)
    for theta in (0.01, 0.3, 1.0, 2.5, math.pi):
        z = cmath.exp(1j * theta)
        g_ss = c * b / (z - a) + d
        g_tf = np.polyval(num, z) / np.polyval(den, z)
        assert abs(g_tf - g_ss) <= 1e-12 * abs(g_ss)


@pytest.mark.parametrize(("integrator", "order"), [("forward", 1), ("backward", 1), ("tustin", 2)])
def test_frequency_response_converges_to_continuous_pi(integrator, order):
    # G(e^{jωh}) − Gc(jω) = ∓Ki·h/2 + O(h²) for the rectangle rules and −Ki/(jω)·(ωh)²/12 + O(h⁴)
    # for tustin, so halving h divides the error by 2^order. With ωh <= 0.1 the next term changes
    # that ratio by under 0.1% (computed: 2.0002 and 4.0005 at ωh = 0.1), so 1% is a safe
    # tolerance that still tells order 1 from order 2 by a factor of two.
    omega = 10.0
    gc = KP + KI / (1j * omega)
    errors = []
    for h in (1e-2, 5e-3, 2.5e-3, 1.25e-3):
        num, den = transfer_function_z(KP, KI, integrator, h)
        z = cmath.exp(1j * omega * h)
        errors.append(abs(np.polyval(num, z) / np.polyval(den, z) - gc))
    for coarse, fine in itertools.pairwise(errors):
        assert coarse / fine == pytest.approx(2.0**order, rel=1e-2)
    leading = KI * 1.25e-3 / 2 if order == 1 else KI * omega * 1.25e-3**2 / 12
    assert errors[-1] == pytest.approx(leading, rel=1e-2)


def test_transfer_function_closed_forms():
    h = 0.01
    assert transfer_function_z(KP, KI, "forward", h) == ((KP, KI * h - KP), (1.0, -1.0))
    assert transfer_function_z(KP, KI, "backward", h) == ((KP + KI * h, -KP), (1.0, -1.0))
    assert transfer_function_z(KP, KI, "tustin", h) == (
        (KP + KI * h / 2, KI * h / 2 - KP),
        (1.0, -1.0),
    )


# --- closed loop ------------------------------------------------------------------------------


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_integral_action_removes_step_steady_state_error(integrator):
    # Plant b/(s + a) under ZOH, measured at t_k and actuated at once (no delay). With integral
    # action the only equilibrium has e = 0; the loop's discrete poles (computed) have spectral
    # radius ρ, so after N samples the error is ~ρ^N of the initial one. The test asserts
    # ρ^N < 1e-12 first, and then |e_N| < 1e-9 (relative to r): three orders above the predicted
    # transient, and far above the ~1e-16 rounding floor.
    a, b, h, n, r = 2.0, 3.0, 1e-2, 2000, 5.0
    phi, gam = zoh_first_order(a, b, h)
    _, bb, _, d = discrete_state_space(0.5, 2.0, integrator, h)
    loop = np.array([[phi - gam * d, gam], [-bb, 1.0]])  # state (x, z), e = r − x
    rho = max(abs(np.linalg.eigvals(loop)))
    assert rho**n < 1e-12
    law = PILaw(0.5, 2.0, integrator=integrator)
    x = 0.0
    for _ in range(n):
        x = phi * x + gam * law.update(r - x, h)
    assert abs(r - x) < 1e-9 * r
    assert law.integral == pytest.approx(r * a / b, rel=1e-9)  # the DC voltage that holds y = r


def _windup_run(integrator: str, anti_windup: bool) -> dict[str, float]:
    """Saturate for 10 s on an unreachable setpoint, then reverse it to a reachable one.

    Plant 1/(s + 1), limits ±1 V, so y can reach at most 1 rad/s; r = 2 then r = 0.5. Without
    anti-windup the law runs unlimited and its output is clamped afterwards (what a naive node
    with a clamping actuator would do).
    """
    h, limit = 2e-3, 1.0
    phi, gam = zoh_first_order(1.0, 1.0, h)
    if anti_windup:
        law = PILaw(1.0, 2.0, integrator=integrator, u_min=-limit, u_max=limit)
    else:
        law = PILaw(1.0, 2.0, integrator=integrator)
    n_sat, n_after = round(10.0 / h), round(40.0 / h)
    x, max_integral, leave, settle = 0.0, -math.inf, math.nan, math.nan
    for k in range(n_sat + n_after):
        r = 2.0 if k < n_sat else 0.5
        raw = law.update(r - x, h)
        u = min(max(raw, -limit), limit)
        assert -limit <= u <= limit
        saturated = abs(raw) >= limit
        if anti_windup:
            assert law.saturated == saturated
        max_integral = max(max_integral, law.integral)
        if k >= n_sat:
            t = (k - n_sat) * h
            if math.isnan(leave) and not saturated:
                leave = t
            if abs(x - 0.5) > 0.02:
                settle = t + h
        x = phi * x + gam * u
    return {"leave": leave, "settle": settle, "max_integral": max_integral}


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_anti_windup_recovers_far_faster(integrator):
    # Without anti-windup the integral winds to ≈ Ki·1·10 s = 20 V and must unwind at
    # Ki·0.5 = 1 V/s before the output leaves the limit (≈ 20 s); with clamping it is held at
    # u_max, so the output leaves the limit at the first sample after the reversal and the
    # speed settles within 2% in the closed loop's own ≈ 3 s. The asserted margins (0.05 s vs
    # > 15 s, settling 5x faster) are loose against those numbers on purpose.
    aw = _windup_run(integrator, anti_windup=True)
    naive = _windup_run(integrator, anti_windup=False)
    assert aw["leave"] <= 0.05
    assert naive["leave"] > 15.0
    assert aw["settle"] * 5 < naive["settle"]
    assert aw["max_integral"] <= 1.0  # never wound beyond what the limit allows
    assert naive["max_integral"] > 15.0


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_increment_is_cut_at_the_limit_not_dropped(integrator):
    # A stalled plant (constant e = 1): the integral rises until p + I reaches u_max exactly and
    # stops there; an all-or-nothing rule would stop one increment short of the limit.
    law = PILaw(0.5, 10.0, integrator=integrator, u_max=1.0)
    outputs = [law.update(1.0, 0.03) for _ in range(6)]
    assert outputs[0] == 0.5
    assert outputs[-1] == 1.0
    assert law.saturated
    assert law.integral == pytest.approx(0.5, abs=1e-15)  # u_max − Kp·e, one rounding
    # A larger error with the integral above u_max − Kp·e: frozen, never decreased.
    assert law.update(2.0, 0.03) == 1.0
    assert law.integral == pytest.approx(0.5, abs=1e-15)
    # Integration away from the limit is never held back. The first sample with e < 0 still
    # closes an interval that forward and tustin integrate with e_{k-1} = 2 > 0 (capped at
    # u_max); the next negative increment then applies in full, without any cut.
    law.update(-0.1, 0.03)
    before = law.integral
    law.update(-0.1, 0.03)
    assert law.integral == before + 10.0 * 0.03 * -0.1
    assert not law.saturated


def test_forward_increment_toward_limit_caps_the_integral():
    # Forward integrates e_{k-1} > 0 while e_k < 0: the output stays inside, but the integral
    # itself is capped at u_max (the invariant I ∈ [u_min, u_max]).
    law = PILaw(1.0, 100.0, integrator="forward", u_min=-2.0, u_max=2.0)
    law.update(1.0, 0.0)
    u = law.update(-1.0, 0.1)  # I' = 10 > u_max, p = −1
    assert law.integral == 2.0
    assert u == 1.0
    assert not law.saturated


def test_saturated_flag_follows_the_last_output():
    law = PILaw(1.0, 0.0, u_min=-1.0, u_max=1.0)
    assert not law.saturated
    assert law.update(5.0, 0.0) == 1.0
    assert law.saturated
    assert law.update(0.5, 1e-3) == 0.5
    assert not law.saturated
    assert law.update(-7.0, 1e-3) == -1.0
    assert law.saturated
    law.reset()
    assert not law.saturated


# --- runtime changes --------------------------------------------------------------------------


def test_gain_change_applies_at_next_update_and_keeps_integral():
    h = 1e-3
    law = PILaw(KP, KI)
    for e in (1.0, 2.0, 3.0):
        law.update(e, h)
    integral = law.integral
    law.set_gains(kp=0.9)
    assert law.integral == integral  # the state is untouched by the change itself
    assert (law.kp, law.ki) == (0.9, KI)
    # backward: I_k = I_{k-1} + Ki·h·e_k, u_k = Kp_new·e_k (the jump is Δkp·e_k)
    assert law.update(4.0, h) == 0.9 * 4.0 + (integral + KI * h * 4.0)
    law.set_gains(ki=5.0)
    integral = law.integral
    assert law.update(1.0, h) == 0.9 * 1.0 + (integral + 5.0 * h * 1.0)


def test_bad_gain_change_changes_nothing():
    law = PILaw(KP, KI)
    with pytest.raises(ControllerConfigError, match="ki"):
        law.set_gains(kp=0.5, ki=-1.0)
    assert (law.kp, law.ki) == (KP, KI)


def test_set_limits_clamps_integral():
    law = PILaw(0.0, 10.0)
    law.update(1.0, 0.0)
    law.update(1.0, 1.0)
    assert law.integral == 10.0
    law.set_limits(-2.0, 3.0)
    assert (law.u_min, law.u_max, law.integral) == (-2.0, 3.0, 3.0)
    with pytest.raises(ControllerConfigError, match="u_min"):
        law.set_limits(3.0, 3.0)
    assert (law.u_min, law.u_max) == (-2.0, 3.0)


def test_switching_integrator_integrates_each_interval_once():
    # I has one meaning in every form (∫ up to t_k), so a switch integrates the next interval by
    # the new rule: here forward after backward uses e_{k-1} for (t_{k-1}, t_k].
    h = 0.1
    law = PILaw(0.0, 1.0)
    law.update(1.0, h)
    law.update(2.0, h)  # backward: I = 0.2
    law.set_integrator("forward")
    assert law.integrator == "forward"
    law.update(3.0, h)  # forward: + h·e_{k-1} = 0.2
    law.set_integrator("tustin")
    law.update(5.0, h)  # tustin: + h·(3 + 5)/2 = 0.4
    assert law.integral == pytest.approx(0.8, rel=1e-15)


def test_reset_restarts_at_a_first_sample():
    law = PILaw(KP, KI, u_min=-1.0, u_max=1.0)
    for _ in range(10):
        law.update(0.5, 1e-2)
    law.reset(0.25)
    assert law.integral == 0.25
    assert law.update(1.0, 99.0) == KP * 1.0 + 0.25  # h ignored: first sample again
    law.reset(7.0)
    assert law.integral == 1.0  # clamped into the limits


def test_defaults():
    assert DEFAULT_INTEGRATOR == "backward"
    law = PILaw(KP, KI)
    assert (law.integrator, law.u_min, law.u_max, law.integral) == (
        "backward",
        -math.inf,
        math.inf,
        0.0,
    )
    assert PILaw(KP, KI, u_min=1.0, u_max=2.0).integral == 1.0  # I_0 clamped into the limits


# --- refusals ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"kp": math.nan, "ki": KI}, "kp"),
        ({"kp": KP, "ki": math.inf}, "ki"),
        ({"kp": -0.1, "ki": KI}, "kp"),
        ({"kp": KP, "ki": -1.0}, "ki"),
        ({"kp": True, "ki": KI}, "kp"),
        ({"kp": "0.3", "ki": KI}, "kp"),
        ({"kp": KP, "ki": KI, "integrator": "euler"}, "integrator"),
        ({"kp": KP, "ki": KI, "u_min": 1.0, "u_max": 1.0}, "u_min"),
        ({"kp": KP, "ki": KI, "u_min": 2.0, "u_max": 1.0}, "u_min"),
        ({"kp": KP, "ki": KI, "u_max": math.nan}, "u_max"),
    ],
)
def test_bad_configuration_names_the_parameter(kwargs, name):
    with pytest.raises(ControllerConfigError, match=name):
        PILaw(**kwargs)


def test_negative_gain_message_states_the_rule():
    with pytest.raises(ControllerConfigError, match=r"kp must be >= 0 .*sign error.*-0\.1"):
        PILaw(-0.1, KI)


@pytest.mark.parametrize(
    ("args", "name"),
    [
        ((KP, KI, "forward", 0.0), "h"),
        ((KP, KI, "forward", math.nan), "h"),
        ((KP, -KI, "tustin", 1e-3), "ki"),
        ((KP, KI, "zoh", 1e-3), "integrator"),
    ],
)
def test_bad_theory_arguments(args, name):
    for fn in (discrete_state_space, transfer_function_z):
        with pytest.raises(ControllerConfigError, match=name):
            fn(*args)


@pytest.mark.parametrize(
    ("error", "h", "name"),
    [
        (math.nan, 1e-3, "error"),
        (math.inf, 1e-3, "error"),
        (1.0, math.nan, "h"),
        (1.0, -1e-3, "h"),
        (1.0, math.inf, "h"),
    ],
)
def test_bad_sample_is_refused_and_changes_nothing(error, h, name):
    law = PILaw(KP, KI, integrator="tustin", u_max=10.0)
    law.update(1.0, 0.0)
    law.update(2.0, 1e-3)
    reference = PILaw(KP, KI, integrator="tustin", u_max=10.0)
    reference.update(1.0, 0.0)
    reference.update(2.0, 1e-3)
    assert not is_valid_sample(error, h)
    with pytest.raises(InvalidSampleError, match=name):
        law.update(error, h)
    assert not issubclass(InvalidSampleError, ControllerConfigError)
    assert law.update(3.0, 1e-3) == reference.update(3.0, 1e-3)


def test_is_valid_sample():
    assert is_valid_sample(0.0)
    assert is_valid_sample(-3.0, 0.0)
    assert is_valid_sample(1e300, 1e-3)
    assert not is_valid_sample("1.0", 1e-3)
    assert not is_valid_sample(1.0, None)


def test_core_imports_neither_rclpy_nor_numpy():
    # A pure core, and a cheap one to import in the node process.
    code = "import sys, pi_controller; print('rclpy' in sys.modules, 'numpy' in sys.modules)"
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60
    )
    assert done.stdout.split() == ["False", "False"]


# --- properties -------------------------------------------------------------------------------

samples = st.lists(st.tuples(st.floats(-1e3, 1e3), st.floats(0.0, 0.1)), min_size=1, max_size=40)
gains = st.floats(0.0, 100.0)


@settings(max_examples=150, deadline=None)
@given(
    kp=gains,
    ki=gains,
    integrator=st.sampled_from(INTEGRATORS),
    lo=st.floats(-50.0, 0.0),
    width=st.floats(1e-3, 100.0),
    data=samples,
)
def test_output_and_integral_stay_within_limits(kp, ki, integrator, lo, width, data):
    hi = lo + width
    law = PILaw(kp, ki, integrator=integrator, u_min=lo, u_max=hi)
    for e, h in data:
        u = law.update(e, h)
        assert lo <= u <= hi
        assert lo <= law.integral <= hi
        assert law.saturated == (u in (lo, hi))


@settings(max_examples=100, deadline=None)
@given(
    kp=gains,
    ki=gains,
    integrator=st.sampled_from(INTEGRATORS),
    data=st.lists(
        st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3), st.floats(0.0, 0.1)),
        min_size=1,
        max_size=40,
    ),
    alpha=st.floats(-10.0, 10.0),
    beta=st.floats(-10.0, 10.0),
)
def test_unlimited_law_is_linear_in_the_error_sequence(kp, ki, integrator, data, alpha, beta):
    # Superposition from the zero state. Each output is a sum of at most ~3·40 rounded terms
    # bounded by scale = (|α|·max|e1| + |β|·max|e2|)·(Kp + Ki·Σh) + tiny, so rounding is below
    # ~1e-13·scale; 1e-11·scale leaves a wide margin and still catches any non-linear term.
    e1, e2, hs = ([d[i] for d in data] for i in range(3))
    combined = [alpha * a + beta * b for a, b in zip(e1, e2, strict=True)]
    u1 = run_law(PILaw(kp, ki, integrator=integrator), e1, hs)
    u2 = run_law(PILaw(kp, ki, integrator=integrator), e2, hs)
    u12 = run_law(PILaw(kp, ki, integrator=integrator), combined, hs)
    scale = (abs(alpha) * max(map(abs, e1)) + abs(beta) * max(map(abs, e2))) * (
        kp + ki * sum(hs)
    ) + 1e-300
    for a, b, ab in zip(u1, u2, u12, strict=True):
        assert abs(ab - (alpha * a + beta * b)) <= 1e-11 * scale
