"""Named layouts of the vectors that flow between the diagram's systems.

One typed contract (in the spirit of dairlib's OutputVector): every controller reads the
same estimate and the same command, by name, never by a magic index.
"""

from __future__ import annotations


class Layout:
    """An ordered list of signal names with their indices: ``LAYOUT.i["pitch"]``."""

    def __init__(self, *names: str):
        self.names = list(names)
        self.i = {name: k for k, name in enumerate(self.names)}
        if len(self.i) != len(self.names):
            raise ValueError(f"duplicate names in {names}")

    @property
    def size(self) -> int:
        return len(self.names)

    def __getitem__(self, name: str) -> int:
        return self.i[name]


SIDES = ("left", "right")

# The six motors, in the order the controllers and loggers use.
ACTUATORS = Layout(
    "left_hip", "right_hip", "left_knee", "right_knee", "left_wheel", "right_wheel"
)

# Joint encoders and motor-driver velocities, one per motor (ACTUATORS order).
JOINTS = Layout(
    *[f"{name}_angle" for name in ACTUATORS.names],
    *[f"{name}_rate" for name in ACTUATORS.names],
)

# IMU: gyro (rad/s) and accelerometer specific force (m/s^2), in the IMU frame.
IMU = Layout("gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z")
# Their (x, y, z) indices in IMU.
GYRO = tuple(IMU[f"gyro_{axis}"] for axis in "xyz")
ACCEL = tuple(IMU[f"accel_{axis}"] for axis in "xyz")

# A heading sensor's reading (rad, about world +z, wrapped to [-pi, pi)): the estimator's
# optional ``heading`` input (hardware/compass.py).
HEADING = Layout("heading")

# What the estimator knows. The first six are the paper's 2D state [gamma, theta, x, ...].
ESTIMATE = Layout(
    "pitch", "pendulum", "x", "pitch_rate", "pendulum_rate", "speed",
    "pendulum_left", "pendulum_right", "pendulum_rate_left", "pendulum_rate_right",
    "leg_length_left", "leg_length_right", "leg_rate_left", "leg_rate_right",
    "knee_left", "knee_right",
    "roll", "roll_rate", "yaw", "yaw_rate", "split", "split_rate",
)

# The scenario's reference signals. The last three are the modes' (control/modes.py):
# the scenario's requested mode (a MODES code, -1: none), the current mode (written by the
# command shaper; -1 without a mode manager) and the balance law's reset flag.
COMMAND = Layout(
    "speed", "yaw_rate", "leg_length", "leg_rate", "leg_accel", "pitch", "roll", "split",
    "split_rate", "speed_accel", "mode_request", "mode", "hold",
)
