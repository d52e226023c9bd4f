"""The structure figures write small valid PNGs, the locus crossings are found, CSVs round-trip."""

import math

import matplotlib.image
import numpy as np
import pytest
from test_structure_fit import H, ex61, simulate

from ncs_testbed.experiments.structure_figures import (
    locus_crossings,
    plot_control_force,
    plot_root_locus,
    plot_storey_response,
    read_traces_csv,
    track_branches,
    write_traces_csv,
)
from ncs_testbed.margins.structure.gain_margin import gain_margin
from ncs_testbed.margins.structure.spectral import rightmost_roots

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
MAX_BYTES = 200_000


def check_png(path, returned):
    assert returned == path
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE
    assert 5_000 < len(data) < MAX_BYTES  # a drawn figure, not an empty canvas
    image = matplotlib.image.imread(path)
    assert image.ndim == 3
    assert 200 <= image.shape[0] <= 1500
    assert 200 <= image.shape[1] <= 1500
    # something was drawn: more than one colour
    assert np.unique(image.reshape(-1, image.shape[2]), axis=0).shape[0] > 10


def sim_runs():
    # Ex. 6.1 (document 001 Figs. 4 and 6) at μ = 0, 20 and 50, here excited by a ground pulse.
    lay = ex61()
    runs = []
    for mu in (0.0, 20.0, 50.0):
        t, x, _ = simulate(lay, mu, H, 3.0, v0=0.0, pulse=(1.0, 0.05))
        runs.append({"label": "Ex. 6.1", "mu": mu, "t": t, "x": x[:, 4]})
    return runs


def test_storey_response(tmp_path):
    out = tmp_path / "fig" / "storey5.png"
    check_png(out, plot_storey_response(out, sim_runs(), storey=5))


def test_control_force_with_and_without_the_incoming_force(tmp_path):
    t = np.arange(0.0, 2.0, H)
    u = -20.0 * np.exp(-0.5 * t) * np.sin(87.0 * t)
    incoming = np.where(t < 0.05, -1.0, 0.0)  # −m·a_g of a 1 m/s² pulse on a 1 kg storey
    both = tmp_path / "force.png"
    check_png(both, plot_control_force(both, t, u, incoming=incoming, label="μ = 20"))
    alone = tmp_path / "force_alone.png"
    check_png(alone, plot_control_force(alone, t, u))


def test_figures_refuse_bad_input(tmp_path):
    t = np.arange(0.0, 1.0, H)
    with pytest.raises(ValueError, match=r"\.png"):
        plot_control_force(tmp_path / "f.jpg", t, t)
    with pytest.raises(ValueError, match="one length"):
        plot_control_force(tmp_path / "f.png", t, t[:-1])
    with pytest.raises(ValueError, match="one length"):
        plot_control_force(tmp_path / "f.png", t, t, incoming=t[:10])
    with pytest.raises(ValueError, match="empty"):
        plot_storey_response(tmp_path / "s.png", [])
    with pytest.raises(ValueError, match="lacks"):
        plot_storey_response(tmp_path / "s.png", [{"label": "a", "t": t, "x": t}])
    with pytest.raises(ValueError, match="rows"):
        plot_root_locus(tmp_path / "l.png", [1.0, 2.0], np.zeros((3, 2), complex))
    with pytest.raises(ValueError, match="finite"):
        plot_root_locus(tmp_path / "l.png", [1.0], np.array([[np.nan + 0j]]))
    assert not list(tmp_path.iterdir())  # nothing written on refusal


def synthetic_locus(mu):
    """Two branches linear in μ: one crossing at μ = 40 (η = 87), one at 60 leaving the RHP."""
    up = (mu - 40.0) * 0.2 + 1j * (87.0 + 0.1 * (mu - 40.0))
    down = -(mu - 60.0) * 0.1 + 1j * 33.0
    deep = -5.0 + 1j * (10.0 + 0.0 * mu)
    return np.column_stack((up, np.conj(up), down, deep))


@pytest.mark.parametrize("gains", [12, 11])  # crossings between the gains; on two of them
def test_crossings_of_a_linear_locus_are_exact(gains):
    mu = np.linspace(0.0, 100.0, gains)
    found = locus_crossings(mu, synthetic_locus(mu))
    assert len(found) == 2  # the lower half plane's copy is not listed
    (m1, e1, d1), (m2, e2, d2) = found
    assert (m1, e1, d1) == (pytest.approx(40.0, abs=1e-12), pytest.approx(87.0, abs=1e-12), 1)
    assert (m2, e2, d2) == (pytest.approx(60.0, abs=1e-12), pytest.approx(33.0, abs=1e-12), -1)


def test_tracking_undoes_a_shuffle():
    mu = np.linspace(0.0, 100.0, 41)
    z = synthetic_locus(mu)
    rng = np.random.default_rng(5)
    shuffled = np.array([row[rng.permutation(row.size)] for row in z])
    tracked = track_branches(shuffled)
    # the first row fixes the column order; every branch then stays in its column
    order = [int(np.argmin(np.abs(tracked[0] - s))) for s in z[0]]
    np.testing.assert_array_equal(tracked[:, order], z)
    assert locus_crossings(mu, shuffled) == locus_crossings(mu, z, tracked=True)


def test_the_ex61_locus_crosses_at_the_gain_margin(tmp_path):
    # Document 001 Ex. 6.1 (Fig. 3) on the damped frame: the exact crossing μ* = 42.950 at
    # η = 89.694 rad/s. Between gains 1 apart the linear interpolation of Re s is off by the
    # curvature of the branch: observed 1.2e-5 relative in μ at spacing 0.5 (over 0–100), so
    # 1e-3 at spacing 1 is a safe bound that a wrong branch or a wrong sign would still miss.
    lay = ex61()
    gm = gain_margin(lay)
    mu = np.linspace(35.0, 50.0, 16)
    roots = np.array([rightmost_roots(lay, m, count=10) for m in mu])
    found = locus_crossings(mu, roots)
    first = found[0]
    assert first[0] == pytest.approx(gm.mu_star, rel=1e-3)
    assert first[1] == pytest.approx(gm.eta, rel=1e-3)
    assert first[2] == 1
    out = tmp_path / "locus.png"
    observed = [(42.9, 89.7)]
    check_png(out, plot_root_locus(out, mu, roots, observed=observed, title="Ex. 6.1"))
    zoom = tmp_path / "locus_zoom.png"
    check_png(zoom, plot_root_locus(zoom, mu, roots, xlim=(-2.0, 1.0)))


def test_traces_round_trip_exactly(tmp_path):
    runs = sim_runs()
    cols = {"t_s": runs[0]["t"], **{f"x5_mu{r['mu']:g}_m": r["x"] for r in runs}}
    odd = np.zeros(runs[0]["t"].size)
    odd[:5] = [math.nan, math.inf, -math.inf, 1e-310, -0.0]
    cols["odd_values"] = odd
    out = write_traces_csv(tmp_path / "csv" / "traces.csv", cols)
    assert out.stat().st_size > 0
    back = read_traces_csv(out)
    assert list(back) == list(cols)
    for name, values in cols.items():
        np.testing.assert_array_equal(back[name], values)  # bit for bit (NaN equal to NaN)
    assert math.copysign(1.0, back["odd_values"][4]) == -1.0  # -0.0 kept


def test_an_empty_trace_round_trips(tmp_path):
    out = write_traces_csv(tmp_path / "e.csv", {"t_s": [], "u_N": []})
    back = read_traces_csv(out)
    assert list(back) == ["t_s", "u_N"]
    assert back["t_s"].size == 0


def test_csv_refuses_bad_columns_and_files(tmp_path):
    with pytest.raises(ValueError, match="one length"):
        write_traces_csv(tmp_path / "a.csv", {"t": [1.0, 2.0], "x": [1.0]})
    with pytest.raises(ValueError, match="distinct non-empty"):
        write_traces_csv(tmp_path / "a.csv", {})
    with pytest.raises(ValueError, match="1-D"):
        write_traces_csv(tmp_path / "a.csv", {"t": np.zeros((2, 2))})
    bad = tmp_path / "bad.csv"
    bad.write_text("t,x\n1.0,2.0\n3.0\n", encoding="utf-8")
    with pytest.raises(ValueError, match="line 3 has 1 cells"):
        read_traces_csv(bad)
    bad.write_text("t,x\n1.0,abc\n", encoding="utf-8")
    with pytest.raises(ValueError, match="abc"):
        read_traces_csv(bad)
    bad.write_text("", encoding="utf-8")
    with pytest.raises(ValueError, match="no header"):
        read_traces_csv(bad)


def test_a_pole_leaving_the_axis_at_zero_gain_is_not_a_crossing():
    # An undamped frame's open-loop poles sit on the axis at μ = 0 (their real part is rounding,
    # ±1e-16): moving into either half plane as μ grows is eq. 26's small-gain behaviour. A
    # later crossing of the same branch is still found.
    mu = np.array([0.0, 1.0, 2.0, 3.0])
    left_then_right = np.array([[1e-16 + 10j], [-0.5 + 10j], [-0.1 + 10.1j], [0.3 + 10.2j]])
    found = locus_crossings(mu, left_then_right)
    assert len(found) == 1
    m, eta, direction = found[0]
    assert m == pytest.approx(2.25)
    assert direction == 1
    assert eta == pytest.approx(10.125)
