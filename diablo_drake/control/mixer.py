"""The mixer: the 2D torques, split per side, plus the height, roll, yaw and split terms,
mapped to the six motors with the leg Jacobian (virtual model control).

Per side, with the rod torque T (generalised force on the pendulum angle at fixed pitch)
and the leg force F (along the virtual leg, + extends):

    T_side = -tau_H / 2 -/+ Delta_split / 2        (left -, right +)
    F_side = F_height,side + dF_roll,side
    [tau_hip, tau_knee] = J^T [F, T] = [T, T / 2 - L sin(knee / 2) F]
    tau_wheel = tau_w / 2 -/+ dtau_yaw             (left -, right +)

(see :func:`diablo_drake.model.kinematics.leg_jacobian`; the 2D model's hip torque acts on
the head, so the rod feels -tau_H).
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from diablo_drake.params import Geometry
from diablo_drake.signals import ACTUATORS, ESTIMATE, SIDES
from diablo_drake.systems import SCALARS, as_array

# Per side: its sign, the estimate's knee index and where its hip, knee and wheel go in
# ACTUATORS order; looked up once (the mixer runs at 1 kHz).
_SIDES = tuple((sign, ESTIMATE[f"knee_{side}"], ACTUATORS[f"{side}_hip"],
                ACTUATORS[f"{side}_knee"], ACTUATORS[f"{side}_wheel"])
               for side, sign in zip(SIDES, (-1.0, 1.0), strict=True))


def mix(balance, leg_force, leg_force_delta, wheel_delta, rod_delta, estimate,
        link_length: float):
    """Six motor torques in ``ACTUATORS`` order."""
    tau_H, tau_w = balance[0], balance[1]
    sin = math.sin if isinstance(tau_H, float) else np.sin  # same rounding; math's is faster
    out = [None] * ACTUATORS.size
    for k, (sign, i_knee, i_hip, i_knee_out, i_wheel) in enumerate(_SIDES):
        T = -0.5 * tau_H + sign * 0.5 * rod_delta[0]
        F = leg_force[k] + leg_force_delta[k]
        knee = estimate[i_knee]
        out[i_hip] = T
        out[i_knee_out] = 0.5 * T - link_length * sin(0.5 * knee) * F
        out[i_wheel] = 0.5 * tau_w + sign * wheel_delta[0]
    return as_array(out)


#: The mixer's law inputs and their sizes, in ``mix``'s order (the Mixer's ports, and what
#: a loop outside Drake feeds ``mix``: diablo_drake.mujoco).
MIXER_INPUTS = (("balance_torque", 2), ("leg_force", 2), ("leg_force_delta", 2),
                ("wheel_torque_delta", 1), ("rod_torque_delta", 1))


@TemplateSystem.define("Mixer_", T_list=SCALARS)
def Mixer_(T):
    class Impl(LeafSystem_[T]):
        """Combines the controllers' held outputs into motor torques (memoryless).

        .. pydrake_system::

            name: Mixer
            input_ports:
            - balance_torque
            - leg_force
            - leg_force_delta
            - wheel_torque_delta
            - rod_torque_delta
            - estimate
            output_ports:
            - torque_command

        ``torque_command`` in ``ACTUATORS`` order (N m).
        """

        def _construct(self, geometry: Geometry = None, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.geometry = geometry or Geometry()
            self.law_ports = [self.DeclareVectorInputPort(name, size)
                              for name, size in MIXER_INPUTS]
            self.estimate_port = self.DeclareVectorInputPort("estimate", ESTIMATE.size)
            self.DeclareVectorOutputPort("torque_command", ACTUATORS.size, self._calc)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.geometry, converter=converter)

        def _calc(self, context, output):
            # Lists of Python floats (or AutoDiffXd): cheaper scalar work than numpy scalars.
            output.SetFromVector(mix(
                *(port.Eval(context).tolist() for port in self.law_ports),
                self.estimate_port.Eval(context).tolist(), self.geometry.thigh_length_m,
            ))

    return Impl


Mixer = Mixer_[None]
