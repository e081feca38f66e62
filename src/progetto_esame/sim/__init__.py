"""The pybullet simulator: the world built from its file, the robot from its URDF, the
laser, the wheel encoders, the camera (rendered in a child process) and the QR markers."""
