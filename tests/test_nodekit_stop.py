"""ncs_nodekit.stop, and a node runner that ends an idle node's spin when told to stop.

The runner's spin waits in ``spin_once`` steps; a :class:`Stop` set from another thread must
end the wait, not the step's timeout. Here the step is 60 s and the stop comes at 0.05 s: a
runner that waited for the timeout would not return within the 20 s the test allows.
"""

from __future__ import annotations

import threading

import rclpy
from rclpy.context import Context
from rclpy.signals import SignalHandlerOptions

from ncs_nodekit import main as nodekit_main
from ncs_nodekit.stop import Stop, on_first_signal


def test_set_calls_the_wakers_registered_and_not_the_removed_ones():
    calls: list[str] = []
    stop = Stop()
    stop.add_waker(lambda: calls.append("a"))
    remove_b = stop.add_waker(lambda: calls.append("b"))
    remove_b()
    remove_b()  # removing twice is harmless
    assert not stop.is_set()
    stop.set()
    assert stop.is_set()
    assert calls == ["a"]


def test_an_idle_node_stops_at_once_when_told(monkeypatch):
    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    monkeypatch.setattr(nodekit_main, "EventsExecutor", lambda: _executor(context))
    stop = Stop()
    result: list[int] = []

    def spin(node, executor, stop_event):
        nodekit_main.spin_until_stopped(node, executor, stop_event, timeout_s=60.0)

    def factory(**kwargs):
        return rclpy.create_node("idle", context=context, enable_rosout=False, **kwargs)

    def run() -> None:
        result.append(nodekit_main._run_once("idle", factory, (), spin, None, stop, {}))

    try:
        thread = threading.Thread(target=run, daemon=True)
        thread.start()
        threading.Timer(0.05, stop.set).start()
        thread.join(20.0)
        assert not thread.is_alive(), "the spin did not end when its stop was set"
        assert result == [0]
    finally:
        rclpy.try_shutdown(context=context)


def _executor(context: Context):
    from rclpy.experimental import EventsExecutor

    return EventsExecutor(context=context)


def test_a_signal_inside_the_first_ones_action_returns_at_once():
    # What a second signal does in the main thread: it runs the handler again while the first
    # call is inside Stop.set, which holds the Stop's lock (not re-entrant). Here a waker calls
    # the handler from inside set(); unguarded, that call waits for itself for ever.
    stop = Stop()
    calls = []
    handler = on_first_signal(lambda: (calls.append(1), stop.set()))
    stop.add_waker(handler)
    done = threading.Event()

    def first_signal() -> None:
        handler(15, None)
        done.set()

    threading.Thread(target=first_signal, daemon=True).start()
    assert done.wait(10.0), "the handler hung on the nested signal"
    assert stop.is_set()
    assert calls == [1]


def test_later_signals_do_nothing():
    calls = []
    handler = on_first_signal(lambda: calls.append(1))
    for _ in range(3):
        handler(2, None)
    assert calls == [1]
