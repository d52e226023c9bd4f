"""Tests of the ground-acceleration records (shear_frame_sim.ground).

File readers: round trips through files written here in the PEER NGA ``.AT2`` layout and as
CSV, and every malformed input refused with the file and line named.

Synthetic record: exact reproducibility from the seed, and its statistics against the
Kanai–Tajimi process it samples. The statistical checks use a fixed seed (so they are
deterministic) and tolerances of about five standard errors of the estimate:

- variance of a 4000 s stationary record (400 000 samples, correlation time ~1/(ζ_g ω_g) ≈
  0.1 s, so about 4·10⁴ independent values): standard error √(2/4·10⁴) ≈ 0.7 %, tolerance 4 %;
- Welch spectrum (segments of 1024 samples, 50 % overlap: ~780 segments): each bin has a
  standard error near 1/√390 ≈ 5 %; averaged over the ~20 bins of a band, about 1.2 %,
  tolerance 6 %. The reference is the continuous spectral density aliased at the sampling
  rate, which is what exact sampling of the continuous process gives.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.integrate
import scipy.signal

from shear_frame_sim.ground import (
    G,
    GroundMotion,
    GroundMotionError,
    KanaiTajimi,
    amin_ang_envelope,
    kanai_tajimi_psd,
    kanai_tajimi_variance,
    load_ground,
    read_at2,
    read_csv,
    synthetic_record,
)

AT2_HEADER = (
    "PEER NGA STRONG MOTION DATABASE RECORD\n"
    "TEST EVENT 1/1/00, TEST STATION, 000\n"
    "ACCELERATION TIME SERIES IN UNITS OF G\n"
)


def _write_at2(path, values, dt=0.005, npts=None, header=AT2_HEADER, fourth=None, per_line=5):
    npts = len(values) if npts is None else npts
    fourth = fourth if fourth is not None else f"NPTS=  {npts}, DT=   {dt:.4f} SEC\n"
    rows = [
        "".join(f"{v:15.7E}" for v in values[i : i + per_line])
        for i in range(0, len(values), per_line)
    ]
    path.write_text(header + fourth + "\n".join(rows) + "\n")
    return path


# ---------------------------------------------------------------- GroundMotion


def test_uniform_record_and_its_held_values() -> None:
    g = GroundMotion.uniform(0.01, [1.0, -2.0, 3.0], "x")
    np.testing.assert_allclose(g.times, [0.0, 0.01, 0.02])
    assert g.end == pytest.approx(0.03)
    assert g.duration == g.end
    assert g.pga == 3.0
    assert g.name == "x"
    assert g.at(-1e-9) == 0.0
    assert g.at(0.0) == 1.0
    assert g.at(0.015) == -2.0
    assert g.at(0.0299) == 3.0
    assert g.at(0.03) == 0.0
    np.testing.assert_array_equal(g.scaled(-2.0).accel, [-2.0, 4.0, -6.0])
    with pytest.raises(ValueError, match="read-only"):
        g.accel[0] = 5.0


@pytest.mark.parametrize(
    ("times", "accel", "end", "match"),
    [
        ([], [], 1.0, "at least one"),
        ([0.0, 1.0], [1.0], 2.0, "as many"),
        ([-0.1, 1.0], [1.0, 2.0], 2.0, ">= 0"),
        ([0.0, 0.0], [1.0, 2.0], 2.0, "increase strictly"),
        ([0.0, 1.0], [1.0, math.nan], 2.0, "finite"),
        ([0.0, 1.0], [1.0, 2.0], 1.0, "after its last"),
    ],
)
def test_bad_record_is_refused(times, accel, end, match) -> None:
    with pytest.raises(GroundMotionError, match=match):
        GroundMotion(np.array(times), np.array(accel), end)


@pytest.mark.parametrize("dt", [0.0, -0.01, math.inf, True])
def test_uniform_refuses_a_bad_interval(dt) -> None:
    with pytest.raises(GroundMotionError, match="dt"):
        GroundMotion.uniform(dt, [1.0])


# ---------------------------------------------------------------- AT2


def test_at2_round_trip_converts_g_to_m_per_s2(tmp_path) -> None:
    rng = np.random.default_rng(0)
    values = rng.normal(0.0, 0.1, 23)  # 23: the last line is short
    path = _write_at2(tmp_path / "RSN0_TEST.AT2", values)
    record = read_at2(path)
    written = np.array([float(f"{v:15.7E}") for v in values])  # what the file holds
    np.testing.assert_array_equal(record.accel, written * 9.80665)
    assert G == 9.80665
    np.testing.assert_allclose(record.times, np.arange(23) * 0.005, rtol=0, atol=1e-15)
    assert record.end == pytest.approx(23 * 0.005)
    assert record.name == "RSN0_TEST.AT2"


def test_at2_older_header_and_fortran_exponents(tmp_path) -> None:
    path = tmp_path / "old.at2"
    path.write_text(AT2_HEADER + "    3    .0200    NPTS, DT\n  .1000D+00 -.2000E+00\n 3.0E-1\n")
    record = read_at2(path)
    np.testing.assert_allclose(record.accel, np.array([0.1, -0.2, 0.3]) * G, rtol=1e-15)
    assert record.end == pytest.approx(0.06)
    assert load_ground(str(path)).pga == pytest.approx(0.3 * G)  # the suffix in any case


@pytest.mark.parametrize(
    ("mutate", "match"),
    [
        (lambda p: p.write_text("PEER\nonly two lines\n"), "4 header lines"),
        (
            lambda p: _write_at2(
                p, [0.1] * 3, header=AT2_HEADER.replace("UNITS OF G", "UNITS OF CM/S")
            ),
            "line 3",
        ),
        (lambda p: _write_at2(p, [0.1] * 3, fourth="POINTS 3 STEP .01\n"), "line 4"),
        (lambda p: _write_at2(p, [0.1] * 3, fourth="NPTS= 3, DT= 0.0000 SEC\n"), "DT must be"),
        (lambda p: _write_at2(p, [0.1] * 3, fourth="NPTS= 0, DT= 0.0100 SEC\n"), "NPTS must"),
        (lambda p: _write_at2(p, [0.1] * 7, npts=9), "only 7 values"),
        (lambda p: _write_at2(p, [0.1] * 12, npts=7), "line 6: more values than NPTS = 7"),
    ],
)
def test_malformed_at2_is_refused_with_the_line(tmp_path, mutate, match) -> None:
    path = tmp_path / "bad.AT2"
    mutate(path)
    with pytest.raises(GroundMotionError, match=match) as info:
        read_at2(path)
    assert str(path) in str(info.value)


def test_at2_bad_token_names_its_line(tmp_path) -> None:
    path = _write_at2(tmp_path / "x.AT2", [0.1] * 10)
    lines = path.read_text().splitlines()
    lines[5] = lines[5][:15] + "  0.12.3E-01   " + lines[5][30:]
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(GroundMotionError, match=r"line 6: '0\.12\.3E-01' is not a number"):
        read_at2(path)
    lines[5] = "  NaN"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(GroundMotionError, match="line 6: 'NaN' is not finite"):
        read_at2(path)


def test_missing_or_binary_file_is_refused(tmp_path) -> None:
    with pytest.raises(GroundMotionError, match="no such ground record"):
        read_at2(tmp_path / "absent.AT2")
    binary = tmp_path / "b.csv"
    binary.write_bytes(b"\xff\xfe\x00\x01")
    with pytest.raises(GroundMotionError, match="not a text file"):
        read_csv(binary)


# ---------------------------------------------------------------- CSV


def test_csv_round_trip_with_header_comments_and_uneven_times(tmp_path) -> None:
    t = [0.5, 0.51, 0.53, 0.6]
    a = [0.25, -1.0e-3, 3.5, -2.0]
    body = "\n".join(f"{ti!r}, {ai!r}" for ti, ai in zip(t, a, strict=True))
    path = tmp_path / "record.csv"
    path.write_text(f"# a test record\nt_s,a_g_m_s2\n\n{body}\n")
    record = read_csv(path)
    np.testing.assert_array_equal(record.times, t)
    np.testing.assert_array_equal(record.accel, a)
    assert record.end == pytest.approx(0.67)  # the last sample holds as long as the one before
    assert record.at(0.4) == 0.0
    assert record.at(0.52) == -1.0e-3
    assert load_ground(str(path)).name == "record.csv"


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("0.0, 1.0\n0.1, 2.0, 3.0\n", "line 2: expected 2 fields"),
        ("0.0, 1.0\n0.1\n", "line 2: expected 2 fields"),
        ("t, a\n0.0, 1.0\nx, 2.0\n", "line 3: time 'x' is not a number"),
        ("0.0, 1.0\n0.1, y\n", "line 2: acceleration 'y' is not a number"),
        ("0.0, 1.0\n0.2, 2.0\n0.2, 3.0\n", "line 3: time 0.2 s does not follow 0.2 s on line 2"),
        ("0.0, 1.0\n0.1, inf\n", "line 2: values must be finite"),
        ("-0.1, 1.0\n0.1, 2.0\n", "line 1: time -0.1 s is negative"),
        ("# only\n0.0, 1.0\n", "at least 2 samples, found 1"),
    ],
)
def test_malformed_csv_is_refused_with_the_line(tmp_path, text, match) -> None:
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(GroundMotionError, match=match):
        read_csv(path)


# ---------------------------------------------------------------- by name


def test_load_ground_by_name(tmp_path) -> None:
    assert load_ground("") is None
    assert load_ground("  ") is None
    synthetic = load_ground("synthetic", seed=5)
    np.testing.assert_array_equal(synthetic.accel, synthetic_record(seed=5).accel)
    with pytest.raises(GroundMotionError, match=r"'', 'synthetic', or a path to a \.AT2"):
        load_ground(str(tmp_path / "record.txt"))
    with pytest.raises(GroundMotionError, match="no such ground record"):
        load_ground(str(tmp_path / "absent.csv"))
    with pytest.raises(GroundMotionError, match="string"):
        load_ground(None)  # type: ignore[arg-type]


# ---------------------------------------------------------------- synthetic record


def test_synthetic_record_is_reproducible_from_its_seed() -> None:
    a = synthetic_record(seed=42)
    b = synthetic_record(seed=42)
    np.testing.assert_array_equal(a.accel, b.accel)
    assert a.name == "synthetic(seed=42)"
    c = synthetic_record(seed=43)
    assert not np.array_equal(a.accel, c.accel)
    # The defaults: 30 s at 100 samples/s, scaled to PGA 3 m/s², at rest at t = 0.
    assert a.times.size == 3000
    assert a.end == pytest.approx(30.0)
    assert a.pga == pytest.approx(3.0, rel=1e-15)
    assert a.accel[0] == 0.0


def test_synthetic_record_without_pga_keeps_the_s0_level() -> None:
    p = KanaiTajimi(pga=None, s0=0.04)
    base = synthetic_record(KanaiTajimi(pga=None, s0=0.01), seed=1)
    np.testing.assert_allclose(synthetic_record(p, seed=1).accel, 2.0 * base.accel, rtol=1e-12)


def test_synthetic_record_follows_the_envelope() -> None:
    # The rise (t/t1)²: the first 0.5 s are far quieter than the strong phase, and the decay
    # brings the tail down by exp(−0.25·18) ≈ 0.011 at 30 s.
    r = synthetic_record(seed=3)
    t = r.times
    rms = lambda lo, hi: float(np.sqrt(np.mean(r.accel[(t >= lo) & (t < hi)] ** 2)))  # noqa: E731
    strong = rms(2.0, 12.0)
    assert rms(0.0, 0.5) < 0.1 * strong
    assert rms(27.0, 30.0) < 0.05 * strong


def test_amin_ang_envelope_values() -> None:
    t = np.array([-1.0, 0.0, 1.0, 2.0, 7.0, 12.0, 16.0])
    e = amin_ang_envelope(t, rise=2.0, plateau_end=12.0, decay=0.25)
    np.testing.assert_allclose(e, [0.0, 0.0, 0.25, 1.0, 1.0, 1.0, math.exp(-1.0)], rtol=1e-15)
    np.testing.assert_array_equal(amin_ang_envelope(t[:3], 0.0, 0.0, 0.0), [0.0, 1.0, 1.0])


def test_kanai_tajimi_variance_is_the_integral_of_the_psd() -> None:
    # π·S0·ω_g·(1 + 4ζ_g²)/(2ζ_g) against a numerical integral of S over (−∞, ∞).
    for wg, zg, s0 in ((15.6, 0.6, 1e-2), (5.0, 0.2, 1.0), (30.0, 0.9, 3.0)):
        numeric = (
            2.0
            * scipy.integrate.quad(
                lambda w, wg=wg, zg=zg, s0=s0: float(kanai_tajimi_psd(w, wg, zg, s0)),
                0.0,
                math.inf,
                epsabs=0.0,
                epsrel=1e-12,
                limit=500,
            )[0]
        )
        assert kanai_tajimi_variance(wg, zg, s0) == pytest.approx(numeric, rel=1e-8)
    # S(0) = S0 (the filter passes the mean), and the peak is near ω_g for small ζ_g.
    assert kanai_tajimi_psd(0.0, 15.6, 0.6, 2.0) == pytest.approx(2.0, rel=1e-15)


@pytest.fixture(scope="module")
def stationary() -> tuple[KanaiTajimi, np.ndarray]:
    p = KanaiTajimi(pga=None, duration=4000.0, rise=0.0, plateau_end=4000.0, decay=0.0)
    return p, synthetic_record(p, seed=2024).accel


def test_stationary_synthetic_variance(stationary) -> None:
    p, a = stationary
    assert np.var(a) == pytest.approx(kanai_tajimi_variance(p.omega_g, p.zeta_g, p.s0), rel=0.04)
    assert abs(np.mean(a)) < 5.0 * math.sqrt(np.var(a) / 4e4)  # within 5 standard errors


def test_stationary_synthetic_spectrum_is_kanai_tajimi(stationary) -> None:
    p, a = stationary
    fs = 1.0 / p.dt
    f, est = scipy.signal.welch(a, fs=fs, nperseg=1024)
    # One-sided PSD per Hz of the sampled sequence: 4π·Σ_m S(2π(f + m·fs)) (S two-sided per
    # rad/s; the sum is the aliasing of exact sampling, truncated where its terms are 1e-7).
    m = np.arange(-2000, 2001)[:, None]
    ref = 4.0 * math.pi * kanai_tajimi_psd(2.0 * math.pi * (f + m * fs), p.omega_g, p.zeta_g, p.s0)
    ref = ref.sum(axis=0)
    for lo, hi in ((0.3, 1.0), (1.0, 2.0), (2.0, 3.0), (3.0, 5.0), (5.0, 10.0), (10.0, 40.0)):
        band = (f >= lo) & (f < hi)
        ratio = float(np.mean(est[band]) / np.mean(ref[band]))
        assert ratio == pytest.approx(1.0, abs=0.06), (lo, hi, ratio)
    # The shape the soil filter gives: a broad peak near ω_g/2π ≈ 2.5 Hz above the flat S0 floor.
    assert 1.5 < f[np.argmax(scipy.signal.savgol_filter(est, 31, 2))] < 3.5


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"omega_g": 0.0}, "omega_g"),
        ({"zeta_g": -0.1}, "zeta_g"),
        ({"s0": math.nan}, "s0"),
        ({"pga": 0.0}, "pga"),
        ({"dt": 0.0}, "dt"),
        ({"duration": -1.0}, "duration"),
        ({"rise": 5.0, "plateau_end": 4.0}, "plateau_end"),
        ({"decay": -1.0}, "decay"),
    ],
)
def test_bad_synthetic_parameter_names_it(kwargs, name) -> None:
    with pytest.raises(GroundMotionError, match=name):
        KanaiTajimi(**kwargs)


@pytest.mark.parametrize("seed", [-1, 1.5, True, "3"])
def test_bad_seed_is_refused(seed) -> None:
    with pytest.raises(GroundMotionError, match="seed"):
        synthetic_record(seed=seed)
