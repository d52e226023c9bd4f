# Default loop parameters in the standard ROS 2 parameters-file format (--params-file).
# The values are those of document 000 §4.1: the Ayasun motor under PI control.
dc_motor_sim:
  ros__parameters:
    motor: ayasun
pi_controller:
  ros__parameters:
    kp: 0.3
    ki: 1.0
