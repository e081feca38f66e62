"""What every subsystem shares: planar geometry (one angle convention), the parameter
policy, the world file, the robot's URDF dimensions and map_server's map files."""
