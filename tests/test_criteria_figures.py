"""The criteria figures write small, valid PNGs and refuse what they cannot draw."""

import matplotlib.image
import pytest

from dc_motor_sim.presets import get_motor
from ncs_testbed.experiments.criteria_figures import (
    hurwitz_figure,
    mikhailov_figure,
    nyquist_figure,
)
from ncs_testbed.margins.criteria.hurwitz import hurwitz
from ncs_testbed.margins.criteria.mikhailov import mikhailov
from ncs_testbed.margins.criteria.nyquist import nyquist
from ncs_testbed.margins.rational import DelayedLoop, Rational, controller, motor_plant

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
MAX_BYTES = 300_000  # tens of kB each at 100 dpi; far more would mean a runaway drawing


def motor_loop(delay: float) -> DelayedLoop:
    return DelayedLoop(motor_plant(get_motor("ayasun")), controller(0.3, 1.0), delay, "motor PI")


def check_png(path, returned) -> None:
    assert returned == path
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE
    assert len(data) < MAX_BYTES
    image = matplotlib.image.imread(path)
    assert image.ndim == 3
    # A few inches at 100 dpi: a few hundred to about a thousand pixels per side.
    assert 200 <= image.shape[0] <= 1500
    assert 200 <= image.shape[1] <= 1500


@pytest.mark.parametrize("coefficients", [[0.1, 0.8, 1.2, 2.0], [0.1, 0.8, 1.2, 12.0]])
def test_hurwitz_figure(tmp_path, coefficients):
    path = tmp_path / "sub" / "hurwitz.png"
    check_png(path, hurwitz_figure(hurwitz(coefficients), path))


@pytest.mark.parametrize("coefficients", [[0.1, 0.8, 1.2, 2.0], [0.1, 0.8, 1.2, 12.0], [2, 3]])
def test_mikhailov_figure(tmp_path, coefficients):
    path = tmp_path / "mikhailov.png"
    check_png(path, mikhailov_figure(mikhailov(coefficients), path, omega_max=1000.0))
    default = tmp_path / "default.png"
    check_png(default, mikhailov_figure(mikhailov(coefficients), default))


@pytest.mark.parametrize("delay", [0.0, 0.03, 0.06])
def test_nyquist_figure(tmp_path, delay):
    loop = motor_loop(delay)
    path = tmp_path / f"nyquist_{delay}.png"
    check_png(path, nyquist_figure(loop, nyquist(loop), path))


def test_nyquist_figure_open_loop_unstable(tmp_path):
    loop = DelayedLoop(Rational.from_descending([1.0], [1.0, -1.0]), controller(2.0), 0.3)
    path = tmp_path / "unstable_plant.png"
    check_png(path, nyquist_figure(loop, nyquist(loop), path))


def test_bad_input_is_refused(tmp_path):
    h = hurwitz([1.0, 2.0, 3.0])
    m = mikhailov([1.0, 2.0, 3.0])
    loop = motor_loop(0.03)
    n = nyquist(loop)
    with pytest.raises(ValueError, match="PNG"):
        hurwitz_figure(h, tmp_path / "h.jpg")
    with pytest.raises(ValueError, match="PNG"):
        mikhailov_figure(m, tmp_path / "m.svg")
    with pytest.raises(ValueError, match="PNG"):
        nyquist_figure(loop, n, tmp_path / "n")
    with pytest.raises(ValueError, match="HurwitzResult"):
        hurwitz_figure(m, tmp_path / "h.png")
    with pytest.raises(ValueError, match="MikhailovResult"):
        mikhailov_figure(h, tmp_path / "m.png")
    with pytest.raises(ValueError, match="NyquistResult"):
        nyquist_figure(loop, h, tmp_path / "n.png")
    with pytest.raises(ValueError, match="DelayedLoop"):
        nyquist_figure("loop", n, tmp_path / "n.png")
    # A result of the same loop at another delay is another loop.
    with pytest.raises(ValueError, match="another loop"):
        nyquist_figure(loop.with_delay(0.04), n, tmp_path / "n.png")
    # Not applicable: a delayed loop has no Hurwitz determinants or Mikhailov path to draw.
    with pytest.raises(ValueError, match="nothing to draw"):
        hurwitz_figure(hurwitz(loop), tmp_path / "h.png")
    with pytest.raises(ValueError, match="nothing to draw"):
        mikhailov_figure(mikhailov(loop), tmp_path / "m.png")
    with pytest.raises(ValueError, match="omega_max"):
        mikhailov_figure(m, tmp_path / "m.png", omega_max=-1.0)
    assert not list(tmp_path.iterdir())  # nothing was written
