"""Wheel odometry (exact arc / RK2 integration) and the nonlinear tracking law."""
