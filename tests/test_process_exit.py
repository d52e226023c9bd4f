"""``exit_process``: the exit code, the exit handlers and the buffered output survive."""

from __future__ import annotations

import subprocess
import sys

_CHILD = """
import atexit, sys
from ncs_nodekit.process_exit import exit_process
atexit.register(lambda: print("handler ran", file=sys.stderr))
sys.stdout.write("buffered, no newline")
exit_process(3)
print("never")
"""


def test_exit_process_keeps_the_code_the_handlers_and_the_buffered_output():
    # A pipe, not a terminal: stdout is block-buffered, so only the flush writes the text.
    done = subprocess.run(
        [sys.executable, "-c", _CHILD], capture_output=True, text=True, timeout=60, check=False
    )
    assert done.returncode == 3
    assert done.stdout == "buffered, no newline"
    assert "handler ran" in done.stderr
