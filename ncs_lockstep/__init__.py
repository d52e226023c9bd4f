"""Lockstep (sim-time) mode: the protocol that lets the loop's nodes run deterministically.

The node packages (``dc_motor_sim``, ``pi_controller``, ``delay_relay``) and the recorder use
:class:`ncs_lockstep.participant.LockstepParticipant`; the time owner is
:mod:`ncs_lockstep.owner` (``ros2 run ncs_testbed lockstep_clock``). The design and the reasons
for it are in :mod:`ncs_lockstep.participant`.
"""
