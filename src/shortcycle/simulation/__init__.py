"""Simulation: the MuJoCo model of the robot built from its URDF at run time."""
