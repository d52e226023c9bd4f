"""Tests of the relay's delay models (delay_relay.models).

Statistical tolerances: every sample statistic is compared with a 99.9 % two-sided interval,
z = 3.29 standard errors of the mean (the central limit theorem holds to well below 1 % for
N = 20 000 draws of these light-tailed distributions). The generators are seeded, so each test
is deterministic and cannot flake; the 99.9 % level says that a correct sampler passes for all
but one seed in a thousand, so a failure means a bug, not bad luck. Where it matters a second
assertion shows the test has power: the same interval rejects the mean a plausible wrong
implementation (clipping instead of truncating, the untruncated mean) would produce.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy import stats

from delay_relay import (
    DELAY_KINDS,
    ChannelConfigError,
    ConstantDelay,
    DelayModel,
    NormalDelay,
    ShiftedExponentialDelay,
    TraceDelay,
    TraceExhaustedError,
    UniformDelay,
    make_delay_model,
)

N = 20_000
Z999 = 3.2905  # two-sided 99.9 % standard-normal quantile


def draws(model: DelayModel, n: int = N, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.array([model.sample(rng) for _ in range(n)])


def assert_mean_in_ci(x: np.ndarray, mean: float, std: float) -> None:
    half = Z999 * std / math.sqrt(len(x))
    assert abs(x.mean() - mean) <= half, (x.mean(), mean, half)


# ---------------------------------------------------------------- validation


@pytest.mark.parametrize(
    ("factory", "name", "value"),
    [
        (lambda v: ConstantDelay(v), "delay", -0.001),
        (lambda v: ConstantDelay(v), "delay", math.nan),
        (lambda v: ConstantDelay(v), "delay", math.inf),
        (lambda v: ConstantDelay(v), "delay", True),
        (lambda v: ConstantDelay(v), "delay", "0.01"),
        (lambda v: UniformDelay(v, 0.1), "low", -1.0),
        (lambda v: UniformDelay(0.0, v), "high", math.nan),
        (lambda v: NormalDelay(v, 0.01), "mean", -0.01),
        (lambda v: NormalDelay(0.05, v), "std", -0.01),
        (lambda v: NormalDelay(0.05, 0.01, v), "minimum", -0.01),
        (lambda v: NormalDelay(0.05, v), "std", np.bool_(True)),
        (lambda v: ShiftedExponentialDelay(v, 0.01), "minimum", -0.01),
        (lambda v: ShiftedExponentialDelay(0.01, v), "mean", math.inf),
        (lambda v: TraceDelay((0.01, v)), "values[1]", -0.01),
        (lambda v: TraceDelay((v,)), "values[0]", math.nan),
    ],
)
def test_invalid_parameter_names_parameter_and_value(factory, name, value):
    with pytest.raises(ChannelConfigError) as info:
        factory(value)
    message = str(info.value)
    assert f"{name}=" in message
    assert repr(float(value)) in message or repr(value) in message


def test_uniform_low_above_high():
    with pytest.raises(ChannelConfigError, match=r"low=0\.2 must be <= high=0\.1"):
        UniformDelay(0.2, 0.1)


def test_normal_zero_std_below_minimum():
    with pytest.raises(ChannelConfigError, match=r"minimum=0\.02"):
        NormalDelay(0.01, 0.0, 0.02)


def test_empty_trace_and_non_sequence():
    with pytest.raises(ChannelConfigError, match="values"):
        TraceDelay(())
    with pytest.raises(ChannelConfigError, match="values"):
        TraceDelay("0.1")  # a string is not a sequence of delays
    with pytest.raises(ChannelConfigError, match="values"):
        TraceDelay(0.1)
    with pytest.raises(ChannelConfigError, match="loop"):
        TraceDelay((0.1,), loop=1)


def test_parameters_stored_as_floats():
    m = UniformDelay(0, np.float32(0.5))
    assert type(m.low) is float
    assert type(m.high) is float
    assert TraceDelay(np.array([0.01, 0.02])).values == (0.01, 0.02)


# ---------------------------------------------------------------- factory


@pytest.mark.parametrize(
    ("kind", "params", "expected"),
    [
        ("constant", {"delay": 0.047}, ConstantDelay(0.047)),
        ("uniform", {"low": 0.01, "high": 0.02}, UniformDelay(0.01, 0.02)),
        ("normal", {"mean": 0.05, "std": 0.01}, NormalDelay(0.05, 0.01)),
        ("normal", {"mean": 0.05, "std": 0.01, "minimum": 0.04}, NormalDelay(0.05, 0.01, 0.04)),
        (
            "shifted_exponential",
            {"minimum": 0.04, "mean": 0.007},
            ShiftedExponentialDelay(0.04, 0.007),
        ),
        ("trace", {"values": [0.01, 0.02]}, TraceDelay((0.01, 0.02))),
        ("trace", {"values": [0.01], "loop": False}, TraceDelay((0.01,), loop=False)),
    ],
)
def test_make_delay_model(kind, params, expected):
    assert kind in DELAY_KINDS
    model = make_delay_model(kind, **params)
    assert model == expected
    assert isinstance(model, DelayModel)


@pytest.mark.parametrize(
    "model",
    [
        ConstantDelay(0.047),
        UniformDelay(0.01, 0.02),
        NormalDelay(0.05, 0.01, 0.04),
        ShiftedExponentialDelay(0.04, 0.007),
    ],
)
def test_describe_round_trips(model):
    assert make_delay_model(**model.describe()) == model


def test_make_delay_model_unknown_kind_lists_kinds():
    with pytest.raises(ChannelConfigError) as info:
        make_delay_model("gamma", shape=2.0)
    assert "kind='gamma'" in str(info.value)
    for kind in DELAY_KINDS:
        assert kind in str(info.value)


def test_make_delay_model_missing_and_extra_list_valid():
    with pytest.raises(ChannelConfigError, match=r"missing high; valid parameters: low, high"):
        make_delay_model("uniform", low=0.01)
    with pytest.raises(ChannelConfigError, match=r"unexpected jitter; valid parameters: delay"):
        make_delay_model("constant", delay=0.01, jitter=0.001)


def test_make_delay_model_trace_needs_exactly_one_source(tmp_path):
    with pytest.raises(ChannelConfigError, match="exactly one of path, values"):
        make_delay_model("trace")
    path = tmp_path / "t.csv"
    path.write_text("0.01\n")
    with pytest.raises(ChannelConfigError, match="exactly one of path, values"):
        make_delay_model("trace", path=str(path), values=[0.01])
    assert make_delay_model("trace", path=path).values == (0.01,)


# ---------------------------------------------------------------- distributions


def test_constant():
    model = ConstantDelay(0.047)
    assert set(draws(model, 100)) == {0.047}
    assert model.mean_delay() == model.min_delay() == 0.047


def test_uniform_range_and_mean():
    model = UniformDelay(0.040, 0.055)
    x = draws(model)
    assert x.min() >= 0.040
    assert x.max() <= 0.055
    assert_mean_in_ci(x, model.mean_delay(), 0.015 / math.sqrt(12.0))
    assert model.min_delay() == 0.040


def test_uniform_matches_numpy_uniform_bit_for_bit():
    # The sampler is an inlined rng.uniform; it must stay exactly that.
    model = UniformDelay(0.040, 0.055)
    a, b = np.random.default_rng(7), np.random.default_rng(7)
    assert [model.sample(a) for _ in range(1000)] == [b.uniform(0.040, 0.055) for _ in range(1000)]


def test_uniform_degenerate_is_constant():
    assert set(draws(UniformDelay(0.02, 0.02), 100)) == {0.02}


@pytest.mark.parametrize(
    ("mean", "std", "minimum"),
    [
        (0.047, 0.005, 0.0),  # a = -9.4: truncation practically inactive
        (0.047, 0.005, 0.047),  # a = 0: half normal (rejection branch boundary)
        (0.047, 0.005, 0.045),  # a = -0.4: rejection branch
        (0.047, 0.005, 0.049),  # a = 0.4: exponential-proposal branch
        (0.010, 0.001, 0.015),  # a = 5: far tail, plain rejection would need ~3.5e6 draws
    ],
)
def test_truncated_normal_matches_scipy(mean, std, minimum):
    model = NormalDelay(mean, std, minimum)
    a = (minimum - mean) / std
    reference = stats.truncnorm(a, math.inf, loc=mean, scale=std)
    # mean_delay is computed via erfcx; scipy's truncnorm is an independent implementation.
    assert model.mean_delay() == pytest.approx(reference.mean(), rel=1e-12, abs=1e-15)
    x = draws(model)
    assert x.min() >= minimum
    assert_mean_in_ci(x, reference.mean(), reference.std())
    # Shape, not just the mean: Kolmogorov-Smirnov against scipy's distribution. A correct
    # sampler gives p < 1e-3 for one seed in a thousand.
    assert stats.kstest(x, reference.cdf).pvalue > 1e-3


def test_truncated_normal_is_not_clipped():
    # At a = 0, clipping would give mean + std·φ(0) = mean + 0.399·std; truncation gives
    # mean + std·√(2/π) = mean + 0.798·std. The 99.9 % interval (±0.014·std here) separates them.
    model = NormalDelay(0.047, 0.005, 0.047)
    x = draws(model)
    truncated_std = 0.005 * math.sqrt(1.0 - 2.0 / math.pi)
    assert_mean_in_ci(x, 0.047 + 0.005 * math.sqrt(2.0 / math.pi), truncated_std)
    clipped_mean = 0.047 + 0.005 / math.sqrt(2.0 * math.pi)
    assert abs(x.mean() - clipped_mean) > Z999 * truncated_std / math.sqrt(N)
    assert np.count_nonzero(x == 0.047) == 0  # no point mass at the minimum


def test_truncated_normal_mean_far_tail():
    # a = 40: erfc(a/√2) underflows to 0 in float64, erfcx does not. The mean of a normal
    # truncated at a is ≈ a + 1/a − 2/a³ standard deviations.
    model = NormalDelay(0.0, 0.001, 0.040)
    expected = 0.001 * (40.0 + 1 / 40.0 - 2 / 40.0**3)
    assert model.mean_delay() == pytest.approx(expected, rel=1e-6)
    x = draws(model, 2000)
    assert x.min() >= 0.040
    assert x.max() < 0.0402  # the excess over the minimum is about Exp(mean 1/a)·std


def test_normal_zero_std_is_constant():
    model = NormalDelay(0.05, 0.0, 0.01)
    assert set(draws(model, 100)) == {0.05}
    assert model.mean_delay() == model.min_delay() == 0.05


def test_shifted_exponential_mean_and_minimum():
    model = ShiftedExponentialDelay(0.040, 0.007)
    assert model.mean_delay() == pytest.approx(0.047)  # minimum + mean of the exponential part
    x = draws(model)
    assert x.min() >= 0.040
    # P(min of N draws > minimum + t) = exp(−N·t/mean); t = 10·mean/N makes that e^-10.
    assert x.min() <= 0.040 + 10 * 0.007 / N
    assert_mean_in_ci(x, 0.047, 0.007)  # the std of an exponential is its mean


def test_shifted_exponential_mean_is_that_of_the_exponential_part():
    # Power: with minimum 10 ms and mean 30 ms the total mean is 40 ms; the other reading of
    # `mean` (total mean 30 ms, i.e. 10 ms + Exp(20 ms)) lies far outside the interval.
    x = draws(ShiftedExponentialDelay(0.010, 0.030))
    assert_mean_in_ci(x, 0.040, 0.030)
    assert abs(x.mean() - 0.030) > Z999 * 0.030 / math.sqrt(N)


def test_shifted_exponential_zero_mean_is_constant():
    assert set(draws(ShiftedExponentialDelay(0.03, 0.0), 100)) == {0.03}


# ---------------------------------------------------------------- trace


def test_trace_replays_in_order_and_loops():
    model = TraceDelay((0.01, 0.02, 0.03))
    rng = np.random.default_rng(0)
    assert [model.sample(rng) for _ in range(7)] == [0.01, 0.02, 0.03, 0.01, 0.02, 0.03, 0.01]
    assert model.position == 1
    model.reset()
    assert model.position == 0
    assert model.sample(rng) == 0.01
    assert model.mean_delay() == pytest.approx(0.02)
    assert model.min_delay() == 0.01


def test_trace_does_not_consume_random_numbers():
    rng = np.random.default_rng(3)
    TraceDelay((0.01,)).sample(rng)
    assert rng.random() == np.random.default_rng(3).random()


def test_trace_without_loop_raises_when_exhausted():
    model = TraceDelay((0.01, 0.02), loop=False)
    rng = np.random.default_rng(0)
    assert [model.sample(rng), model.sample(rng)] == [0.01, 0.02]
    with pytest.raises(TraceExhaustedError, match="2 values"):
        model.sample(rng)
    assert model.position == 2  # unchanged by the failed call
    model.reset()
    assert model.sample(rng) == 0.01


def test_trace_cursor_is_not_part_of_identity():
    a = TraceDelay((0.01, 0.02))
    b = TraceDelay((0.01, 0.02))
    a.sample(np.random.default_rng(0))
    assert a == b
    assert hash(a) == hash(b)
    c = dataclasses.replace(a)  # a copy gets its own cursor, at the start
    assert c.position == 0
    assert a.position == 1


def test_trace_describe_identifies_values():
    a = TraceDelay((0.01, 0.02)).describe()
    b = TraceDelay((0.01, 0.0200001)).describe()
    assert a["kind"] == "trace"
    assert a["n_values"] == 2
    assert a["sha256"] != b["sha256"]
    assert a["mean"] == pytest.approx(0.015)


# ---------------------------------------------------------------- CSV


def write(tmp_path, text: str):
    path = tmp_path / "trace.csv"
    path.write_text(text, encoding="utf-8")
    return path


def test_csv_single_column(tmp_path):
    model = TraceDelay.from_csv(write(tmp_path, "0.010\n0.020\n0.030\n"))
    assert model.values == (0.01, 0.02, 0.03)
    assert model.source is not None
    assert model.describe()["source"].endswith("trace.csv")


def test_csv_header_and_comments(tmp_path):
    text = (
        "# recorded on the lab switch\n\ntime_s, delay ,jitter\n0.0,0.010,1\n\n1.0, 0.020,2 # ok\n"
    )
    assert TraceDelay.from_csv(write(tmp_path, text)).values == (0.01, 0.02)


def test_csv_header_delay_s(tmp_path):
    assert TraceDelay.from_csv(write(tmp_path, "delay_s\n1e-3\n")).values == (0.001,)


def test_csv_byte_order_mark(tmp_path):
    path = tmp_path / "bom.csv"
    path.write_bytes("\ufeffdelay\n0.5\n".encode())
    assert TraceDelay.from_csv(path).values == (0.5,)


@pytest.mark.parametrize(
    ("text", "line", "pattern"),
    [
        ("0.01\n0.02\nabc\n", 3, "not a number"),
        ("# c\n0.01\n\nnan\n", 4, "finite number >= 0"),
        ("0.01\n-0.02\n", 2, "finite number >= 0"),
        ("0.01\ninf\n", 2, "finite number >= 0"),
        ("0.01,0.02\n", 1, "must have one column"),
        ("t,d\n0,1\n", 1, "names none of the columns"),
        ("delay,delay_s\n1,2\n", 1, "more than one"),
        ("t,delay\n0,0.01\n1\n", 3, "no column 2"),
    ],
)
def test_csv_bad_line_names_file_and_line(tmp_path, text, line, pattern):
    path = write(tmp_path, text)
    with pytest.raises(ChannelConfigError, match=pattern) as info:
        TraceDelay.from_csv(path)
    assert f"{path}:{line}:" in str(info.value)


@pytest.mark.parametrize("text", ["", "# nothing\n\n", "delay\n"])
def test_csv_without_values(tmp_path, text):
    path = write(tmp_path, text)
    with pytest.raises(ChannelConfigError, match="holds no delay") as info:
        TraceDelay.from_csv(path)
    assert str(path) in str(info.value)


def test_csv_missing_file(tmp_path):
    with pytest.raises(ChannelConfigError, match="cannot be read"):
        TraceDelay.from_csv(tmp_path / "absent.csv")


# ---------------------------------------------------------------- determinism


RANDOM_MODELS = [
    UniformDelay(0.01, 0.02),
    NormalDelay(0.047, 0.005),
    NormalDelay(0.047, 0.005, 0.050),
    ShiftedExponentialDelay(0.04, 0.007),
]


@pytest.mark.parametrize("model", RANDOM_MODELS)
def test_same_seed_same_sequence_different_seed_different(model):
    a, b, c = draws(model, 200, seed=11), draws(model, 200, seed=11), draws(model, 200, seed=12)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
