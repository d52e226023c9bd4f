"""Classical stability criteria of the delayed loop (pure: numpy and scipy, never rclpy).

- :mod:`~ncs_testbed.margins.criteria.hurwitz`: the Hurwitz determinants (document 003,
  eqs. 3.31–3.33), for the delay-free characteristic polynomial;
- :mod:`~ncs_testbed.margins.criteria.mikhailov`: the Mikhailov hodograph D(jω) (document 003,
  Figs. 3.8–3.11), for the delay-free characteristic polynomial;
- :mod:`~ncs_testbed.margins.criteria.nyquist`: the Nyquist criterion with the delay, its count
  of right-half-plane roots by the argument principle on P(s) + Q(s)e^{−sT};
- :mod:`~ncs_testbed.margins.criteria.bode`: gain, phase and delay margins with the exact delay
  phase, and under Padé and cascaded-lag approximations (document 002);
- :mod:`~ncs_testbed.margins.criteria.agreement`: all four on one loop, against the direct
  method of document 000.

Import the names from their submodules; the package itself loads none of them.
"""
