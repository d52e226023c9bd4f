# The 12 lab motors of document 003 (Table 3.1, constants from eqs. 3.18–3.26 at 220 V,
# alpha = 2.5: dc_motor_sim.presets) at three PI gain pairs, each point's onset observed in
# lockstep at h = 1 ms. The gains are in V per rad/s (Kp) and V per rad (Ki), as for the ayasun
# motor, but these motors are 1–2 kW machines whose gain k_M from volts to rad/s is about 0.4
# (ayasun's: 34): the paper's gains (Kp <= 0.9) give them delay margins of seconds and onset
# modes below 1 rad/s. Kp = 2, 5, 10 with Ki = 5·Kp, 4·Kp, 5·Kp put their delay margins between
# about 6 ms and 370 ms and the onset frequencies between about 5 and 120 rad/s.
#   ncs-testbed sweep --grid config/grids/lab_motors.yaml --no-pair --out results/lab_grid
description: the 12 lab motors of document 003 at three PI gain pairs
axes:
  motor: [lab-1, lab-2, lab-3, lab-4, lab-5, lab-6, lab-7, lab-8, lab-9, lab-10, lab-11, lab-12]
  gains:
    - {kp: 2.0, ki: 10.0}
    - {kp: 5.0, ki: 20.0}
    - {kp: 10.0, ki: 50.0}
fixed:
  sample_period: 0.001
  integrator: backward
