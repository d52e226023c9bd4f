"""Document 003's load scenarios and the motor presets' default loop, as a run plays them (pure).

A scenario (§3.6 item 2) is a load torque switched on and off at times counted from the
set-point step; :class:`LoadScenario` checks it against the motor and the run's duration and
turns it into the ``load_torque`` steps the motor node takes. :func:`motor_defaults` gives the
gains and set-point a run uses when none are given: document 000's for ``ayasun``, from the
nameplate for a lab motor. This module never imports rclpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from dc_motor_sim.limits import preset_limits
from dc_motor_sim.load import LOAD_SCENARIOS, LoadSchedule, scenario
from dc_motor_sim.model import MotorParameterError
from dc_motor_sim.presets import MOTOR_PRESETS, SeparatelyExcitedMotor, get_lab_motor
from ncs_testbed.params_file import LOAD_SCENARIO_NAMES
from ncs_testbed.spec_error import SpecError

__all__ = ["LOAD_SCENARIO_NAMES", "LoadScenario", "lab_motor", "motor_defaults"]

# Default switching instants of load_in_steady_state, as fractions of the run's duration: the
# three steady states that document 003 §3.6 item 2.3 asks for (before, under and after the
# load) get a third of the run each.
_ON_FRACTION = 1.0 / 3.0
_OFF_FRACTION = 2.0 / 3.0


def lab_motor(motor: str) -> SeparatelyExcitedMotor | None:
    """The nameplate-derived lab motor of a preset name (``lab-N``), or None for ``ayasun``.

    The constants are those the motor node runs with (``get_motor``'s defaults: α = 2.5 and
    220 V, document 003 eqs. 3.18–3.26).
    """
    if motor not in MOTOR_PRESETS:
        raise SpecError(
            f"unknown motor preset {motor!r}; valid presets: {', '.join(MOTOR_PRESETS)}"
        )
    if not motor.startswith("lab-"):
        return None
    return get_lab_motor(int(motor.removeprefix("lab-")))


def motor_defaults(motor: str) -> dict[str, float]:
    """The run's default gains and set-point for a motor preset: ``kp``, ``ki``, ``setpoint``.

    ``ayasun``: document 000's worked example, §4.1 (Kp = 0.3 V·s/rad, Ki = 1.0 V/rad,
    a 10 rad/s step). Those gains are tuned for a motor with k = 34 (rad/s)/V; a lab motor of
    document 003 has k_M = 1/KΦ ≈ 0.4 (rad/s)/V (eq. 3.25), so with them its loop gain is 0.1
    and its integral time constant about 3 s. A lab motor gets instead, from its nameplate:

    - ``kp = KΦ`` (eq. 3.20), V·s/rad, so that Kp·k_M = 1: the proportional loop halves the
      open-loop speed drop under load, k_S·M_R/(1 + Kp·k_M) (eqs. 3.11, 3.26);
    - ``ki = Kp/T_M`` (eq. 3.24), V/rad: the PI zero at the mechanical corner 1/T_M;
    - ``setpoint = ω_load/2`` (eq. 3.18), rad/s: at the rated speed the rated load needs
      exactly U_load = KΦ·ω_load + I_load·R_AΣ (eq. 3.20), the default voltage limit, which
      would leave the controller no headroom to reject a load step; at half of it the steady
      command under the rated load is 57–63 % of U_load.

    For the 12 lab motors these give delay margins τ* = 58–180 ms, slowest closed-loop roots at
    -6.7 to -15.6 1/s with no delay, and an initial command Kp·setpoint = (U_load − I_load·R_AΣ)/2,
    below the voltage limit (``ncs_testbed.margins.direct_method``; tests check all twelve).
    """
    lab = lab_motor(motor)
    if lab is None:
        return {"kp": 0.3, "ki": 1.0, "setpoint": 10.0}
    kp = lab.k_phi
    return {"kp": kp, "ki": kp / lab.T_M, "setpoint": lab.omega_load / 2.0}


def _optional_number(name: str, value: object) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise SpecError(f"{name} must be a finite number, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class LoadScenario:
    """A load scenario of document 003 §3.6 item 2, as the run plays it.

    Parameters
    ----------
    name : str
        ``no_load`` (item 2.1), ``load_at_start`` (2.2) or ``load_in_steady_state`` (2.3), or
        the item number (``LOAD_SCENARIO_NAMES``).
    t_on : float or None
        Switch-on time of the load, s from the set-point step (the run's t = 0). Default: 0 for
        ``load_at_start``, 1/3 of the run's duration for ``load_in_steady_state``.
    t_off : float or None
        Switch-off time, s, after ``t_on`` and before the end of the run. Default: 2/3 of the
        duration for ``load_in_steady_state``; none for ``load_at_start`` (the load goes with
        the motor, at the end of the run, as item 2.2 has it).
    fraction : float or None
        The static load current as a fraction of the rated one, I_S = F·I_load, > 0; the torque
        is then M_R = KΦ·I_S (eq. 3.15, ``SeparatelyExcitedMotor.load_torque``). Default 1, the
        rated load I_S = I_load of item 2.
    torque : float or None
        The load torque while on, N·m, > 0, instead of ``fraction``. Required for ``ayasun``,
        which has no nameplate and so no I_load.

    The torque is positive: it opposes positive speed (``dc_motor_sim.load``).
    """

    name: str
    t_on: float | None = None
    t_off: float | None = None
    fraction: float | None = None
    torque: float | None = None

    @property
    def canonical(self) -> str:
        """The scenario's name in ``dc_motor_sim.load.LOAD_SCENARIOS`` (aliases resolved)."""
        if self.name not in LOAD_SCENARIO_NAMES:
            raise SpecError(
                f"unknown load scenario {self.name!r}; choose from {', '.join(LOAD_SCENARIO_NAMES)}"
            )
        return LOAD_SCENARIOS[(LOAD_SCENARIO_NAMES.index(self.name)) % len(LOAD_SCENARIOS)]

    def torque_on(self, motor: str) -> float:
        """The load torque while the load is on, N·m (0 for ``no_load``).

        Raises
        ------
        SpecError
            For ``ayasun`` without an explicit ``torque``, for both ``fraction`` and ``torque``,
            or for a value that is not a finite number > 0.
        """
        fraction = _optional_number("load fraction", self.fraction)
        torque = _optional_number("load torque", self.torque)
        if self.canonical == "no_load":
            return 0.0
        if fraction is not None and torque is not None:
            raise SpecError("give the load as a fraction of I_load or as a torque, not both")
        for label, value in (("load fraction I_S/I_load", fraction), ("load torque", torque)):
            if value is not None and value <= 0.0:
                raise SpecError(f"{label} must be > 0 (no_load is the scenario without load)")
        if torque is not None:
            return torque
        lab = lab_motor(motor)
        if lab is None:
            limit = preset_limits(motor).load_torque
            raise SpecError(
                f"motor {motor} has no rated load: document 000 gives its constants only, no "
                f"nameplate current I_load, so document 003's M_R = KΦ·I_load is undefined; give "
                f"the load torque in N·m (--load-torque, or 'torque' in the params file), "
                f"within ±{limit:.4g} N·m (2 × its stall torque, dc_motor_sim.limits)"
            )
        return lab.load_torque(lab.nameplate.i_load_a * (1.0 if fraction is None else fraction))

    def times(self, duration: float) -> tuple[float, float]:
        """(switch-on, switch-off) times, s from the step; ``inf`` for a load kept to the end.

        Raises
        ------
        SpecError
            If a time is not within the run of ``duration`` s, or is given for ``no_load``.
        """
        kind = self.canonical
        t_on = _optional_number("load switch-on time", self.t_on)
        t_off = _optional_number("load switch-off time", self.t_off)
        if kind == "no_load":
            given = (t_on, t_off, self.fraction, self.torque)
            if any(value is not None for value in given):
                raise SpecError(
                    "no_load has no load to switch: give no switch times, fraction or torque"
                )
            return (math.inf, math.inf)
        if kind == "load_at_start":
            if t_on not in (None, 0.0):
                raise SpecError(
                    f"load_at_start switches the load on with the motor, at 0 s; got a "
                    f"switch-on time of {t_on:g} s (use load_in_steady_state)"
                )
            t_on, t_off = 0.0, math.inf if t_off is None else t_off
        else:
            t_on = _ON_FRACTION * duration if t_on is None else t_on
            t_off = _OFF_FRACTION * duration if t_off is None else t_off
            if not 0.0 < t_on < duration:
                raise SpecError(
                    f"load switch-on time must be in (0, {duration:g}) s (after the start "
                    f"transient, within the run), got {t_on:g} s"
                )
        if t_off <= t_on:
            raise SpecError(
                f"load switch-off time must be after the switch-on time {t_on:g} s, got {t_off:g} s"
            )
        if math.isfinite(t_off) and t_off >= duration:
            raise SpecError(
                f"load switch-off time must be within the run (< {duration:g} s), got {t_off:g} s"
            )
        return (t_on, t_off)

    def schedule(self, motor: str, duration: float) -> LoadSchedule:
        """The load-torque steps the motor gets, times in s from the step (validated).

        Raises
        ------
        SpecError
            As :meth:`torque_on` and :meth:`times`, or for a torque beyond the motor's range
            (±2 × its stall torque, :mod:`dc_motor_sim.limits`).
        """
        torque = self.torque_on(motor)
        t_on, t_off = self.times(duration)
        if self.canonical == "no_load":
            return LoadSchedule(())
        limit = preset_limits(motor).load_torque
        if torque > limit:
            raise SpecError(
                f"load torque {torque:.6g} N·m is beyond motor {motor}'s range ±{limit:.6g} N·m "
                "(2 × its stall torque at the rated voltage, dc_motor_sim.limits)"
            )
        try:
            steps = scenario(self.canonical, torque, t_on, t_off)
            return LoadSchedule.from_flat(steps.to_flat(), limit)
        except MotorParameterError as exc:
            raise SpecError(f"load scenario {self.name}: {exc}") from None

    def describe(self, motor: str, duration: float) -> str:
        """One line: the scenario, its torque and its switching times."""
        kind = self.canonical
        if kind == "no_load":
            return "no_load (document 003 §3.6 item 2.1): no load torque"
        torque = self.torque_on(motor)
        t_on, t_off = self.times(duration)
        lab = lab_motor(motor)
        if self.torque is None and lab is not None:
            amps = torque / lab.k_phi
            share = amps / lab.nameplate.i_load_a
            what = f"M_R = {torque:.4g} N·m (I_S = {amps:.4g} A = {share:g} × I_load)"
        else:
            what = f"M_R = {torque:.4g} N·m"
        item = {"load_at_start": "2.2", "load_in_steady_state": "2.3"}[kind]
        off = f"off at {t_off:g} s" if math.isfinite(t_off) else "on to the end"
        return f"{kind} (document 003 §3.6 item {item}): {what}, on at {t_on:g} s, {off}"
