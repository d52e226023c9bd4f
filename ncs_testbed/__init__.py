"""ncs_testbed: a ROS 2 testbed for networked control with time delay.

The theory (:mod:`ncs_testbed.margins`) is pure Python: the exact delay margin of a delayed loop
(:mod:`ncs_testbed.margins.direct_method`), its independent spectral cross-check
(:mod:`ncs_testbed.margins.spectral`), frequency-domain margins
(:mod:`ncs_testbed.margins.frequency`) and
rational delay approximations (:mod:`ncs_testbed.margins.approximations`).
"""

from __future__ import annotations

__version__ = "0.1.0"

__all__ = ["__version__"]
