"""Diagnostic status names as ``diagnostic_updater`` forms them: ``<node name>: <task>`` (pure).

The node name is the bare name (``dc_motor_sim``, not ``/dc_motor_sim``); the node's fully
qualified name goes in the status's ``hardware_id``. Readers of recordings and of the live
``/diagnostics`` topic take the names of the default loop's statuses from here.
"""

from __future__ import annotations

__all__ = [
    "CONTROLLER",
    "FEEDBACK",
    "FEEDFORWARD",
    "LOOP_STATUSES",
    "MOTOR",
    "RECORDER",
    "STRUCTURE",
    "STRUCTURE_CONTROLLER",
    "TASKS",
    "field_name",
    "status_name",
]

TASKS = {
    "dc_motor_sim": "motor",
    "pi_controller": "controller",
    "delay_relay": "relay",
    "recorder": "recording",
    "shear_frame_sim": "structure",
    "structure_controller": "controller",
}
"""Executable → the task its one diagnostic status reports on."""


def status_name(node_name: str, task: str) -> str:
    """``<node name>: <task>``, the name ``diagnostic_updater`` gives a task's status."""
    return f"{node_name.rsplit('/', 1)[-1]}: {task}"


def field_name(status: str, key: str) -> str:
    """The column of ``key`` of status ``status`` in a loaded recording (``<status>/<key>``)."""
    return f"{status}/{key}"


MOTOR = status_name("dc_motor_sim", TASKS["dc_motor_sim"])
CONTROLLER = status_name("pi_controller", TASKS["pi_controller"])
FEEDBACK = status_name("feedback", TASKS["delay_relay"])
FEEDFORWARD = status_name("feedforward", TASKS["delay_relay"])
RECORDER = status_name("recorder", TASKS["recorder"])
STRUCTURE = status_name("shear_frame_sim", TASKS["shear_frame_sim"])
STRUCTURE_CONTROLLER = status_name("structure_controller", TASKS["structure_controller"])
LOOP_STATUSES = {
    "motor": MOTOR,
    "controller": CONTROLLER,
    "feedback": FEEDBACK,
    "feedforward": FEEDFORWARD,
}
"""The default loop's statuses by role."""
