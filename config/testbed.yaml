# Default loop parameters in the standard ROS 2 parameters-file format (--params-file).
# The values are those of document 000 §4.1: the Ayasun motor under PI control.
dc_motor_sim:
  ros__parameters:
    motor: ayasun
pi_controller:
  ros__parameters:
    kp: 0.3
    ki: 1.0
# Document 003's load scenarios (§3.6 item 2) for ncs-testbed run and the launch file, which turn
# this section into the motor's load_torque (no node reads it; see docs/nodes.md):
# load_scenario:
#   ros__parameters:
#     scenario: load_in_steady_state  # no_load, load_at_start, load_in_steady_state, '2.1'-'2.3'
#     t_on: 1.0                       # s from the set-point step (default 1/3 of the duration)
#     t_off: 2.0                      # s (default 2/3 of the duration)
#     fraction: 1.0                   # I_S / I_load of a lab motor (default 1: the rated load)
#     # torque: 0.05                  # N·m instead of fraction; the ayasun motor needs it
