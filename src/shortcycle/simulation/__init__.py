"""Simulation: the MuJoCo model of the robot built from its URDF at run time.

Importing this package checks ``MUJOCO_GL`` first (:mod:`.environment`), so that
no module of it imports MuJoCo with a value MuJoCo refuses.
"""

from shortcycle.simulation.environment import check_mujoco_gl

check_mujoco_gl()
