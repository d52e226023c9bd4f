"""The theory of the delayed loop (pure: numpy and scipy, never rclpy).

- :mod:`~ncs_testbed.margins.quasipoly`: quasi-polynomials P(s) + Q(s)·e^{−sτ};
- :mod:`~ncs_testbed.margins.characteristic`: the characteristic equation of the motor loop;
- :mod:`~ncs_testbed.margins.direct_method`: the exact delay margin τ* (document 000);
- :mod:`~ncs_testbed.margins.spectral`: the independent spectral cross-check;
- :mod:`~ncs_testbed.margins.frequency`: phase margin over crossover frequency;
- :mod:`~ncs_testbed.margins.approximations`: Padé and cascaded-lag delay limits;
- :mod:`~ncs_testbed.margins.rational`: any rational plant and controller, the loop L(s)e^{−sT};
- :mod:`~ncs_testbed.margins.critical_gain`: the gain at the stability limit at a fixed delay;
- :mod:`~ncs_testbed.margins.criteria`: Hurwitz, Mikhailov, Nyquist and Bode with the delay;
- :mod:`~ncs_testbed.margins.sampled`: the sampled-data margin τ*_h of the loop as it runs;
- :mod:`~ncs_testbed.margins.table` and :mod:`~ncs_testbed.margins.paper`: document 000's
  table and its published values.
"""
