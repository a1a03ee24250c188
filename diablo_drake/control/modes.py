"""DIABLO's modes beside balance: crawl, stand-up, sit-down, jump, fall recovery, and the
ground-contact estimate that the jump (and a robot lifted off the ground) relies on.

Three systems, so that one held state drives two memoryless maps and the graph has no
algebraic loop:

* :class:`ModeManager` (held, at the controller period): the mode and its phase, the time
  they began, and the ground-contact estimate. Its output is its state.
* ``CommandShaper`` (memoryless, :mod:`diablo_drake.control.mode_outputs`): the scenario's
  command, reshaped for the current phase (the leg-length ramps of stand-up, sit-down and
  the jump's crouch and thrust; speed and yaw rate zeroed while the robot is not balancing)
  with the current mode written into ``COMMAND["mode"]`` and the balance law's reset flag
  ``COMMAND["hold"]``.
* ``ModeTorque`` (memoryless, same module): the balance stack's torques where the stack is
  in charge, and joint-space laws where it is not (crawl, the jump's flight, recovery).

**Ground contact from the leg force** (no contact truth): the motors' torques give the
virtual leg force, ``F = (tau_hip / 2 - tau_knee) / (l sin(knee / 2))`` (the mixer's
VMC map inverted), with which the leg pushes its wheel down. The wheel's own balance gives
the ground's push, ``N = F + m_u (f_z - L'' cos(theta))``: ``f_z`` the IMU's vertical
specific force (g at rest, 0 in free fall) and ``L''`` the leg's acceleration from the
encoders. Standing, each wheel carries F (its share of the body) plus its own weight; in
the air N falls to zero whatever the legs do. Off the ground when both legs together
carry less than ``airborne_fraction`` of the robot's weight for ``airborne_s`` *and* the
accelerometer agrees (free fall, or more than ``lifted_fraction`` of g: held up by a hand):
a wheel hitting a step's edge unloads the legs for ~10 ms as well, while the edge brakes
the body at 0.4-0.5 g. Back on the ground when they carry more than
``touchdown_fraction`` for ``touchdown_s``. A flight that balance did not start (rolled
off a step's far side, lifted) keeps the legs out and the wheels at their ground speed.

**The step reflex** (:mod:`diablo_drake.control.step_reflex`): in balance, wheels stopped
by an edge they cannot climb start the jump with the reflex's short crouch.
"""

# No `from __future__ import annotations`: the config loader (diablo_drake.loader.load)
# reads this module's config dataclasses' real types.

import dataclasses as dc
import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import InputPortIndex, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from diablo_drake.control.antisymmetric import measured_leg_length
from diablo_drake.control.step_reflex import StepReflexConfig, edge_detected, speed_loss
from diablo_drake.fields import at, sibling, spec
from diablo_drake.params import GRAVITY, MAX_DURATION_S
from diablo_drake.signals import ACTUATORS, COMMAND, ESTIMATE, IMU, SIDES, Layout
from diablo_drake.systems import (
    SCALARS,
    StateGroup,
    value_of,
)

MODES = ("balance", "crawl", "stand_up", "sit_down", "jump", "recovery", "safe")
MODE = {name: k for k, name in enumerate(MODES)}
#: Phases of the jump (and of a robot lifted off the ground: flight, then landing).
JUMP_PHASES = ("crouch", "thrust", "flight", "landing")
PHASE = {name: k for k, name in enumerate(JUMP_PHASES)}
#: Modes that rest on the rollers (or are getting on or off them): the rollers may touch
#: the ground and the fall checks (supervisor, truth metrics) do not apply.
SEATED_MODES = tuple(MODE[m] for m in ("crawl", "stand_up", "sit_down", "recovery"))
#: Modes in which the balance stack drives the motors (with the shaped command).
STACK_MODES = {MODE["balance"], MODE["stand_up"], MODE["sit_down"]}

# The manager's state (and output): mode, phase, when each began, the leg length when the
# phase began (the ramps start there), the contact estimate and its filter memory.
MODE_STATE = Layout(
    "mode", "phase", "mode_start_s", "phase_start_s", "phase_start_leg_m", "airborne",
    "air_ticks", "ground_ticks", "force_left", "force_right", "leg_rate_left",
    "leg_rate_right", "last_request", "hip_hold_left", "hip_hold_right", "flown",
    "specific_force", "flight_speed", "unplanned", "edge_ticks", "on_speed_s", "reflex",
)
# Per side, looked up once (the manager runs at 1 kHz): the estimate's knee, the motors'
# hip and knee (the leg force), and the contact estimate's indices in the estimate and the
# manager's state.
_FORCE_SIDES = tuple((ESTIMATE[f"knee_{side}"], ACTUATORS[f"{side}_hip"],
                      ACTUATORS[f"{side}_knee"]) for side in SIDES)
_CONTACT_SIDES = tuple((ESTIMATE[f"leg_rate_{side}"], ESTIMATE[f"pendulum_{side}"],
                        MODE_STATE[f"leg_rate_{side}"], MODE_STATE[f"force_{side}"])
                       for side in SIDES)
# The manager's lookups by name: the layouts' own dicts (no call per lookup, 1 kHz).
_M, _E, _I, _C = MODE_STATE.i, ESTIMATE.i, IMU.i, COMMAND.i
# The route's check of each tick (indices looked up once).
_MODE, _BALANCE = MODE_STATE["mode"], float(MODE["balance"])
# The mode manager's route output: which input of the controller's two mode switches passes
# (add_mode_switches; a PortSwitch's port 0 is its selector). In balance: the command with
# its mode and hold written in, and the balance stack's torques, both through C++, so a
# balancing tick calls neither the command shaper nor the mode torque. In any other mode:
# those two systems.
ROUTE_BALANCE, ROUTE_MODES = 1, 2


# The ranges of ModeConfig's numbers. A phase lasts at least one controller tick (the
# manager counts them; a ramp's leg acceleration divides by its duration squared) and no
# longer than the longest run; a ramp's target is a leg length the balance design covers;
# the crawl's fold lies between the knee's two stops (models/diablo.urdf: -2.8729 rad
# folded, 2 L cos(2.8729 / 2) = 0.0375 m; -0.5851 straight, 0.2681 m).
_PHASE = dict(lo=at("controllers.balance.dt_s", label="controllers.balance.dt_s"),
              hi=MAX_DURATION_S)
_LEG = dict(lo=at("controllers.balance.leg_length_min_m",
                  label="controllers.balance.leg_length_min_m"),
            hi=at("controllers.balance.leg_length_max_m",
                  label="controllers.balance.leg_length_max_m"))
_GAIN = dict(lo=0.0, hi=1e4)  # a joint PD's stiffness (N m/rad), clamped at the stall torque
_DAMPING = dict(lo=0.0, hi=1e3)  # and its damping (N m s/rad)


@dc.dataclass
class ModeConfig:
    """Timings and thresholds of the modes; each number says where it comes from."""

    # The controller period, set by the builder (controllers.balance.dt_s); not a YAML field.
    dt_s: float = dc.field(default=0.001, metadata={"yaml": False})
    initial_mode: str = spec("balance", choices=tuple(sorted(MODE)))
    # Crawl pose: knees on their folded stop, rods at the crawl lean (model/robot.py
    # crawling_state: the folded leg is 0.4 mm longer than the hip's height over the axle).
    crawl_leg_m: float = spec(0.0375, lo=0.0375, hi=0.2681,
                              note="between the knee's folded and straight stops")
    crawl_pendulum_rad: float = spec(-0.147, lo=-1.2, hi=1.2)
    # Stand-up and sit-down ramp the leg length between the crawl and the standing length
    # with the balance stack in charge (2 s [est]: the head leaves the rollers at 0.06 m,
    # a quarter of the way, slowly enough for the balance to take the weight).
    stand_up_s: float = spec(2.0, **_PHASE)
    sit_down_s: float = spec(2.0, **_PHASE)
    standing_leg_m: float = spec(0.20, **_LEG)
    # Head resting on the rollers when the estimated roller clearance is below this.
    seated_clearance_m: float = spec(0.003, lo=0.0, hi=0.1)
    # Jump [est]: crouch to 0.10 m in 0.5 s, thrust with the knees at the envelope until the
    # legs reach takeoff_leg_m, legs pulled in to flight_leg_m in the air, land there with
    # the height PD as the damper and rise back to standing in landing_s.
    crouch_leg_m: float = spec(0.07, **_LEG)
    crouch_s: float = spec(0.5, **_PHASE)
    takeoff_leg_m: float = spec(0.25, **_LEG)
    # m/s^2 leg-acceleration demand: saturates the knees
    thrust_accel: float = spec(200.0, lo=0.0, hi=1e4, unit="m/s^2")
    max_thrust_s: float = spec(0.4, **_PHASE)
    flight_leg_m: float = spec(0.10, **_LEG)
    # ... for this long (about the envelope-limited retraction time, docs/jump.md), then out
    # again to the landing length: the longest stroke the knees' 17 N m can brake the
    # landing over (at 1.5 m/s the body brings ~19 J; ~140 N of net braking force needs
    # ~0.14 m of stroke) while the rollers stay clear at the shortest leg.
    flight_retract_s: float = spec(0.09, **_PHASE)
    landing_leg_m: float = spec(0.22, **_LEG)
    # In the air the knees pull the legs in as fast as the envelope allows (stiff PD: it
    # saturates at the 17 N m stall), the hips hold the rods as at takeoff.
    flight_kp: float = spec(150.0, **_GAIN, unit="N m/rad")
    flight_kd: float = spec(3.0, **_DAMPING, unit="N m s/rad")
    # A thrust that never left the ground (contact estimate) lands after this long.
    max_flight_s: float = spec(0.3, **_PHASE)
    landing_s: float = spec(1.0, **_PHASE)
    # Contact [est]: below 25 % of the weight for 10 ms is airborne (a running robot's legs
    # never unload that far: the built-in scenarios' minimum is above 60 %), above 50 %
    # for 5 ms is back on the ground.
    airborne_fraction: float = spec(0.25, lo=0.0, hi=1.0, lo_open=True, note="of the weight")
    touchdown_fraction: float = spec(0.5, lo=0.0, hi=1.0, lo_open=True, note="of the weight")
    airborne_s: float = spec(0.010, **_PHASE)
    touchdown_s: float = spec(0.005, **_PHASE)
    # low-pass on the ground-force estimate (encoder noise)
    force_filter_s: float = spec(0.01, lo=0.0, hi=10.0, lo_open=True)
    # ... and unloaded legs mean airborne only if the body does not feel the legs' push
    # either: the accelerometer (|specific force|, same low-pass) reads free fall, below
    # freefall_fraction of g (thrown, jumped, dropped), or at least lifted_fraction of g
    # with the legs unloaded (held up by a hand: 250 N on the head reads 1.18 g). Rolling
    # into a 4 cm step at 0.8 m/s unloads the legs to 16 % of the weight for ~10 ms while
    # the edge brakes the body at 0.4-0.5 g: that is neither, and it is not a flight.
    freefall_fraction: float = spec(0.25, lo=0.0, hi=1.0, lo_open=True, hi_open=True,
                                    note="of g")
    lifted_fraction: float = spec(0.8, lo=sibling("freefall_fraction"), hi=10.0, lo_open=True,
                                  note="of g")
    # Joint-space PD for the crawl, the flight and recovery [est]: stiff enough to hold the
    # folded legs against their weight (about 1 N m), soft enough not to kick.
    joint_kp: float = spec(30.0, **_GAIN, unit="N m/rad")
    joint_kd: float = spec(1.5, **_DAMPING, unit="N m s/rad")
    # N m per m/s of wheel speed error in crawl
    wheel_speed_gain: float = spec(8.0, lo=0.0, hi=1e3, unit="N s")
    wheel_damping: float = spec(0.3, **_DAMPING, unit="N m s/rad")  # the wheels stop in the air
    # Recovery: after a fall, if the head lies level on its rollers, fold the legs
    # (recovery_s) and stand up; on its side or nose it stays safe.
    recovery_s: float = spec(1.5, **_PHASE)
    recovery_max_tilt_rad: float = spec(0.35, lo=0.0, hi=math.pi / 2, lo_open=True)
    # The step reflex (control/step_reflex.py): a hop when the wheels hit an edge they
    # cannot climb.
    step_reflex: StepReflexConfig = dc.field(default_factory=StepReflexConfig)


def leg_forces(estimate, torque, link_length: float) -> list:
    """The virtual leg force per side from the motors' torques (VMC map inverted)."""
    out = []
    for i_knee, i_hip_out, i_knee_out in _FORCE_SIDES:
        lever = link_length * math.sin(0.5 * value_of(estimate[i_knee]))
        lever = lever if abs(lever) > 1e-3 else -1e-3  # the knee never straightens fully
        out.append((0.5 * torque[i_hip_out] - torque[i_knee_out]) / lever)
    return out


class ModeLaw:
    """The mode manager's law: the contact estimate and the transitions, on plain values.
    :class:`ModeManager` holds its state and calls :meth:`step` at each tick; the MuJoCo
    loop (``diablo_drake/mujoco/loop.py``) calls the same object.

    ``link_length_m``: the thigh and shin length (the VMC map); ``unsprung_mass_kg``: a
    wheel's mass; ``weight_n``: the robot's weight the legs carry standing."""

    def __init__(self, config: ModeConfig = None, link_length_m: float = 0.14,
                 unsprung_mass_kg: float = 2.95, weight_n: float = 224.6):
        self.config = config or ModeConfig()
        self.link_length_m = link_length_m
        self.unsprung_mass_kg = unsprung_mass_kg
        self.weight_n = weight_n

    def initial_state(self) -> np.ndarray:
        """The state at the start: the configured mode, no request, at rest on the legs."""
        initial = np.zeros(MODE_STATE.size)
        initial[MODE_STATE["mode"]] = MODE[self.config.initial_mode]
        initial[MODE_STATE["last_request"]] = -1.0
        initial[MODE_STATE["specific_force"]] = GRAVITY  # at rest
        initial[MODE_STATE["force_left"]] = initial[MODE_STATE["force_right"]] = \
            0.5 * self.weight_n
        return initial

    # The transitions are decisions on doubles (their derivatives are zero almost
    # everywhere); the force estimate and its filter carry the scalar type.
    def step(self, t, s, estimate, command, torque, status, imu):
        """The state (``MODE_STATE``, a list) after the tick at ``t`` from ``s``, on the
        inputs of :class:`ModeManager`'s ports (``ESTIMATE``, the speed-shaped ``COMMAND``,
        the measured torques, the supervisor's status, ``IMU``)."""
        cfg, M = self.config, _M
        # a list of Python floats (AutoDiffXd): cheaper entry reads than an array
        s = s.tolist() if isinstance(s, np.ndarray) else list(s)
        dt = cfg.dt_s
        # ---- contact estimate
        forces = leg_forces(estimate, torque, self.link_length_m)
        pitch = value_of(estimate[_E["pitch"]])  # + tips the nose down, about +y
        f_z = (-math.sin(pitch) * imu[_I["accel_x"]]
               + math.cos(pitch) * imu[_I["accel_z"]])
        a = dt / (cfg.force_filter_s + dt)
        ground = []
        for force, (i_rate, i_rod, m_rate, m_force) in zip(
                forces, _CONTACT_SIDES, strict=True):
            rate = estimate[i_rate]
            accel = (rate - s[m_rate]) / dt
            s[m_rate] = rate
            theta = value_of(estimate[i_rod])
            raw = force + self.unsprung_mass_kg * (f_z - accel * math.cos(theta))
            # one low-pass on the whole balance: F and L'' stay consistent (a filter on
            # L'' alone lags the motors' F and reads a retracting leg as a landing)
            ground.append(s[m_force] + a * (raw - s[m_force]))
            s[m_force] = ground[-1]
        load = value_of(ground[0] + ground[1]) / self.weight_n
        f = math.sqrt(sum(value_of(imu[_I[k]]) ** 2
                          for k in ("accel_x", "accel_y", "accel_z")))
        s[M["specific_force"]] = value_of(s[M["specific_force"]]) \
            + a * (f - value_of(s[M["specific_force"]]))
        f_g = value_of(s[M["specific_force"]]) / GRAVITY
        # the accelerometer agrees with a flight: free fall, or lifted (held up by a hand)
        imu_allows_airborne = f_g < cfg.freefall_fraction or f_g >= cfg.lifted_fraction
        airborne = value_of(s[M["airborne"]]) > 0.5
        if int(value_of(s[M["mode"]])) not in (MODE["balance"], MODE["jump"]):
            # seated or fallen: the rollers or the head carry the weight, not the legs
            s[M["airborne"]] = s[M["air_ticks"]] = s[M["ground_ticks"]] = 0.0
        elif airborne:
            s[M["ground_ticks"]] = s[M["ground_ticks"]] + 1 \
                if load > cfg.touchdown_fraction else 0
            if value_of(s[M["ground_ticks"]]) * dt >= cfg.touchdown_s:
                s[M["airborne"]], s[M["ground_ticks"]] = 0.0, 0.0
        else:
            s[M["air_ticks"]] = s[M["air_ticks"]] + 1 \
                if load < cfg.airborne_fraction and imu_allows_airborne else 0
            if value_of(s[M["air_ticks"]]) * dt >= cfg.airborne_s:
                s[M["airborne"]], s[M["air_ticks"]] = 1.0, 0.0
        self._transition(t, s, estimate, command, status)
        return s

    def _edge(self, t, s, estimate, command):
        """The step reflex's decision, confirmed over ``step_reflex.confirm_s``."""
        cfg, M = self.config.step_reflex, _M
        v_cmd = command[_C["speed"]]
        loss = speed_loss(cfg, v_cmd, estimate[_E["speed"]])
        if loss < 0.5 * cfg.speed_loss_fraction:
            s[M["on_speed_s"]] = t
        hit = edge_detected(cfg, loss, v_cmd, estimate[_E["pitch_rate"]],
                            t - value_of(s[M["on_speed_s"]]))
        s[M["edge_ticks"]] = value_of(s[M["edge_ticks"]]) + 1.0 if hit else 0.0
        return value_of(s[M["edge_ticks"]]) * self.config.dt_s >= cfg.confirm_s - 1e-9

    def _enter(self, t, s, mode, phase, estimate):
        M = _M
        L = measured_leg_length(estimate)
        if mode != value_of(s[M["mode"]]):
            s[M["mode_start_s"]] = t
        s[M["mode"]], s[M["phase"]] = float(mode), float(phase)
        s[M["phase_start_s"]], s[M["phase_start_leg_m"]] = t, L
        s[M["flown"]] = 0.0  # set once the contact estimate sees this phase airborne
        s[M["unplanned"]] = 0.0  # a flight the jump did not start (set by the caller)
        if mode != MODE["jump"]:
            s[M["reflex"]] = 0.0  # the reflex's hop is over
        # the wheels keep the ground speed they leave it with (land rolling, not braked)
        s[M["flight_speed"]] = value_of(estimate[_E["speed"]])
        for side in SIDES:  # the hips hold the rods where they are (flight)
            s[M[f"hip_hold_{side}"]] = value_of(estimate[_E[f"pendulum_{side}"]]) \
                - value_of(estimate[_E["pitch"]])

    def _transition(self, t, s, estimate, command, status):
        cfg, M = self.config, _M
        mode, phase = int(value_of(s[M["mode"]])), int(value_of(s[M["phase"]]))
        in_phase = t - value_of(s[M["phase_start_s"]])
        leg = measured_leg_length(estimate)
        airborne = value_of(s[M["airborne"]]) > 0.5
        if airborne:
            s[M["flown"]] = 1.0
        request = int(round(value_of(command[_C["mode_request"]])))
        new_request = request != int(value_of(s[M["last_request"]]))
        s[M["last_request"]] = float(request)
        safe = value_of(status[0]) > 0.5
        # ---- a fall (the supervisor latched): recovery if the head lies level
        if safe and mode not in (MODE["recovery"], MODE["safe"], MODE["crawl"]):
            self._enter(t, s, MODE["safe"], 0, estimate)
            return
        if mode == MODE["safe"]:
            level = (abs(value_of(estimate[_E["pitch"]])) < cfg.recovery_max_tilt_rad
                     and abs(value_of(estimate[_E["roll"]]))
                     < cfg.recovery_max_tilt_rad)
            rates = max(abs(value_of(estimate[_E[k]]))
                        for k in ("pitch_rate", "roll_rate", "speed"))
            if level and rates < 0.05 and t - value_of(s[M["mode_start_s"]]) > 0.5:
                self._enter(t, s, MODE["recovery"], 0, estimate)
            return
        # ---- requests from the scenario
        if new_request and request >= 0:
            allowed = {MODE["stand_up"]: (MODE["crawl"],),
                       MODE["sit_down"]: (MODE["balance"],),
                       MODE["jump"]: (MODE["balance"],),
                       MODE["crawl"]: (MODE["crawl"],),
                       MODE["balance"]: (MODE["balance"],)}
            if mode in allowed.get(request, ()):
                self._enter(t, s, request, PHASE["crouch"], estimate)
                return
        # ---- automatic transitions
        if mode == MODE["stand_up"] and in_phase >= cfg.stand_up_s:
            self._enter(t, s, MODE["balance"], 0, estimate)
        elif mode == MODE["sit_down"] and in_phase >= cfg.sit_down_s:
            self._enter(t, s, MODE["crawl"], 0, estimate)
        elif mode == MODE["recovery"] and in_phase >= cfg.recovery_s:
            self._enter(t, s, MODE["stand_up"], 0, estimate)
        elif mode == MODE["balance"] and self._edge(t, s, estimate, command):
            # the step reflex: a hop, with its own (almost empty) crouch
            self._enter(t, s, MODE["jump"], PHASE["crouch"], estimate)
            s[M["reflex"]] = 1.0
        elif mode == MODE["balance"] and airborne:
            # lifted, thrown, or rolled off a step: hold the legs out, land
            self._enter(t, s, MODE["jump"], PHASE["flight"], estimate)
            s[M["unplanned"]] = 1.0
        elif mode == MODE["jump"]:
            crouch_s = cfg.step_reflex.crouch_s if value_of(s[M["reflex"]]) > 0.5 \
                else cfg.crouch_s
            if phase == PHASE["crouch"] and in_phase >= crouch_s:
                self._enter(t, s, MODE["jump"], PHASE["thrust"], estimate)
            elif phase == PHASE["thrust"] and (airborne or leg >= cfg.takeoff_leg_m
                                               or in_phase >= cfg.max_thrust_s):
                self._enter(t, s, MODE["jump"], PHASE["flight"], estimate)
            elif phase == PHASE["flight"] and not airborne and (
                    value_of(s[M["flown"]]) > 0.5 or in_phase > cfg.max_flight_s):
                self._enter(t, s, MODE["jump"], PHASE["landing"], estimate)
            elif phase == PHASE["landing"] and in_phase >= cfg.landing_s:
                self._enter(t, s, MODE["balance"], 0, estimate)


@TemplateSystem.define("ModeManager_", T_list=SCALARS)
def ModeManager_(T):
    class Impl(LeafSystem_[T]):
        """The mode and phase, transitions, and the ground-contact estimate (held).

        .. pydrake_system::

            name: ModeManager
            input_ports:
            - estimate
            - command
            - torque
            - supervisor_status
            - imu
            output_ports:
            - mode
            - route

        ``estimate``: ``ESTIMATE``; ``command``: the scenario's ``COMMAND`` (its
        ``mode_request``, a ``MODES`` code or -1); ``torque``: the motors' torques
        (``ACTUATORS``, N m); ``supervisor_status``: the supervisor's ``[safe, reason,
        since]`` (zeros if there is none); ``imu``: ``IMU`` (the contact estimate's vertical
        specific force); ``mode``: ``MODE_STATE``; ``route``: an ``InputPortIndex``,
        ``ROUTE_BALANCE`` in balance mode and ``ROUTE_MODES`` otherwise (the selector of
        :func:`add_mode_switches`).
        """

        def _construct(self, config: ModeConfig = None, link_length_m: float = 0.14,
                       unsprung_mass_kg: float = 2.95, weight_n: float = 224.6,
                       converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.config = config or ModeConfig()
            self.link_length_m = link_length_m
            self.unsprung_mass_kg = unsprung_mass_kg
            self.weight_n = weight_n
            self.estimate_port = self.DeclareVectorInputPort("estimate", ESTIMATE.size)
            self.command_port = self.DeclareVectorInputPort("command", COMMAND.size)
            self.torque_port = self.DeclareVectorInputPort("torque", ACTUATORS.size)
            self.status_port = self.DeclareVectorInputPort("supervisor_status", 3)
            self.imu_port = self.DeclareVectorInputPort("imu", IMU.size)
            self.law = ModeLaw(self.config, link_length_m, unsprung_mass_kg, weight_n)
            self.state = self.DeclareDiscreteState(self.law.initial_state())
            self.state_groups = {self.state: StateGroup("mode", tuple(MODE_STATE.names))}
            self.DeclarePeriodicDiscreteUpdateEvent(self.config.dt_s, 0.0, self._update)
            self.DeclareStateOutputPort("mode", self.state)
            self.DeclareAbstractOutputPort(
                "route", lambda: AbstractValue.Make(InputPortIndex(ROUTE_BALANCE)),
                self._calc_route,
                prerequisites_of_calc={self.discrete_state_ticket(self.state)})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.config, other.link_length_m, other.unsprung_mass_kg,
                            other.weight_n, converter=converter)

        def _calc_route(self, context, output):
            mode = value_of(context.get_discrete_state(self.state).GetAtIndex(_MODE))
            output.set_value(_ROUTES[mode == _BALANCE])

        def _update(self, context, discrete_state):
            s = context.get_discrete_state(self.state).CopyToVector()
            # Lists of Python floats (AutoDiffXd for that T): cheaper entry reads and
            # scalar arithmetic than numpy scalars, the same rounding.
            new = self.step(value_of(context.get_time()), s,
                            self.estimate_port.Eval(context).tolist(),
                            self.command_port.Eval(context).tolist(),
                            self.torque_port.Eval(context).tolist(),
                            self.status_port.Eval(context).tolist(),
                            self.imu_port.Eval(context).tolist())
            discrete_state.get_mutable_vector(self.state).SetFromVector(new)

        def step(self, t, s, estimate, command, torque, status, imu):
            """One tick of the law (:meth:`ModeLaw.step`), in the system's scalar type."""
            s = self.law.step(t, s, estimate, command, torque, status, imu)
            if T is float:  # already floats (1 us a tick saved on the copy)
                return s
            return [v if not isinstance(v, float) else T(v) for v in s]

    return Impl


ModeManager = ModeManager_[None]
_ROUTES = {True: InputPortIndex(ROUTE_BALANCE), False: InputPortIndex(ROUTE_MODES)}
