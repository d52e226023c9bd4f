"""How a node's executable ends its process once the node is down.

By the time a node's ``main`` returns, the node is destroyed (with it, rmw_fastrtps deletes
the process's DDS participant), its files are closed, and rclpy is shut down, which finalizes
its logging and so flushes the ROS log file. What an ordinary interpreter exit does after that
is the teardown of every module and of the middleware's static objects: 0.15–0.2 s of wall
time per process, measured on a 2-core host (against 0.01 s without it), and every run of the
loop pays it as the end of its run. :func:`exit_process` ends the process without it.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import sys
from typing import NoReturn

__all__ = ["exit_process"]


def exit_process(code: int) -> NoReturn:
    """Run the exit handlers, flush the standard streams, and end the process with ``code``.

    Only for an executable's last statement (``exit_process(main())``): the threads still
    running are stopped where they are, and the interpreter's modules are not torn down.
    """
    # What an interpreter exit runs first (logging flushes its handlers there); CPython has no
    # public name for it.
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(code)
