"""The time owner starts a run at the hello that makes it startable, not at its next tick.

In-process, with the owner's own node in a private context: hellos are handed to its progress
callback as the subscription would; what the start depends on beyond the hellos (matched
endpoints) is :meth:`start_problems`, replaced here so that the hello alone decides. A run that
cannot start (a topic with two writers) fails from the hello too, with the owner's reason.
"""

from __future__ import annotations

import pytest
import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from ncs_lockstep.owner import LockstepAbortError, LockstepClockNode
from ncs_lockstep.protocol import Hello, encode_hello


@pytest.fixture
def owner():
    ctx = Context()
    rclpy.init(context=ctx, signal_handler_options=SignalHandlerOptions.NO)
    node = LockstepClockNode(
        context=ctx, parameter_overrides=[Parameter("participants", value=["a"])]
    )
    yield node
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)


def _hello(ready: bool) -> object:
    return encode_hello(Hello("/a", ready, {"/out": (1, 2)}, ()))


def test_a_ready_hello_starts_the_run_once_nothing_else_is_missing(owner, monkeypatch):
    problems = [["grant matched 0/1"]]
    monkeypatch.setattr(owner, "start_problems", lambda: problems[0])
    owner._on_progress(_hello(True))
    assert not owner.started  # endpoints not matched yet: the hello alone does not start it
    problems[0] = []
    owner._on_progress(_hello(False))
    assert not owner.started  # a participant that is not ready never starts it
    owner._on_progress(_hello(True))
    assert owner.started
    assert owner.grant_ns > 0  # the first grant of the run went out with the start


def test_a_run_that_cannot_start_fails_from_the_hello(owner, monkeypatch):
    def two_writers() -> list[str]:
        raise LockstepAbortError("lockstep topic /out needs exactly one writer, has: /a, /b")

    monkeypatch.setattr(owner, "start_problems", two_writers)
    owner._on_progress(_hello(True))
    assert not owner.started
    assert owner.error is not None
    assert "exactly one writer" in owner.error
