"""The antisymmetric (yaw-split) design model, taken from the 3D plant, and the design of
the split-angle PD and the yaw LQR on it.

The paper's balance model is the robot's symmetric motion. Its antisymmetric motion, head
yaw psi and half the split angle a = (theta_r - theta_l) / 2, is a second wheeled inverted
pendulum: each leg carries half the head, so a has the same gravity stiffness as the
symmetric pendulum (open-loop unstable), and the yaw controller's differential wheel
torque drives it harder than it yaws the robot (the paper: steering "drives the robot's
legs in the opposite direction, leading to a split"). So the two are designed together:

* linearised about standing, ``M q'' + K q = B u`` with ``q = [psi, a]`` and
  ``u = [dtau, Delta]`` (the yaw controller's differential wheel torque, the split
  controller's rod torque); M = V' M_plant V and B = V' B_plant U for the plant's own mass
  and actuation matrices, V the plant velocities of unit psi' and a' (the wheels rolling
  without slip about the axle midpoint), U the mixer's map of the two inputs to the six
  motors; K = diag(0, b) with b the 2D model's rod gravity stiffness (each leg half of it);
* the split PD by pole placement on a with psi free (``omega``, ``zeta``);
* the yaw LQR (discrete, at the controller period) on the 4-state model with that PD in
  the loop; its state includes the split because the wheels' differential torque moves it.
"""

from __future__ import annotations

import bisect
import dataclasses as dc
import functools
import math

import numpy as np

from diablo_drake.control.design import discretize_zoh, dlqr
from diablo_drake.control.mixer import motor_map, preset_route
from diablo_drake.model import planar
from diablo_drake.signals import ESTIMATE
from diablo_drake.systems import value_of


@dc.dataclass(frozen=True)
class AntisymmetricModel:
    leg_length_m: float
    M: np.ndarray  # 2x2, q = [psi, a]
    K: np.ndarray  # 2x2
    B: np.ndarray  # 2x2, u = [dtau, Delta]

    def state_space(self, split_kp: float = 0.0, split_kd: float = 0.0):
        """(A, B_dtau) of x = [psi, a, psi', a'] with Delta = -kp s - kd s' closed
        (s = 2a the split angle)."""
        M_inv = np.linalg.inv(self.M)
        stiffness = self.K + np.outer(self.B[:, 1], [0.0, 2.0 * split_kp])
        damping = np.outer(self.B[:, 1], [0.0, 2.0 * split_kd])
        A = np.block([[np.zeros((2, 2)), np.eye(2)], [-M_inv @ stiffness, -M_inv @ damping]])
        B = np.concatenate([np.zeros(2), M_inv @ self.B[:, 0]])[:, None]
        return A, B


@functools.lru_cache(maxsize=16)
def antisymmetric_model(leg_length_m: float = 0.2) -> AntisymmetricModel:
    from diablo_drake.model import lumped, robot

    _, plant, _, handles, root = lumped._plant()
    context = plant.GetMyMutableContextFromRoot(root)
    p = planar.lumped_parameters(leg_length_m)
    trim = planar.trim(p)
    robot.standing_state(plant, context, handles, leg_length_m=leg_length_m,
                         pendulum_rad=float(trim.q[1]))
    R, L, theta = p.R, p.L, float(trim.q[1])

    wheels = {s: plant.EvalBodyPoseInWorld(context, handles.leg(s).wheel_link).translation()
              for s in robot.SIDES}
    axle_mid = 0.5 * (wheels["left"] + wheels["right"])
    head = plant.EvalBodyPoseInWorld(context, handles.head).translation()
    base = handles.base_joint
    V = np.zeros((plant.num_velocities(), 2))
    # psi' = 1: the whole robot turns about the vertical through the axle midpoint.
    V[base.velocity_start() + 2, 0] = 1.0  # angular velocity about world z
    V[base.velocity_start() + 3: base.velocity_start() + 6, 0] = np.cross(
        [0.0, 0.0, 1.0], head - axle_mid)
    for side in robot.SIDES:
        forward = np.cross([0.0, 0.0, 1.0], wheels[side] - axle_mid)[0]
        V[handles.leg(side).wheel.velocity_start(), 0] = forward / R
    # a' = 1: rods turn +1 (right) and -1 (left) about the hips; wheels roll with them.
    for side, sign in (("right", 1.0), ("left", -1.0)):
        leg = handles.leg(side)
        V[leg.hip.velocity_start(), 1] = sign
        V[leg.wheel.velocity_start(), 1] = sign * (-L * math.cos(theta) / R - 1.0)

    M_plant = plant.CalcMassMatrix(context)
    B_plant = plant.MakeActuationMatrix()
    # The mixer's map of [dtau, Delta] to the six motors, in plant actuator order: what the
    # yaw and split controllers declare they drive (their presets; neither drives a leg
    # force, so the knee does not enter).
    to_plant = robot.actuation_matrix(plant, handles)
    estimate = np.zeros(ESTIMATE.size)
    U = np.column_stack([motor_map(preset_route(name), estimate, p.L)
                         for name in ("wheel_torque_delta", "rod_torque_delta")])
    _, b, _, _ = planar.linearize_second_order(p)
    return AntisymmetricModel(
        leg_length_m=float(leg_length_m),
        M=V.T @ M_plant @ V,
        K=np.diag([0.0, float(b[1, 1])]),
        B=V.T @ B_plant @ to_plant @ U,
    )


@dc.dataclass(frozen=True)
class AntisymmetricDesign:
    split_kp: float  # N m/rad of split angle
    split_kd: float  # N m s/rad
    # The rod-torque difference that holds a split against gravity, per rad of split
    # (the static balance K a = B Delta with the yaw held): fed forward with the command.
    split_kg: float
    yaw_gain: tuple  # 1x4 on [psi - psi_d, s - s_d, psi' - psi'_d, s' - s'_d]
    model: AntisymmetricModel
    Ad: np.ndarray  # closed split loop, yaw input, discrete
    Bd: np.ndarray


def design_antisymmetric(leg_length_m: float = 0.2, dt: float = 0.001, *,
                         omega: float = 25.0, zeta: float = 0.7,
                         max_yaw_error: float = 0.1, max_split_error: float = 0.2,
                         max_yaw_rate_error: float = 0.3, max_split_rate_error: float = 3.0,
                         torque_budget: float = 8.0) -> AntisymmetricDesign:
    """Split PD by pole placement (``omega`` rad/s, ``zeta``) on a with psi free, then the
    yaw LQR with Bryson weights from the bounds given [est] on the closed-split model."""
    model = antisymmetric_model(leg_length_m)
    M, K, B = model.M, model.K, model.B
    J = M[1, 1] - M[0, 1] ** 2 / M[0, 0]  # a's inertia with psi free
    b_in = B[1, 1] - M[0, 1] / M[0, 0] * B[0, 1]
    kp_a = (J * omega**2 - K[1, 1]) / b_in  # gains on a; the split s = 2a halves them
    kd_a = 2 * zeta * omega * J / b_in
    split_kp, split_kd = kp_a / 2, kd_a / 2
    A, Bc = model.state_space(split_kp, split_kd)
    Ad, Bd = discretize_zoh(A, Bc, dt)
    # Weights on [psi, a, psi', a'] (a = s / 2).
    Q = np.diag([1 / max_yaw_error**2, 1 / (max_split_error / 2) ** 2,
                 1 / max_yaw_rate_error**2, 1 / (max_split_rate_error / 2) ** 2])
    K_lqr, _ = dlqr(Ad, Bd, Q, np.array([[1 / torque_budget**2]]))
    k = K_lqr.flatten()
    # u = -K x in a; in the split angle s = 2a the a-gains halve.
    yaw_gain = (float(k[0]), float(k[1] / 2), float(k[2]), float(k[3] / 2))
    # Static: K11 a = B10 dtau + B11 Delta with the yaw held (B00 dtau + B01 Delta = 0).
    b_static = B[1, 1] - B[1, 0] * B[0, 1] / B[0, 0]
    split_kg = K[1, 1] / (2.0 * b_static)  # per rad of s = 2a
    return AntisymmetricDesign(float(split_kp), float(split_kd), float(split_kg), yaw_gain,
                               model, Ad, Bd)


@dc.dataclass(frozen=True)
class AntisymmetricSchedule:
    """The yaw and split gains designed at a grid of leg lengths, interpolated linearly at
    the measured one.

    One design at 0.20 m does not serve the whole range: at 0.06 m the split's inertia is a
    fifth of its 0.20 m value, the 0.20 m split PD is 5x too stiff there and, with the two
    ticks of pipeline delay, the yaw-split loop fell into a limit cycle with the wheel
    torques saturating (yaw-rate RMS 0.28 rad/s standing still at 0.06 m; 0.004 rad/s with
    gains designed at 0.06 m). The gains vary smoothly with the leg length (see
    ``tests/test_antisymmetric.py`` for the interpolation error between grid points).
    """

    leg_lengths_m: tuple
    split_kp: tuple
    split_kd: tuple
    yaw_gain: tuple  # one 4-tuple per leg length
    split_kg: tuple = ()  # the split's gravity feed-forward per leg length (N m/rad)

    @staticmethod
    @functools.cache
    def design(dt: float = 0.001, leg_min_m: float = 0.06, leg_max_m: float = 0.2681,
               points: int = 8) -> AntisymmetricSchedule:
        grid = np.linspace(leg_min_m, leg_max_m, points)
        designs = [design_antisymmetric(float(L), dt) for L in grid]
        return AntisymmetricSchedule(
            tuple(float(L) for L in grid), tuple(d.split_kp for d in designs),
            tuple(d.split_kd for d in designs), tuple(d.yaw_gain for d in designs),
            tuple(d.split_kg for d in designs))

    def split_gains(self, leg_length_m: float) -> tuple[float, float]:
        """(kp, kd) of the split PD; the leg length is clamped to the grid."""
        L = float(leg_length_m)
        return (_interp(L, self.leg_lengths_m, self.split_kp),
                _interp(L, self.leg_lengths_m, self.split_kd))

    def split_gravity(self, leg_length_m: float) -> float:
        """The split's gravity feed-forward (N m per rad of commanded split)."""
        return _interp(float(leg_length_m), self.leg_lengths_m, self.split_kg)

    def yaw_gains(self, leg_length_m: float) -> tuple[float, float, float, float]:
        L = float(leg_length_m)
        return tuple(_interp(L, self.leg_lengths_m, column) for column in self._yaw_columns)

    @functools.cached_property
    def _yaw_columns(self) -> tuple:
        return tuple(zip(*self.yaw_gain, strict=True))


def _interp(x: float, xp: tuple, fp: tuple) -> float:
    """``float(np.interp(x, xp, fp))`` for one x, the same arithmetic as numpy's (bit for
    bit, checked) without its array set-up: these run twice per controller tick."""
    if x != x:  # NaN
        return x
    if x < xp[0]:
        return float(fp[0])
    if x >= xp[-1]:
        return float(fp[-1])
    j = bisect.bisect_right(xp, x) - 1
    if xp[j] == x:
        return float(fp[j])
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    return float(slope * (x - xp[j]) + fp[j])


def measured_leg_length(estimate) -> float:
    """Mean of the two legs' estimated lengths, as a double: the schedules' gains are
    constants of the linearisation (their slope multiplies a zero error at equilibrium)."""
    return 0.5 * (value_of(estimate[_LEG_LEFT]) + value_of(estimate[_LEG_RIGHT]))


_LEG_LEFT, _LEG_RIGHT = ESTIMATE["leg_length_left"], ESTIMATE["leg_length_right"]
