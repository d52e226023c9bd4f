"""Each figure function writes a small, valid PNG and refuses mismatched data."""

import math

import matplotlib.image
import numpy as np
import pytest

from ncs_testbed.experiments.figures import (
    plot_margin_table,
    plot_quality,
    plot_sigma,
    plot_three_delays,
)
from ncs_testbed.experiments.response import step_quality

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
MAX_BYTES = 200_000

KP = [0.1, 0.3, 0.5]
KI = [0.5, 1.0, 1.5, 2.0]


def margins() -> np.ndarray:
    # A 3 × 4 grid of plausible delay margins, s (decreasing in Kp and Ki, as in document 000).
    kp, ki = np.meshgrid(KP, KI, indexing="ij")
    return 0.015 / kp / (1.0 + 0.3 * ki)


def check_png(path, returned) -> np.ndarray:
    assert returned == path
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE
    assert len(data) < MAX_BYTES
    image = matplotlib.image.imread(path)
    # RGBA at 100 dpi of figures a few inches wide: a few hundred to ~1000 pixels per side.
    assert image.ndim == 3
    assert image.shape[2] in (3, 4)
    assert 200 <= image.shape[0] <= 1500
    assert 200 <= image.shape[1] <= 1500
    return image


def runs() -> list[dict]:
    t = np.arange(0.0, 4.0, 1e-3)
    return [
        {"label": label, "delay": d, "t": t, "speed": 10.0 * (1.0 - np.exp(s * t) * np.cos(8 * t))}
        for label, d, s in (("below", 0.046, -0.3), ("near", 0.04726, 0.0), ("above", 0.048, 0.2))
    ]


def qualities():
    t = np.arange(0.0, 4.0, 1e-3)
    growth = (-3.0, -1.5, 0.0, 0.3)  # 1/s: two settled runs, a marginal and an unstable one
    return [0.044, 0.046, 0.047, 0.048], [
        step_quality(t, 10.0 * (1.0 - np.exp(s * t) * np.cos(8 * t)), reference=10.0)
        for s in growth
    ]


def test_margin_table_png(tmp_path):
    star = margins()
    observed = np.full_like(star, np.nan)
    observed[1, 1] = 1.005 * star[1, 1]
    path = tmp_path / "margins.png"
    check_png(path, plot_margin_table(path, KP, KI, star, 0.97 * star, observed, title="τ*"))


@pytest.mark.parametrize(
    "observed",
    [
        pytest.param(None, id="none"),
        pytest.param(np.full((3, 4), np.nan), id="all-nan"),
    ],
)
def test_margin_table_tolerates_missing_data(tmp_path, observed):
    star = margins()
    star[0, 0] = np.inf  # e.g. delay-independent stability: left out, not an error
    path = tmp_path / "sub" / "margins.png"  # the parent folder is created
    check_png(path, plot_margin_table(path, KP, KI, star, None, observed))


@pytest.mark.parametrize("which", ["tau_star", "tau_star_sampled", "tau_observed"])
def test_margin_table_shape_mismatch(tmp_path, which):
    args = {"tau_star": margins(), "tau_star_sampled": margins(), "tau_observed": margins()}
    args[which] = args[which][:, :-1]
    with pytest.raises(ValueError, match=which):
        plot_margin_table(tmp_path / "m.png", KP, KI, **args)
    assert not (tmp_path / "m.png").exists()


def test_margin_table_empty_gains(tmp_path):
    with pytest.raises(ValueError, match="kp_values"):
        plot_margin_table(tmp_path / "m.png", [], KI, np.empty((0, 4)), None, None)


def test_three_delays_png(tmp_path):
    path = tmp_path / "three.png"
    image = check_png(path, plot_three_delays(path, runs()))
    assert image.shape[0] > image.shape[1]  # one row per run: taller than wide


def test_three_delays_bad_runs(tmp_path):
    bad = runs()
    bad[1]["speed"] = bad[1]["speed"][:-1]
    with pytest.raises(ValueError, match="run 1"):
        plot_three_delays(tmp_path / "r.png", bad)
    with pytest.raises(ValueError, match="empty"):
        plot_three_delays(tmp_path / "r.png", [])
    with pytest.raises(ValueError, match="lacks"):
        plot_three_delays(tmp_path / "r.png", [{"label": "x", "t": [0.0], "speed": [0.0]}])


def test_sigma_png(tmp_path):
    delays = np.linspace(0.044, 0.050, 7)
    sigmas = 30.0 * (delays - 0.04726)
    sigmas[2] = np.nan  # a run whose mode could not be fitted: a gap
    path = tmp_path / "sigma.png"
    out = plot_sigma(
        path, delays, sigmas, tau_observed=0.04726, tau_star=0.04713, tau_star_sampled=0.0465
    )
    check_png(path, out)
    # No onset observed and no sampled margin: those lines are left out.
    path2 = tmp_path / "sigma2.png"
    out2 = plot_sigma(
        path2, delays, sigmas, tau_observed=math.nan, tau_star=0.04713, tau_star_sampled=None
    )
    check_png(path2, out2)


def test_sigma_mismatch(tmp_path):
    with pytest.raises(ValueError, match="differ"):
        plot_sigma(
            tmp_path / "s.png",
            [0.04, 0.05],
            [0.1],
            tau_observed=0.04,
            tau_star=0.04,
            tau_star_sampled=None,
        )


def test_quality_png_with_unstable_runs(tmp_path):
    delays, qs = qualities()
    # The unstable run has an infinite settling time and a NaN error: drawn as gaps.
    assert not qs[-1].settled
    assert math.isinf(qs[-1].settling_time)
    path = tmp_path / "quality.png"
    check_png(path, plot_quality(path, delays, qs, tau_star=0.04713))


def test_quality_mismatch(tmp_path):
    delays, qs = qualities()
    with pytest.raises(ValueError, match="differ"):
        plot_quality(tmp_path / "q.png", delays[:-1], qs, tau_star=0.04713)
    with pytest.raises(TypeError, match="StepQuality"):
        plot_quality(tmp_path / "q.png", delays, [*qs[:-1], {}], tau_star=0.04713)


def test_only_png_paths(tmp_path):
    with pytest.raises(ValueError, match=r"\.png"):
        plot_three_delays(tmp_path / "r.svg", runs())
