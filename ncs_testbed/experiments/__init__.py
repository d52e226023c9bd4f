"""Experiments on the running loop: the dominant mode of a run, the observed onset, the gain sweep.

Pure Python (numpy, scipy, matplotlib); nothing here imports rclpy except through
:mod:`ncs_testbed.ros`.
"""
