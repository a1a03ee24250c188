"""The M1502D direct-drive motor's torque envelope (paper Table II).

How Table II's figures make the curve (``TorqueEnvelope.from_motor``), for a joint turning
at ``w`` and a torque of the same sign (driving):

* **The line** through the rated point (9.6 N m at 115 rpm) and the no-load speed (220 rpm at
  24 V): a DC motor's torque falls linearly with speed at a fixed voltage, with the gradient
  ``k = 9.6 / (220 - 115) rpm = 0.873 N m per rad/s`` (the windings' ``Kt Ke / R``; it does
  not depend on the supply). The straight line from stall to no-load
  (``envelope: linear``) gives only 8.1 N m at 115 rpm, under the table's rated point.
* **The ceiling**: the driver's current limit times the torque constant, ``Kt = 17 N m /
  15.5 A = 1.10 N m/A`` (the stall torque at the stall current): 17 N m at the table's
  15.5 A. The line reaches it at the corner speed, 34 rpm (3.57 rad/s); below it the
  current limit holds the torque at 17 N m.
* **The bus voltage**: the no-load speed scales with it (the back-EMF is proportional to
  speed), so the line moves left as a battery sags: at 20 V, 183 rpm (1.80 m/s of wheel).
* **The supply's power**: the shaft power is at most ``efficiency x V x I_limit`` (0.76 x
  24 V x 15.5 A = 283 W). The line's most, ``k w0^2 / 4`` = 116 W at 110 rpm, is far below,
  so this cap binds only with a low current limit.
* The rated bus current (12 A) is a continuous, thermal rating: the rated point is the
  torque the motor holds indefinitely (``continuous_torque_nm``). The envelope is the peak.

Braking (torque against the speed), the driver can push up to the ceiling at any speed.
"""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np
from pydrake.systems.framework import LeafSystem, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from diablo_drake.hardware.thermal import ThermalNetwork, derate_scale
from diablo_drake.params import ENVELOPES, Motor
from diablo_drake.signals import ACTUATORS
from diablo_drake.systems import SCALARS, as_array, clamp, value_of


@dc.dataclass(frozen=True)
class TorqueEnvelope:
    """The driving torque limit ``min(ceiling, slope (no_load - |w|), power / |w|)`` (>= 0),
    and the ceiling when braking. Units: N m, rad/s, W."""

    ceiling_nm: float
    slope_nm_per_radps: float
    no_load_radps: float
    power_w: float
    continuous_torque_nm: float

    @classmethod
    def from_motor(cls, motor: Motor) -> TorqueEnvelope:
        rpm = 2.0 * math.pi / 60.0
        if motor.envelope == "table2":
            slope = motor.rated_torque_nm / (
                (motor.no_load_speed_rpm - motor.rated_speed_rpm) * rpm)
        elif motor.envelope == "linear":
            slope = motor.stall_torque_nm / (motor.no_load_speed_rpm * rpm)
        else:
            raise ValueError(f"motor.envelope={motor.envelope!r}: allowed {ENVELOPES}")
        torque_constant = motor.stall_torque_nm / motor.stall_current_a
        return cls(ceiling_nm=torque_constant * motor.current_limit_a,
                   slope_nm_per_radps=slope, no_load_radps=motor.no_load_speed_radps,
                   power_w=motor.max_efficiency * motor.bus_voltage_v * motor.current_limit_a,
                   continuous_torque_nm=motor.rated_torque_nm)

    @property
    def corner_speed_radps(self) -> float:
        """Where the line meets the ceiling (0 if the line starts under it)."""
        return max(0.0, self.no_load_radps - self.ceiling_nm / self.slope_nm_per_radps)

    def driving_limit(self, speed: float) -> float:
        """The most torque the motor drives with at ``speed`` (rad/s, either sign)."""
        w = abs(speed)
        limit = min(self.ceiling_nm, self.slope_nm_per_radps * (self.no_load_radps - w))
        if w * limit > self.power_w:
            limit = self.power_w / w
        return max(0.0, limit)

    def scaled(self, scale: float) -> TorqueEnvelope:
        """A derated motor (``robot.motor_torque_scale``): every torque times ``scale``."""
        return dc.replace(self, ceiling_nm=self.ceiling_nm * scale,
                          slope_nm_per_radps=self.slope_nm_per_radps * scale,
                          power_w=self.power_w * scale)


def available_torque(torque, speed, envelope: TorqueEnvelope, scale: float | None = None):
    """Clamp ``torque`` to the envelope at joint ``speed`` (rad/s): the driving limit when
    torque and speed have one sign, the ceiling when braking; ``scale`` (thermal derating)
    multiplies the limit, as :meth:`TorqueEnvelope.scaled` would. A command that is not a
    number gives no torque: the drive refuses it (a supervisor, where there is one, trips on
    it at its next check)."""
    tau = value_of(torque)
    if not math.isfinite(tau):
        return 0.0 if isinstance(torque, float) else type(torque)(0.0)
    driving = tau * value_of(speed) > 0.0
    limit = envelope.driving_limit(value_of(speed)) if driving else envelope.ceiling_nm
    if scale is not None:
        limit = limit * scale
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
        default) models a weak or derated motor. With ``derated`` the system has a third
        input, ``envelope_scale`` (per motor, :class:`MotorThermal`'s ``derate``), that
        multiplies the envelope.
        """

        def _construct(self, motor: Motor = None, torque_scale=None, derated: bool = False,
                       converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.motor = motor or Motor()
            self.torque_scale = np.ones(6) if torque_scale is None else np.asarray(torque_scale)
            self.derated = bool(derated)
            nominal = TorqueEnvelope.from_motor(self.motor)
            self._envelopes = [nominal.scaled(float(s)) for s in self.torque_scale]
            self.command_port = self.DeclareVectorInputPort("torque_command", ACTUATORS.size)
            self.rates_port = self.DeclareVectorInputPort("joint_rates", ACTUATORS.size)
            if self.derated:
                self.scale_port = self.DeclareVectorInputPort("envelope_scale", ACTUATORS.size)
            self.DeclareVectorOutputPort("torque", ACTUATORS.size, self._calc)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.motor, other.torque_scale, other.derated,
                            converter=converter)

        def _calc(self, context, output):
            # Lists of Python floats (or AutoDiffXd): cheaper scalar work than numpy scalars.
            command = self.command_port.Eval(context).tolist()
            rates = self.rates_port.Eval(context).tolist()
            scales = self.scale_port.Eval(context).tolist() if self.derated else \
                [None] * ACTUATORS.size
            output.SetFromVector(as_array([
                available_torque(tau, w, envelope, scale)
                for tau, w, envelope, scale in zip(command, rates, self._envelopes, scales,
                                                   strict=True)
            ]))

    return Impl


MotorModel = MotorModel_[None]


class MotorThermal(LeafSystem):
    """The six windings' thermal networks in the loop, for derating
    (``robot.motor.thermal.derate``; hardware/thermal.py gives the network).

    .. pydrake_system::

        name: MotorThermal
        input_ports:
        - torque
        output_ports:
        - winding_c
        - derate

    ``torque``: the applied torques (``ACTUATORS``, N m), sampled every
    ``thermal.update_period_s`` and held over it (the network's exact zero-order-hold step);
    ``winding_c``: the windings' temperatures (C); ``derate``: the envelope's scale per motor
    (:func:`~diablo_drake.hardware.thermal.derate_scale`). Both outputs are functions of the
    state alone, so the loop through the motors has no algebraic part.
    """

    def __init__(self, motor: Motor, ambient_c: float):
        from scipy.linalg import expm

        super().__init__()
        self.network = ThermalNetwork.from_motor(motor)
        self.config = motor.thermal
        self.ambient_c = float(ambient_c)
        period = float(self.config.update_period_s)
        A, B = self.network.A, self.network.B
        self._phi = expm(A * period)
        self._gamma = np.linalg.solve(A, (self._phi - np.eye(2)) @ B)
        n = ACTUATORS.size
        self.torque_port = self.DeclareVectorInputPort("torque", n)
        # [winding rises (6), housing rises (6)] above the ambient, K
        self.DeclareDiscreteState(np.zeros(2 * n))
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        state = {self.xd_ticket()}
        self.DeclareVectorOutputPort(
            "winding_c", n, lambda c, o: o.SetFromVector(self.ambient_c + self._rises(c)[0]),
            prerequisites_of_calc=state)
        self.DeclareVectorOutputPort(
            "derate", n, lambda c, o: o.SetFromVector(np.array([
                derate_scale(self.ambient_c + w, self.config) for w in self._rises(c)[0]])),
            prerequisites_of_calc=state)

    def _rises(self, context):
        x = context.get_discrete_state_vector().CopyToVector()
        return x[:ACTUATORS.size], x[ACTUATORS.size:]

    def _update(self, context, discrete_state):
        winding, housing = self._rises(context)
        power = self.network.copper_loss_w(np.nan_to_num(self.torque_port.Eval(context)))
        phi, gamma = self._phi, self._gamma
        discrete_state.set_value(np.concatenate([
            phi[0, 0] * winding + phi[0, 1] * housing + gamma[0] * power,
            phi[1, 0] * winding + phi[1, 1] * housing + gamma[1] * power]))
