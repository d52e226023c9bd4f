"""``python -m ncs_testbed``: the same as the ``ncs-testbed`` command."""

import sys

from ncs_testbed.cli import main

sys.exit(main())
