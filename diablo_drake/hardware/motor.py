"""The M1502D direct-drive motor's torque envelope (paper Table II)."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from diablo_drake.params import Motor
from diablo_drake.signals import ACTUATORS
from diablo_drake.systems import SCALARS, as_array, clamp, value_of


def available_torque(torque, speed, stall_torque: float, no_load_speed: float):
    """Clamp ``torque`` to the envelope at joint ``speed`` (rad/s).

    Driving (torque and speed of one sign): the 24 V supply leaves a torque that falls
    linearly from stall at rest to zero at the no-load speed. Braking (opposite signs): the
    driver can push up to the stall current, so up to stall torque.
    """
    driving = value_of(torque) * value_of(speed) > 0.0
    limit = stall_torque * max(0.0, 1.0 - abs(value_of(speed)) / no_load_speed) if driving \
        else stall_torque
    return clamp(torque, -limit, limit)


@TemplateSystem.define("MotorModel_", T_list=SCALARS)
def MotorModel_(T):
    class Impl(LeafSystem_[T]):
        """Torque envelope of the six motors: the physical current loop, memoryless.

        .. pydrake_system::

            name: MotorModel
            input_ports:
            - torque_command
            - joint_rates
            output_ports:
            - torque

        All vectors in ``ACTUATORS`` order (N m; rad/s). ``torque_scale`` (per motor, 1 by
        default) models a weak or derated motor.
        """

        def _construct(self, motor: Motor = None, torque_scale=None, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.motor = motor or Motor()
            self.torque_scale = np.ones(6) if torque_scale is None else np.asarray(torque_scale)
            self._scale = np.asarray(self.torque_scale, dtype=float).tolist()
            self.command_port = self.DeclareVectorInputPort("torque_command", ACTUATORS.size)
            self.rates_port = self.DeclareVectorInputPort("joint_rates", ACTUATORS.size)
            self.DeclareVectorOutputPort("torque", ACTUATORS.size, self._calc)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.motor, other.torque_scale, converter=converter)

        def _calc(self, context, output):
            # Lists of Python floats (or AutoDiffXd): cheaper scalar work than numpy scalars.
            command = self.command_port.Eval(context).tolist()
            rates = self.rates_port.Eval(context).tolist()
            stall, no_load = self.motor.stall_torque_nm, self.motor.no_load_speed_radps
            output.SetFromVector(as_array([
                available_torque(tau, w, stall * s, no_load)
                for tau, w, s in zip(command, rates, self._scale, strict=True)
            ]))

    return Impl


MotorModel = MotorModel_[None]
