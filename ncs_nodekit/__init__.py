"""The one node shell that every node process of the testbed uses.

One concept per module: :mod:`~ncs_nodekit.main` runs a node process (signals, spinning, exit
codes); :mod:`~ncs_nodekit.table` (pure) describes parameters as a table;
:mod:`~ncs_nodekit.params` declares a table and the ``time_mode`` parameter;
:mod:`~ncs_nodekit.status_names` (pure) names diagnostic statuses;
:mod:`~ncs_nodekit.diagnostics` publishes them; :mod:`~ncs_nodekit.timers` replaces a timer;
:mod:`~ncs_nodekit.msgtypes` finds a message class by its ``pkg/msg/Type`` name;
:mod:`~ncs_nodekit.qos` holds the QoS both ends of a latched topic use;
:mod:`~ncs_nodekit.stamps` (pure) says which stamps a receiver trusts;
:mod:`~ncs_nodekit.cdr` (pure) checks serialized bytes against a message type, and
:mod:`~ncs_nodekit.inputs` subscribes through that check, counting what it drops;
:mod:`~ncs_nodekit.fast_joint_state` decodes the loop's messages in one pass, and
:mod:`~ncs_nodekit.encoders` (pure) serializes them in one call.

This file imports nothing, so that the pure modules can be imported without rclpy.
"""

__all__: list[str] = []
