"""Wall mode's load switching: document 003's load steps set through the motor's parameters.

Imported only by a wall-clock run, which joins DDS; a lockstep run gives the motor its whole
schedule as a parameter instead (:meth:`ncs_testbed.spec.LoopSpec.nodes`).
"""

from __future__ import annotations

import math
import time
from typing import Any

from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter

from dc_motor_sim.load import LoadSchedule
from ncs_testbed.spec import LoopSpec

__all__ = ["LoadSwitch"]


class LoadSwitch:
    """Wall mode: the load switched at its instants after the step, by the motor's service.

    The motor's ``load_torque`` times count from its own start, which comes before the step by
    the loop's discovery, an unknown time. So each switch sets ``load_torque = [0.0, T]``, a
    step at the motor's start, already past, which the motor applies at once. The instant kept
    is that of the acknowledgement: one DDS hop after the motor applied the switch.
    """

    def __init__(self, mon: Any, spec: LoopSpec) -> None:
        self._mon = mon
        self.pending = [] if spec.lockstep else list(spec.load_schedule().steps)
        self._applied: list[tuple[float, float]] = []
        self._client = None
        if self.pending:
            self._client = mon.node.create_client(
                SetParameters, f"{spec.ns}/dc_motor_sim/set_parameters"
            )

    def ready(self, timeout_s: float) -> bool:
        """Whether the motor's parameter service answers (True when nothing is to switch)."""
        return self._client is None or self._mon.spin_until(
            self._client.service_is_ready, timeout_s
        )

    def next_in(self, start_ns: int) -> float:
        """Seconds until the next switch (inf when none is left)."""
        if not self.pending:
            return math.inf
        return max(self.pending[0][0] - (time.time_ns() - start_ns) * 1e-9, 0.0)

    def switch_due(self, start_ns: int) -> None:
        """Apply every switch that is due (RuntimeError if the motor refuses or is silent)."""
        while self.pending and self.next_in(start_ns) <= 0.0:
            _, torque = self.pending.pop(0)
            request = SetParameters.Request()
            value = Parameter("load_torque", Parameter.Type.DOUBLE_ARRAY, [0.0, float(torque)])
            request.parameters = [value.to_parameter_msg()]
            future = self._client.call_async(request)
            if not self._mon.spin_until(future.done, 5.0):
                raise RuntimeError("the motor did not answer the load switch within 5 s")
            (result,) = future.result().results
            if not result.successful:
                raise RuntimeError(f"the motor refused the load switch: {result.reason}")
            at = (time.time_ns() - start_ns) * 1e-9
            # Strictly increasing, as a schedule must be, even for two switches in one tick.
            if self._applied and at <= self._applied[-1][0]:
                at = math.nextafter(self._applied[-1][0], math.inf)
            self._applied.append((at, float(torque)))

    def applied(self) -> LoadSchedule:
        """The switches as made, s from the step, N·m."""
        return LoadSchedule(tuple(self._applied))
