"""YAML grids: the product of their axes, their checks, the point keys and the runs' settings."""

from __future__ import annotations

from pathlib import Path

import pytest

from dc_motor_sim.presets import MOTOR_PRESETS
from ncs_testbed.experiments.grid import GridError, GridPoint, as_point, load_points
from ncs_testbed.experiments.runner import RunSettings
from ncs_testbed.spec import SpecError

LAB_GRID = Path(__file__).resolve().parents[1] / "config" / "grids" / "lab_motors.yaml"


def _grid(tmp_path: Path, text: str) -> str:
    f = tmp_path / "g.yaml"
    f.write_text(text)
    return str(f)


def test_axes_are_a_cartesian_product_with_zipped_and_fixed_values(tmp_path):
    spec = _grid(
        tmp_path,
        "axes:\n"
        "  motor: [ayasun, lab-3]\n"
        "  gains: [{kp: 0.3, ki: 1}, {kp: 0.5, ki: 2.0}]\n"
        "  seed: [0, 7]\n"
        "fixed: {delay_model: uniform, jitter: 0.001}\n",
    )
    points = load_points(spec)
    assert len(points) == 2 * 2 * 2
    first, last = points[0].as_dict(), points[-1].as_dict()
    # The first axis varies slowest; gains come first; integers become floats where a float
    # is meant (Ki: 1 → 1.0), a seed stays an integer.
    assert first == {"kp": 0.3, "ki": 1.0, "motor": "ayasun", "seed": 0,
                     "delay_model": "uniform", "jitter": 0.001}  # fmt: skip
    assert last == {"kp": 0.5, "ki": 2.0, "motor": "lab-3", "seed": 7,
                    "delay_model": "uniform", "jitter": 0.001}  # fmt: skip
    assert points[0].names[:2] == ("kp", "ki")
    assert isinstance(first["ki"], float)
    assert isinstance(first["seed"], int)
    assert len({p.key for p in points}) == len(points)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("axes: {kpp: [1]}\n", "axes.kpp: unknown parameter 'kpp'"),
        ("axes: {kp: []}\n", "axes.kp: the axis is empty"),
        ("axes: {kp: 0.3}\n", "axes.kp: an axis is a list"),
        ("axes: {kp: [0.3, .nan]}\n", "axes.kp[1]: kp must be in [0, 1000]"),
        ("axes: {kp: [0.3, nan]}\n", "axes.kp[1]: kp must be a number"),
        ("axes: {kp: [0.3, -1]}\n", "axes.kp[1]: kp must be in [0, 1000]"),
        ("axes: {kp: [true]}\n", "axes.kp[0]: kp must be a number"),
        ("axes: {motor: [lab-13]}\n", "axes.motor[0]: motor must be one of ayasun, lab-1"),
        ("axes: {delay_model: [pareto]}\n", "delay_model must be one of constant, uniform"),
        ("axes: {loss_p: [1.5]}\n", "axes.loss_p[0]: loss_p must be in [0, 1]"),
        ("axes: {seed: [0.5]}\n", "axes.seed[0]: seed must be an integer"),
        ("axes: {sample_period: [0]}\n", "sample_period must be in [5e-05, 1] s"),
        ("axes: {kp: [1]}\nfixed: {kp: 2}\n", "axes.kp: kp is already set in fixed.kp"),
        ("axes: {g: [{kp: 1, ki: 1}, {kp: 2}]}\n", "axes.g[1]: has ['kp'], the axis's first"),
        ("axes: {g: [3]}\n", "axes.g: unknown parameter 'g'"),
        ("axes: {g: [{kp: 1}, 3]}\n", "axes.g[1]: an entry of axis 'g'"),
        ("axes: {g: [{kpp: 1}]}\n", "axes.g[0].kpp: unknown parameter"),
        ("axes: {kp: [1, 1.0]}\n", "appears twice"),
        ("axes: {kp: [1]}\ngains: {}\n", "unknown key 'gains'"),
        ("axes: {}\n", "'axes' must be a non-empty mapping"),
        ("description: [1]\naxes: {kp: [1]}\n", "'description' must be a string"),
        ("[1, 2]\n", "a grid is a mapping"),
        ("axes: {kp: [1]\n", "not valid YAML"),
        ("axes: {layout: ['1:1:0.01']}\n", "structure layouts are not a sweep axis yet"),
        ("axes: {kp: [1]}\nfixed: {sensors: [a]}\n", "structure layouts are not a sweep axis"),
    ],
)
def test_a_bad_grid_is_refused_naming_the_file_and_the_key(tmp_path, text, message):
    spec = _grid(tmp_path, text)
    with pytest.raises(GridError) as info:
        load_points(spec)
    assert message in str(info.value)
    assert spec in str(info.value)


def test_a_point_the_loop_refuses_is_refused_before_any_run(tmp_path):
    # v_max above the lab motor's range: only the loop's own checks know the preset's limit.
    spec = _grid(tmp_path, "axes: {motor: [ayasun]}\nfixed: {v_max: 1e5}\n")
    with pytest.raises(GridError, match="v_max"):
        load_points(spec)
    with pytest.raises(GridError, match="not found"):
        load_points(str(tmp_path / "missing.yaml"))


def test_point_keys_are_stable_unique_and_back_compatible():
    gains = as_point((0.3, 1.0))
    assert gains.key == "kp0.3_ki1"  # the folder name of the gain grids, as before
    a = GridPoint((("kp", 0.3), ("ki", 1.0), ("motor", "lab-1")))
    b = GridPoint((("kp", 0.3), ("ki", 1.0), ("motor", "lab-1")))
    assert a.key == b.key
    assert a.key.startswith("kp0.3_ki1_motor-lab-1_")
    # Past the readable digits (:g keeps 6) the hash still tells the points apart.
    c = GridPoint((("kp", 0.3), ("ki", 1.0), ("jitter", 1.0000001e-3)))
    d = GridPoint((("kp", 0.3), ("ki", 1.0), ("jitter", 1.0000002e-3)))
    assert c.key.rsplit("_", 1)[0] == d.key.rsplit("_", 1)[0]
    assert c.key != d.key
    # A fixed key for a fixed parameter set, across processes and versions: the hash is of
    # the sorted parameters as JSON, not Python's salted hash().
    assert a.key == "kp0.3_ki1_motor-lab-1_" + a.key.rsplit("_", 1)[1]
    assert len(a.key.rsplit("_", 1)[1]) == 10


def test_settings_of_a_point_map_into_both_relays():
    point = GridPoint(
        (("kp", 0.5), ("ki", 2.0), ("motor", "lab-2"), ("sample_period", 5e-4),
         ("delay_model", "uniform"), ("jitter", 0.002), ("loss_model", "bernoulli"),
         ("loss_p", 0.1), ("seed", 3))
    )  # fmt: skip
    settings = point.settings(RunSettings())
    assert (settings.kp, settings.ki, settings.motor) == (0.5, 2.0, "lab-2")
    assert settings.rate_hz == pytest.approx(2000.0)
    spec = settings.spec(0.03, Path("r.mcap"))
    spec.validate()
    fb, ff = spec.feedback, spec.feedforward
    # The searched total is the relays' mean: each uniform on its share ± the jitter.
    assert (fb.delay_low, fb.delay_high) == pytest.approx((0.013, 0.017))
    assert spec.mean_delay() == pytest.approx(0.03, abs=1e-12)
    assert (fb.loss_model, ff.loss_model, fb.loss_p) == ("bernoulli", "bernoulli", 0.1)
    assert (fb.seed, ff.seed) == (6, 7)


def test_uniform_jitter_wider_than_the_share_keeps_the_mean():
    spec = RunSettings(delay_model="uniform", jitter=0.05).spec(0.02, Path("r.mcap"))
    spec.validate()
    assert spec.feedback.delay_low == 0.0
    assert spec.feedback.delay_high == pytest.approx(0.02)
    assert spec.mean_delay() == pytest.approx(0.02, abs=1e-12)


def test_normal_jitter_is_truncated_at_zero_around_the_share():
    spec = RunSettings(delay_model="normal", jitter=1e-3).spec(0.04, Path("r.mcap"))
    spec.validate()
    fb = spec.feedback
    assert (fb.delay_model, fb.delay_mean, fb.delay_std, fb.delay_min) == (
        "normal", pytest.approx(0.02), 1e-3, 0.0,
    )  # fmt: skip
    # 20 standard deviations above 0: the truncation moves the mean by nothing measurable.
    assert spec.mean_delay() == pytest.approx(0.04, rel=1e-12)


def test_the_default_settings_give_the_relays_as_before():
    spec = RunSettings().spec(0.0465, Path("r.mcap"))
    assert spec.feedback.delay_model == spec.feedforward.delay_model == "constant"
    assert (spec.feedback.seed, spec.feedforward.seed) == (0, 1)
    assert spec.feedback.loss_model == "none"


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        (RunSettings(delay_model="pareto"), "delay_model"),
        (RunSettings(jitter=float("nan")), "jitter"),
        (RunSettings(seed=2**30), "seed"),
    ],
)
def test_settings_the_relays_cannot_have_are_refused(settings, message):
    with pytest.raises(SpecError, match=message):
        settings.spec(0.03, Path("r.mcap")).validate()


def test_the_lab_grid_is_the_12_lab_motors_at_three_gain_pairs():
    points = load_points(str(LAB_GRID))
    assert len(points) == 36
    motors = {p.as_dict()["motor"] for p in points}
    assert motors == {m for m in MOTOR_PRESETS if m.startswith("lab-")}
    assert len(motors) == 12
    assert {(p.as_dict()["kp"], p.as_dict()["ki"]) for p in points} == {
        (2.0, 10.0), (5.0, 20.0), (10.0, 50.0),
    }  # fmt: skip
