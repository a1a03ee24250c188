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

import numpy as np
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from diablo_drake.params import Geometry
from diablo_drake.signals import ACTUATORS, ESTIMATE, SIDES
from diablo_drake.systems import SCALARS, as_array


def mix(balance, leg_force, leg_force_delta, wheel_delta, rod_delta, estimate,
        link_length: float):
    """Six motor torques in ``ACTUATORS`` order."""
    tau_H, tau_w = balance[0], balance[1]
    out = {}
    for k, (side, sign) in enumerate(zip(SIDES, (-1.0, 1.0), strict=True)):
        T = -0.5 * tau_H + sign * 0.5 * rod_delta[0]
        F = leg_force[k] + leg_force_delta[k]
        knee = estimate[ESTIMATE[f"knee_{side}"]]
        out[f"{side}_hip"] = T
        out[f"{side}_knee"] = 0.5 * T - link_length * np.sin(0.5 * knee) * F
        out[f"{side}_wheel"] = 0.5 * tau_w + sign * wheel_delta[0]
    return as_array(out[name] for name in ACTUATORS.names)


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
            self.balance_port = self.DeclareVectorInputPort("balance_torque", 2)
            self.force_port = self.DeclareVectorInputPort("leg_force", 2)
            self.roll_port = self.DeclareVectorInputPort("leg_force_delta", 2)
            self.yaw_port = self.DeclareVectorInputPort("wheel_torque_delta", 1)
            self.split_port = self.DeclareVectorInputPort("rod_torque_delta", 1)
            self.estimate_port = self.DeclareVectorInputPort("estimate", ESTIMATE.size)
            self.DeclareVectorOutputPort("torque_command", ACTUATORS.size, self._calc)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.geometry, converter=converter)

        def _calc(self, context, output):
            output.SetFromVector(mix(
                self.balance_port.Eval(context), self.force_port.Eval(context),
                self.roll_port.Eval(context), self.yaw_port.Eval(context),
                self.split_port.Eval(context), self.estimate_port.Eval(context),
                self.geometry.thigh_length_m,
            ))

    return Impl


Mixer = Mixer_[None]
