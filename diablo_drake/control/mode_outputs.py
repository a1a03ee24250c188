"""The modes' two memoryless maps and their routing in the controller: the command the
balance stack sees in each mode (:class:`CommandShaper`), the joint-space torques where the
stack is not in charge (:class:`ModeTorque`), and the C++ switches that pass the command and
the stack's torques as they are in balance (:func:`add_mode_switches`). The mode itself is
:class:`diablo_drake.control.modes.ModeManager`'s."""

# No `from __future__ import annotations`: the config loader (diablo_drake.loader.load)
# reads the config dataclasses' real types.

import math

import numpy as np
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.primitives import ConstantVectorSource, Selector, SelectorParams
from pydrake.systems.scalar_conversion import TemplateSystem

from diablo_drake.control.modes import (
    MODE,
    MODE_STATE,
    PHASE,
    ROUTE_BALANCE,
    ROUTE_MODES,
    STACK_MODES,
    ModeConfig,
)
from diablo_drake.params import Geometry, Motor
from diablo_drake.signals import ACTUATORS, COMMAND, ESTIMATE, JOINTS, SIDES
from diablo_drake.systems import SCALARS, add_port_switch, as_array, clamp, smoothstep, value_of

# ModeTorque's defaults: the nominal half-track and motor stall torque (params).
_HALF_TRACK_M = Geometry().half_track_m
_STALL_TORQUE_NM = Motor().stall_torque_nm
# The shaper's and the mode torque's checks of most ticks (indices looked up once).
_MODE, _BALANCE = MODE_STATE["mode"], float(MODE["balance"])
_C_MODE, _C_HOLD = COMMAND["mode"], COMMAND["hold"]

def add_mode_switches(builder, manager, command_shaper, mode_torque, command, stack_torque):
    """Route the command and the torques by the mode manager's ``route``, through two C++
    ``PortSwitch``es (``command_switch``, ``torque_switch``). In balance the controllers
    read ``command`` with its ``mode`` (balance) and ``hold`` (0) fields written in by a C++
    ``Selector`` (``balance_command``): the command shaper's values in balance, bit for bit.
    The motors get ``stack_torque``, as the mode torque passes it in balance. In the other
    modes the command shaper's and the mode torque's outputs pass. ``command`` and
    ``stack_torque`` are output ports; the caller connects the three systems' other inputs.
    Returns the command and the torque output ports."""
    P = SelectorParams
    fields = builder.AddNamedSystem("balance_fields", ConstantVectorSource(
        np.array([_BALANCE, 0.0])))
    selections = [P.OutputSelection(input_port_index=0, input_offset=k)
                  for k in range(COMMAND.size)]
    selections[_C_MODE] = P.OutputSelection(input_port_index=1, input_offset=0)
    selections[_C_HOLD] = P.OutputSelection(input_port_index=1, input_offset=1)
    balance_command = builder.AddNamedSystem("balance_command", Selector(P(
        inputs=[P.InputPortParams(name="command", size=COMMAND.size),
                P.InputPortParams(name="fields", size=2)],
        outputs=[P.OutputPortParams(name="command", selections=selections)])))
    builder.Connect(command, balance_command.get_input_port(0))
    builder.Connect(fields.get_output_port(), balance_command.get_input_port(1))
    assert (ROUTE_BALANCE, ROUTE_MODES) == (1, 2)  # add_port_switch's order
    return tuple(add_port_switch(
        builder, name, size, (("balance", in_balance), ("modes", in_modes)),
        manager.GetOutputPort("route")).get_output_port()
        for name, size, in_balance, in_modes in (
            ("command_switch", COMMAND.size, balance_command.get_output_port(0),
             command_shaper.GetOutputPort("command")),
            ("torque_switch", ACTUATORS.size, stack_torque,
             mode_torque.GetOutputPort("torque_command"))))


def shaped_command(command, mode_state, config: ModeConfig):
    """The command the balance stack sees in this mode (``COMMAND`` layout)."""
    M, c = MODE_STATE, list(command)
    mode = int(value_of(mode_state[M["mode"]]))
    phase = int(value_of(mode_state[M["phase"]]))
    t_phase = value_of(mode_state[M["phase_start_s"]])
    L0 = value_of(mode_state[M["phase_start_leg_m"]])
    c[COMMAND["mode"]] = float(mode)
    c[COMMAND["hold"]] = 0.0 if mode in STACK_MODES or (
        mode == MODE["jump"] and phase in (PHASE["crouch"], PHASE["thrust"],
                                           PHASE["landing"])) else 1.0
    target, duration = None, None
    if mode == MODE["stand_up"]:
        target, duration = value_of(command[COMMAND["leg_length"]]), config.stand_up_s
    elif mode == MODE["sit_down"]:
        target, duration = config.crawl_leg_m, config.sit_down_s
    elif mode == MODE["jump"] and phase == PHASE["crouch"]:
        target, duration = config.crouch_leg_m, config.crouch_s
        if value_of(mode_state[M["reflex"]]) > 0.5:
            target, duration = config.step_reflex.crouch_leg_m, config.step_reflex.crouch_s
    elif mode == MODE["jump"] and phase == PHASE["landing"]:
        target, duration = value_of(command[COMMAND["leg_length"]]), config.landing_s
    # Only balance drives and turns as commanded, and the jump keeps the speed it had (a
    # running jump, over an obstacle): its crouch, thrust and landing are the balance stack's.
    # Crawl rolls on its wheels and rollers at the commanded speed and yaw rate (the wheels'
    # law in joint_space_torque reads this command; zeroed, a crawling robot never moved).
    moving_jump = mode == MODE["jump"] and phase != PHASE["flight"]
    crawling = mode == MODE["crawl"]
    if mode != MODE["balance"]:
        for name in ("split", "split_rate") + (() if crawling else ("yaw_rate",)) + (
                () if moving_jump or crawling else ("speed", "speed_accel")):
            c[COMMAND[name]] = 0.0
    if target is not None:
        return c, (target, duration, L0, t_phase)
    if mode == MODE["jump"] and phase == PHASE["thrust"]:
        # full extension demand: the height PD's feed-forward saturates the knees
        c[COMMAND["leg_length"]] = config.takeoff_leg_m
        c[COMMAND["leg_rate"]], c[COMMAND["leg_accel"]] = 0.0, config.thrust_accel
    return c, None


def _ramp(c, t, ramp):
    target, duration, L0, t0 = ramp
    u, du, ddu = smoothstep((t - t0) / duration)
    c[COMMAND["leg_length"]] = L0 + (target - L0) * u
    c[COMMAND["leg_rate"]] = (target - L0) * du / duration
    c[COMMAND["leg_accel"]] = (target - L0) * ddu / duration**2 if u < 1.0 else 0.0
    return c


def mode_command(command, mode_state, config: ModeConfig, t: float):
    """The command shaper's output at time ``t``: :func:`shaped_command` with the phase's
    leg-length ramp, if it has one (``COMMAND`` layout, a list)."""
    c, ramp = shaped_command(command, mode_state, config)
    if ramp is not None:
        c = _ramp(c, t, ramp)
    return c


@TemplateSystem.define("CommandShaper_", T_list=SCALARS)
def CommandShaper_(T):
    class Impl(LeafSystem_[T]):
        """The scenario's command reshaped for the current mode (memoryless).

        .. pydrake_system::

            name: CommandShaper
            input_ports:
            - command
            - mode
            output_ports:
            - command

        ``command`` in and out: ``COMMAND``; ``mode``: ``MODE_STATE``. In balance mode the
        command passes unchanged (with ``mode`` written in).
        """

        def _construct(self, config: ModeConfig = None, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.config = config or ModeConfig()
            self.command_port = self.DeclareVectorInputPort("command", COMMAND.size)
            self.mode_port = self.DeclareVectorInputPort("mode", MODE_STATE.size)
            self.DeclareVectorOutputPort("command", COMMAND.size, self._calc)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.config, converter=converter)

        def _calc(self, context, output):
            # (in the controller a balancing tick does not evaluate this: add_mode_switches)
            output.SetFromVector(as_array(mode_command(
                self.command_port.Eval(context), self.mode_port.Eval(context), self.config,
                value_of(context.get_time()))))

    return Impl


CommandShaper = CommandShaper_[None]


def passes_stack_torque(mode_state) -> bool:
    """Whether the balance stack's torques go to the motors unchanged in this mode (in
    safe mode the supervisor's safe torques take over downstream)."""
    mode = int(value_of(mode_state[_MODE]))
    if mode in STACK_MODES or mode == MODE["safe"]:
        return True
    return mode == MODE["jump"] and int(value_of(mode_state[MODE_STATE["phase"]])) \
        != PHASE["flight"]


def joint_space_torque(mode_state, estimate, joints, command, config: ModeConfig,
                       stack_torque, link_length: float, wheel_radius: float,
                       estimate_time: float = 0.0, half_track: float = _HALF_TRACK_M,
                       stall_torque: float = _STALL_TORQUE_NM):
    """Six motor torques for the modes the balance stack does not run, each clamped to
    +-``stall_torque``; in crawl each wheel drives at ``speed +- half_track * yaw_rate``."""
    M = MODE_STATE
    if passes_stack_torque(mode_state):
        return list(stack_torque)
    mode = int(value_of(mode_state[M["mode"]]))
    kp, kd = config.joint_kp, config.joint_kd
    if mode == MODE["jump"]:
        kp, kd = config.flight_kp, config.flight_kd
    pitch = estimate[ESTIMATE["pitch"]]
    out = {}
    for side in SIDES:
        hip = joints[JOINTS[f"{side}_hip_angle"]]
        knee = joints[JOINTS[f"{side}_knee_angle"]]
        if mode == MODE["jump"]:  # flight: rods held to the head as at takeoff, legs in
            in_flight = value_of(estimate_time) - value_of(mode_state[M["phase_start_s"]])
            # a jump pulls the legs in for clearance; a flight it did not start (off a
            # step's far side: pulled in, a 3 cm drop landed at 0.10 m and fell) holds
            # them out at the landing length
            retract = in_flight < config.flight_retract_s \
                and value_of(mode_state[M["unplanned"]]) < 0.5
            leg = config.flight_leg_m if retract else config.landing_leg_m
            knee_target = -2.0 * math.acos(min(1.0, leg / (2 * link_length)))
            rod = value_of(mode_state[M[f"hip_hold_{side}"]])
            hip_target = rod - 0.5 * knee_target
        else:  # crawl, recovery: the folded crawl pose, rods at the crawl lean
            knee_target = -2.0 * math.acos(min(1.0, config.crawl_leg_m / (2 * link_length)))
            hip_target = config.crawl_pendulum_rad - value_of(pitch) - 0.5 * knee_target
        out[f"{side}_hip"] = kp * (hip_target - hip) - kd * joints[JOINTS[f"{side}_hip_rate"]]
        out[f"{side}_knee"] = kp * (knee_target - knee) \
            - kd * joints[JOINTS[f"{side}_knee_rate"]]
    for side, sign in zip(SIDES, (-1.0, 1.0), strict=True):
        rate = joints[JOINTS[f"{side}_wheel_rate"]]
        if mode == MODE["crawl"]:  # drive on the wheels and rollers as commanded
            v = command[COMMAND["speed"]] + sign * half_track * command[COMMAND["yaw_rate"]]
            out[f"{side}_wheel"] = config.wheel_speed_gain * (
                v - wheel_radius * (estimate[ESTIMATE["pitch_rate"]] + rate
                                    + joints[JOINTS[f"{side}_hip_rate"]]))
        elif mode == MODE["jump"] and value_of(mode_state[M["unplanned"]]) > 0.5:
            # rolled off a step, the wheels keep turning at the ground speed they left
            # with: stopped in a short drop (off a 3 cm step at 0.8 m/s), they land braked
            # and trip the robot; lifted from standing that speed is zero
            spin = estimate[ESTIMATE["pitch_rate"]] + rate + joints[JOINTS[f"{side}_hip_rate"]]
            out[f"{side}_wheel"] = -config.wheel_damping * (
                spin - value_of(mode_state[M["flight_speed"]]) / wheel_radius)
        else:  # in a jump's flight and in recovery the wheels stop
            out[f"{side}_wheel"] = -config.wheel_damping * rate
    return [clamp(out[n], -stall_torque, stall_torque) for n in ACTUATORS.names]


@TemplateSystem.define("ModeTorque_", T_list=SCALARS)
def ModeTorque_(T):
    class Impl(LeafSystem_[T]):
        """The motor torques of the current mode (memoryless).

        .. pydrake_system::

            name: ModeTorque
            input_ports:
            - stack_torque
            - mode
            - estimate
            - joints
            - command
            output_ports:
            - torque_command

        ``stack_torque``, ``torque_command``: ``ACTUATORS`` (N m); ``mode``:
        ``MODE_STATE``; ``estimate``, ``joints``, ``command``: ``ESTIMATE``, ``JOINTS`` and
        the scenario's ``COMMAND``.
        """

        def _construct(self, config: ModeConfig = None, link_length_m: float = 0.14,
                       wheel_radius_m: float = 0.0935, half_track_m: float = _HALF_TRACK_M,
                       stall_torque_nm: float = _STALL_TORQUE_NM, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.config = config or ModeConfig()
            self.link_length_m, self.wheel_radius_m = link_length_m, wheel_radius_m
            self.half_track_m, self.stall_torque_nm = half_track_m, stall_torque_nm
            self.stack_port = self.DeclareVectorInputPort("stack_torque", ACTUATORS.size)
            self.mode_port = self.DeclareVectorInputPort("mode", MODE_STATE.size)
            self.estimate_port = self.DeclareVectorInputPort("estimate", ESTIMATE.size)
            self.joints_port = self.DeclareVectorInputPort("joints", JOINTS.size)
            self.command_port = self.DeclareVectorInputPort("command", COMMAND.size)
            self.DeclareVectorOutputPort("torque_command", ACTUATORS.size, self._calc)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.config, other.link_length_m, other.wheel_radius_m,
                            other.half_track_m, other.stall_torque_nm, converter=converter)

        def _calc(self, context, output):
            mode_state = self.mode_port.Eval(context)
            if passes_stack_torque(mode_state):  # read no other input
                output.SetFromVector(self.stack_port.Eval(context))
                return
            out = joint_space_torque(
                mode_state, self.estimate_port.Eval(context),
                self.joints_port.Eval(context), self.command_port.Eval(context), self.config,
                self.stack_port.Eval(context), self.link_length_m, self.wheel_radius_m,
                value_of(context.get_time()), self.half_track_m, self.stall_torque_nm)
            output.SetFromVector(as_array(out))

    return Impl


ModeTorque = ModeTorque_[None]
