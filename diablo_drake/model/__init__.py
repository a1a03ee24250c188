"""Robot models: the 2D design model (planar.py), leg kinematics (kinematics.py) and the 3D
multibody robot (robot.py)."""
