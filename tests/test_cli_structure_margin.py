"""``ncs-testbed margin --system structure`` in-process: its JSON keys, document 001's values."""

from __future__ import annotations

import json

import pytest

from ncs_testbed.cli import main


def margin(capsys, *argv: str) -> dict:
    assert main(["margin", "--system", "structure", *argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_the_json_has_every_documented_key(capsys):
    out = margin(capsys, "--actuator", "4", "--sensor", "4:1:0.018", "--K1", "1", "--mu", "20",
                 "--sample-period", "0.001")  # fmt: skip
    for key in ("frequencies", "gain_margin", "gain_margin_sampled", "paper_bound",
                "small_gain", "unstable_roots", "delay_margin_scaled",
                "delay_margin_scaled_sampled"):  # fmt: skip
        assert key in out, key
    assert set(out["gain_margin"]) >= {"mu", "eta"}
    # Document 001 §6 Table: the natural frequencies of the 5-storey frame, rad/s.
    assert out["frequencies"] == pytest.approx(
        [11.3852, 33.2332, 52.3889, 67.3003, 76.7594], abs=5e-5
    )
    assert out["periods"] == pytest.approx([0.552, 0.189, 0.120, 0.093, 0.082], abs=5e-4)
    assert out["small_gain"]["equation"] == "60"  # the damped frame's form of eq. 26
    # The sampled margin lies below the continuous one (sampling adds about h/2 of delay).
    assert 0 < out["gain_margin_sampled"]["mu_star"] < out["gain_margin"]["mu"]


def test_example_6_1_undamped_bound_is_eq_33_at_the_published_crossing(capsys):
    # Document 001 Ex. 6.1, Fig. 3: T4 = 0.018 s, the bound μ < 37.9 at η = 87.27 rad/s
    # (eqs. 33, 41), which is the exact margin of the undamped frame.
    out = margin(capsys, "--undamped", "--actuator", "4", "--sensor", "4:1:0.018")
    assert out["gain_margin"]["mu"] == pytest.approx(37.9, abs=0.05)
    assert out["gain_margin"]["eta"] == pytest.approx(87.27, abs=0.005)
    bound = out["paper_bound"]
    assert "eq. 33" in bound["label"]
    assert bound["mu"] == pytest.approx(out["gain_margin"]["mu"], rel=1e-9)


def test_example_6_1_at_0_025_s_is_unstable_for_every_gain(capsys):
    # Document 001 Ex. 6.1, Fig. 2: T4 = 0.025 s, unstable for every μ > 0 (undamped).
    out = margin(capsys, "--undamped", "--sensor", "4:1:0.025", "--mu", "1")
    assert out["gain_margin"]["mu"] == 0
    assert out["gain_margin"]["small_gain_unstable"] is True
    assert out["small_gain"]["stable_for_small_mu"] is False
    assert out["unstable_roots"] > 0


@pytest.mark.parametrize(
    ("sensor", "stable_mu", "unstable_mu"),
    [
        ("4:1:0.018", 20, 50),  # document 001 Ex. 6.1, Figs. 4-6: μ = 20 stable, 50 unstable
        ("5:1:0.04", 10, 42),  # document 001 Ex. 6.2, Figs. 10-12: μ = 10 stable, 42 unstable
    ],
)
def test_the_simulated_gains_of_the_paper_are_stable_and_unstable(
    capsys, sensor, stable_mu, unstable_mu
):
    # Damped frame, as simulated in the paper; both counts are confirmed by collocation.
    for mu, stable in ((stable_mu, True), (unstable_mu, False)):
        out = margin(capsys, "--actuator", "4", "--sensor", sensor, "--mu", str(mu))
        assert (out["unstable_roots"] == 0) is stable, mu
        assert out["unstable_roots_collocation"] == out["unstable_roots"]


def test_a_bad_layout_exits_2_with_its_reason(capsys):
    assert main(["margin", "--system", "structure", "--sensor", "9:1:0"]) == 2
    assert "sensor 1 storey 9 is not a storey" in capsys.readouterr().err


def test_the_root_locus_is_drawn_from_the_exact_roots(capsys, tmp_path):
    # Document 001 Fig. 13's layout, undamped: its first crossing is the exact μ* (25.003).
    png = tmp_path / "locus.png"
    fig13 = ["--sensor", "2:1:0.025", "--sensor", "4:-1:0.0835", "--sensor", "5:1:0.055"]
    out = margin(capsys, "--undamped", "--actuator", "3", *fig13, "--root-locus", str(png))
    assert out["root_locus_file"] == str(png)
    assert png.stat().st_size > 10_000
    assert out["gain_margin"]["mu"] == pytest.approx(25.003, abs=5e-4)
    assert out["paper_bound"] is None  # no closed form covers three delayed sensors
