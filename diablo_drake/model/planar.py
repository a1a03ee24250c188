"""The paper's 2D simplified model (Sec. IV): wheel + variable-length rod + head.

Generalised coordinates ``q = [gamma, theta, x]``: head pitch, rod (pendulum) angle, both
absolute and about +y (see :mod:`diablo_drake.params`), and wheel travel. Inputs
``u = [tau_H, tau_w]``: hip torque on the head (reaction on the rod) and wheel torque on
the wheels (reaction on the rod). Both sides are lumped.

Derivation (Kane's method, i.e. Newton-Euler projected on the generalised speeds), with
positions in the sagittal plane relative to the wheel axis and psi = gamma - phi:

* wheel: translates with x and spins at x' / R (rolling without slip);
* rod CoM: (x + L_M sin theta, L_M cos theta), L_M = L - L_w, spins at theta';
* head CoM: (x + L sin theta + l cos psi, L cos theta - l sin psi), spins at gamma';

    M(q) q'' + h(q, q') = B u,   M = sum_i m_i J_i^T J_i + I_i J_wi^T J_wi,
    h = sum_i m_i J_i^T (a_i0 + g e_z),   B = [[1, 0], [-1, -1], [0, 1/R]],

where J_i is the CoM velocity Jacobian and a_i0 the velocity-product part of its
acceleration. B follows from the virtual work tau_H (d gamma - d theta) + tau_w (dx/R -
d theta). The paper's printed EoM differs in signs (it measures pitch and the head CoM
angle the other way) and has slips; tests check this one against a symbolic Lagrangian and
against Drake's MultibodyPlant.

Every function takes scalars of any Drake type (float, AutoDiffXd, Expression).
"""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

STATE_NAMES = ["gamma", "theta", "x", "gamma_dot", "theta_dot", "x_dot"]
INPUT_NAMES = ["tau_H", "tau_w"]


@dc.dataclass(frozen=True)
class PlanarParameters:
    """The paper's symbols, SI units, both sides lumped."""

    m_head: float  # head (with battery and rollers), kg
    m_leg: float  # leg linkages (hip-motor links, thighs, shins, couplers), kg
    m_wheel: float  # both wheels, kg
    I_head: float  # head inertia about its CoM, about y, kg m^2
    I_leg: float  # leg linkages about their composite CoM, about y, kg m^2
    I_wheel: float  # both wheels' spin inertia, kg m^2
    L: float  # rod (virtual leg) length, hip axis to wheel axis, m
    L_w: float  # hip axis to the rod's CoM, along the rod, m
    l: float  # hip axis to the head CoM, m
    phi: float  # head CoM elevation above the head's x axis, seen from the hip, rad
    R: float  # wheel radius, m
    g: float  # gravity, m/s^2
    leg_com_perp_m: float = 0.0  # leg CoM offset across the rod (+ forward): not modelled

    def as_dict(self) -> dict[str, float]:
        return dc.asdict(self)


def lumped_parameters(leg_length_m: float) -> PlanarParameters:
    """The 2D model's parameters at a leg length, lumped from the 3D plant (rod vertical,
    head level): one source of truth, the model file (see :mod:`diablo_drake.model.lumped`).
    """
    from diablo_drake.model.lumped import lumped_planar_parameters

    return PlanarParameters(**lumped_planar_parameters(float(leg_length_m)))


def _bodies(q, v, p: PlanarParameters):
    """Per body: (mass, CoM Jacobian 2x3, bias acceleration, spin inertia, spin Jacobian)."""
    gamma, theta, _ = q
    gd, td, _ = v
    s, c = np.sin(theta), np.cos(theta)
    sp, cp = np.sin(gamma - p.phi), np.cos(gamma - p.phi)
    LM = p.L - p.L_w
    zero = 0.0 * theta  # keeps the scalar type (AutoDiff, Expression) in every entry
    return [
        (p.m_wheel, np.array([[zero, zero, 1.0 + zero], [zero, zero, zero]]),
         np.array([zero, zero]), p.I_wheel, np.array([zero, zero, 1.0 / p.R + zero])),
        (p.m_leg, np.array([[zero, LM * c, 1.0 + zero], [zero, -LM * s, zero]]),
         np.array([-LM * s * td**2, -LM * c * td**2]), p.I_leg, np.array([zero, 1.0 + zero, zero])),
        (p.m_head, np.array([[-p.l * sp, p.L * c, 1.0 + zero], [-p.l * cp, -p.L * s, zero]]),
         np.array([-p.L * s * td**2 - p.l * cp * gd**2, -p.L * c * td**2 + p.l * sp * gd**2]),
         p.I_head, np.array([1.0 + zero, zero, zero])),
    ]


def mass_matrix(q, p: PlanarParameters) -> np.ndarray:
    M = 0.0
    for m, J, _, inertia, Jw in _bodies(q, np.zeros(3), p):
        M = M + m * J.T @ J + inertia * np.outer(Jw, Jw)
    return M


def bias_vector(q, v, p: PlanarParameters) -> np.ndarray:
    """h(q, v): velocity-product and gravity terms, M q'' + h = B u."""
    h = 0.0
    for m, J, a0, _, _ in _bodies(q, v, p):
        h = h + m * J.T @ (a0 + np.array([0.0, p.g]))
    return h


def input_matrix(p: PlanarParameters) -> np.ndarray:
    return np.array([[1.0, 0.0], [-1.0, -1.0], [0.0, 1.0 / p.R]])


def _solve3(M, b):
    """Cramer's rule: a 3x3 solve that works for any scalar type."""

    def det(A):
        return (A[0, 0] * (A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1])
                - A[0, 1] * (A[1, 0] * A[2, 2] - A[1, 2] * A[2, 0])
                + A[0, 2] * (A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0]))

    d = det(M)
    out = []
    for k in range(3):
        Mk = np.array(M, copy=True)
        Mk[:, k] = b
        out.append(det(Mk) / d)
    return np.array(out)


def forward_dynamics(q, v, u, p: PlanarParameters) -> np.ndarray:
    """q'' for state (q, v) and input u."""
    return _solve3(mass_matrix(q, p), input_matrix(p) @ np.asarray(u) - bias_vector(q, v, p))


@dc.dataclass(frozen=True)
class Trim:
    """An equilibrium: the rod leans so the CoM sits over the wheel; the hip holds the head."""

    q: np.ndarray  # [gamma, theta, x]
    u: np.ndarray  # [tau_H, tau_w]


def trim(p: PlanarParameters, pitch_rad: float = 0.0) -> Trim:
    """Equilibrium at head pitch ``pitch_rad`` (x = 0): total CoM over the wheel axis."""
    lever = p.m_leg * (p.L - p.L_w) + p.m_head * p.L
    ratio = -p.m_head * p.l * math.cos(pitch_rad - p.phi) / lever
    if abs(ratio) >= 1.0:
        raise ValueError(f"pitch_rad={pitch_rad}: no upright equilibrium (head CoM too far out)")
    theta = math.asin(ratio)
    tau_H = -p.m_head * p.g * p.l * math.cos(pitch_rad - p.phi)
    return Trim(q=np.array([pitch_rad, theta, 0.0]), u=np.array([tau_H, 0.0]))


def linearize_second_order(p: PlanarParameters, pitch_rad: float = 0.0):
    """``a q'' + b dq = c du`` about the trim (h is quadratic in v: no damping term).

    Returns (a, b, c, trim). b is the gravity stiffness dh/dq at the trim, by AutoDiff.
    """
    from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff

    eq = trim(p, pitch_rad)
    q_ad = InitializeAutoDiff(eq.q).flatten()
    h = bias_vector(q_ad, np.zeros(3), p)
    b = ExtractGradient(np.array(h))
    return mass_matrix(eq.q, p), b, input_matrix(p), eq


def linearize_first_order(p: PlanarParameters, pitch_rad: float = 0.0):
    """(A, B) of the 6-state model [q, v] about the trim."""
    a, b, c, eq = linearize_second_order(p, pitch_rad)
    a_inv = np.linalg.inv(a)
    A = np.block([[np.zeros((3, 3)), np.eye(3)], [-a_inv @ b, np.zeros((3, 3))]])
    B = np.vstack([np.zeros((3, 2)), a_inv @ c])
    return A, B, eq


@TemplateSystem.define("PlanarDiablo_")
def PlanarDiablo_(T):
    class Impl(LeafSystem_[T]):
        """The nonlinear 2D model as a continuous Drake system (AutoDiff-convertible).

        .. pydrake_system::

            name: PlanarDiablo
            input_ports:
            - u
            output_ports:
            - state

        ``u`` = [tau_H, tau_w] (N m); ``state`` = [gamma, theta, x, gamma_dot, theta_dot,
        x_dot] (rad, rad, m, rad/s, rad/s, m/s).
        """

        def _construct(self, parameters: PlanarParameters, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.parameters = parameters
            self.DeclareContinuousState(3, 3, 0)
            self.u_port = self.DeclareVectorInputPort("u", 2)
            self.DeclareVectorOutputPort(
                "state", 6, self._copy_state, prerequisites_of_calc={self.xc_ticket()}
            )

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.parameters, converter=converter)

        def _copy_state(self, context, output):
            output.SetFromVector(context.get_continuous_state_vector().CopyToVector())

        def DoCalcTimeDerivatives(self, context, derivatives):
            x = context.get_continuous_state_vector().CopyToVector()
            u = self.u_port.Eval(context)
            qdd = forward_dynamics(x[:3], x[3:], u, self.parameters)
            derivatives.get_mutable_vector().SetFromVector(np.concatenate([x[3:], qdd]))

    return Impl


PlanarDiablo = PlanarDiablo_[None]
