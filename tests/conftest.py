"""Shared test configuration.

Hypothesis: under CI (CI=true) the examples are derandomised, so that a red CI run can be
reproduced exactly; locally each run draws new examples, which keeps finding new cases.
``NCS_HYPOTHESIS_EXAMPLES`` raises the example count for a longer local soak.
"""

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, print_blob=True)
settings.register_profile("dev", print_blob=True)
settings.load_profile("ci" if os.environ.get("CI") else "dev")
