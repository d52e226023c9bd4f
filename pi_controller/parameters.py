"""The ``pi_controller`` node's parameter table (pure: no rclpy).

``trigger`` says when the law runs (``event``: once per measurement; ``period``: on a timer).
``mode`` is its former name, kept for one release as a deprecated alias: setting it logs a
warning and sets ``trigger`` (and ``mode`` reads back empty). The node declares ``time_mode``
besides (:data:`ncs_nodekit.table.TIME_MODE`).
"""

from __future__ import annotations

import math

from ncs_nodekit.table import Param
from pi_controller.law import INTEGRATORS

__all__ = ["GAIN_RANGE", "PARAMETERS", "TRIGGERS"]

TRIGGERS = ("event", "period")
"""When the law runs: once per measurement, or every ``period`` s."""
GAIN_RANGE = (0.0, 1000.0)
"""The range of ``kp`` and ``ki``."""

PARAMETERS = (
    Param("kp", 0.3, "proportional gain, V per rad/s", GAIN_RANGE),
    Param("ki", 1.0, "integral gain, V per rad (1/s times Kp units)", GAIN_RANGE),
    Param("integrator", "backward", f"discrete PI form: one of {', '.join(INTEGRATORS)}"),
    Param("setpoint", 0.0, "speed reference, rad/s"),
    Param("u_min", -math.inf, "lower output limit, V"),
    Param("u_max", math.inf, "upper output limit, V"),
    Param("trigger", "event", "event (per measurement) or period"),
    Param("mode", "", "deprecated alias of trigger (empty: not used)"),
    Param("period", 0.001, "controller period with trigger period, s", (1e-5, 10.0)),
    Param("diagnostics_period", 1.0, "diagnostics publication period, s", (0.01, 3600.0)),
)
