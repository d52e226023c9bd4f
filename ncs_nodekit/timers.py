"""Replace a timer in one call: cancel, destroy, create (a period change at runtime)."""

from __future__ import annotations

from collections.abc import Callable

from rclpy.clock import Clock
from rclpy.node import Node
from rclpy.timer import Timer

__all__ = ["replace_timer"]


def replace_timer(
    node: Node,
    timer: Timer | None,
    period_s: float | None,
    callback: Callable[[], None],
    *,
    clock: Clock | None = None,
) -> Timer | None:
    """Cancel and destroy ``timer`` (if any) and create one with ``period_s`` (if given).

    Parameters
    ----------
    node : rclpy.node.Node
        The timers' node.
    timer : rclpy.timer.Timer or None
        The timer to remove.
    period_s : float or None
        The new period, s; None removes the timer only.
    callback : callable
        The new timer's callback.
    clock : rclpy.clock.Clock, optional
        The new timer's clock (default: the node's).

    Returns
    -------
    rclpy.timer.Timer or None
        The new timer, or None when ``period_s`` is None.
    """
    if timer is not None:
        timer.cancel()
        node.destroy_timer(timer)
    if period_s is None:
        return None
    return node.create_timer(float(period_s), callback, clock=clock)
