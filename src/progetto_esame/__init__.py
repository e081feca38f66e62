"""progetto_esame: library of the differential-drive exploration robot.

Every module here is plain Python + numpy (pybullet for the simulator module) and
imports no rospy, so it can be unit-tested without a ROS master. The rospy
adapters live in :mod:`progetto_esame.nodes` and the executables in ``nodes/``.
"""
