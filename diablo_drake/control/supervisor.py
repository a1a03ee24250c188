"""The safety supervisor between the controller and the motors.

Normal mode passes the controller's torque command through unchanged (the map is the
identity, so it adds no delay to the loop). Every ``check_period_s`` it checks, from what
the micro-controller knows (the estimate, the sensor frames and the command, never the
plant's truth):

* **fall**: a rod (pendulum) tilted beyond ``max_pendulum_rad``, the head's pitch or roll
  beyond its command by ``max_pitch_error_rad`` / ``max_roll_error_rad``, or the head's
  lowest roller estimated within ``min_clearance_m`` of the ground (wheel radius + leg
  length x cos(rod) + the roller's height under the hips at this pitch);
* **watchdog**: an estimate, torque command or operator command (the controller's
  ``command`` input, before any shaping) that is not finite, or an estimate, an IMU frame
  or a motor driver's rate repeated bit for bit for ``stale_s`` (a real sensor's noise
  never repeats a frame; off when the simulated sensors are noise-free, whose frames can
  repeat at rest). The rate is the encoder's tell: a stuck encoder's count stops moving,
  so its driver's rate reads exactly zero (or repeats), in every mode and from t = 0,
  while a moving or resting joint's rate carries the driver's noise. Its count alone
  cannot tell: at rest a healthy encoder repeats its count too. Without sensor noise a
  stuck encoder at rest is indistinguishable from a joint at rest, and the check is off.

Any of these latches **safe mode** (a real robot needs a reset to leave it): every joint
and wheel is velocity-damped, ``tau = -c * rate``, limited to ``safe_torque_nm``, from the
encoders' rates, so the robot sits down on its rollers instead of driving or kicking; a
non-finite rate gives zero torque.

The torque path is chosen by the ``torque_route`` output (the controller's command or the
safe torque), recomputed at each check (its only prerequisite is the status), not every
tick. In the controller diagram a C++ ``PortSwitch`` reads it (:func:`add_supervisor`), so
a balancing tick makes no Python call for the supervisor: its checks run every
``check_period_s`` on the values it already has.
A command that is not finite trips the supervisor at its next check ("torque command not
finite"); until then the motors' drives refuse it (:func:`diablo_drake.hardware.motor.
available_torque`: zero torque), so no NaN reaches the station's plant. The controller's
own ``torque_command`` output can therefore be non-finite for up to ``check_period_s``: a
plant of one's own must refuse it as the station's drives do.
"""

# No `from __future__ import annotations`: the config loader (diablo_drake.loader.load)
# reads this module's config dataclasses' real types.

import dataclasses as dc
import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import InputPortIndex, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from diablo_drake.control.modes import MODE, SEATED_MODES
from diablo_drake.fields import at, spec
from diablo_drake.params import Geometry
from diablo_drake.signals import ACTUATORS, COMMAND, ESTIMATE, IMU, JOINTS, SIDES
from diablo_drake.systems import SCALARS, StateGroup, add_port_switch, as_array, clamp, value_of

#: Why safe mode was entered (the ``status`` output's code; 0: still normal).
REASONS = (
    "",
    "pendulum beyond its limit",
    "pitch away from its command",
    "roll away from its command",
    "head near the ground",
    "estimate not finite",
    "estimate stale",
    "imu stale",
    "torque command not finite",
    "operator command not finite",
    *(f"{name} encoder stale" for name in ACTUATORS.names),
)
_CODE = {name: k for k, name in enumerate(REASONS)}

# Two state groups. Status: [safe, reason, entered at (s; -1: never)], the status output
# itself (a state output port: no Python call to read it). Watchdog: [stale estimate ticks,
# stale IMU ticks], then the previous estimate and IMU frame (for the staleness check), then
# each motor's stale rate ticks and its previous rate (ACTUATORS' order).
_SAFE, _REASON, _T_SAFE = range(3)
_N_EST, _N_IMU = range(2)
_HEAD = 2
_EST = slice(_HEAD, _HEAD + ESTIMATE.size)
_IMU = slice(_EST.stop, _EST.stop + IMU.size)
_N_RATE = slice(_IMU.stop, _IMU.stop + ACTUATORS.size)
_RATE = slice(_N_RATE.stop, _N_RATE.stop + ACTUATORS.size)
_WATCHDOG_SIZE = _RATE.stop
WATCHDOG_STATE_FIELDS = ("stale_estimate_ticks", "stale_imu_ticks",
                         *(f"last_{n}" for n in ESTIMATE.names),
                         *(f"last_{n}" for n in IMU.names),
                         *(f"stale_{n}_rate_ticks" for n in ACTUATORS.names),
                         *(f"last_{n}_rate" for n in ACTUATORS.names))
_J_RATES = tuple(JOINTS[f"{name}_rate"] for name in ACTUATORS.names)
STATUS = ("safe", "reason", "safe_since_s")  # the status output's entries
# With thermal derating on (robot.motor.thermal.derate) the status goes on: the least
# envelope scale the drivers report (1: none) and when derating began (-1: not derating).
DERATE_STATUS = ("derate_scale", "derated_since_s")
# The torque_route output, which torque goes to the motors: the index of that input port of
# add_supervisor's PortSwitch (its port 0 is the selector).
ROUTE_COMMAND, ROUTE_SAFE = 1, 2

# Indices looked up once (the checks run at 1 kHz).
_E_PITCH, _E_ROLL = ESTIMATE["pitch"], ESTIMATE["roll"]
_E_PENDULUM = tuple(ESTIMATE[f"pendulum_{s}"] for s in SIDES)
_E_LEG = tuple(ESTIMATE[f"leg_length_{s}"] for s in SIDES)
_C_PITCH, _C_ROLL, _C_MODE = COMMAND["pitch"], COMMAND["roll"], COMMAND["mode"]


@dc.dataclass
class SupervisorConfig:
    """Thresholds and the safe mode's damping."""

    # The controller period, set by the builder (controllers.balance.dt_s); not a YAML field.
    dt_s: float = dc.field(default=0.001, metadata={"yaml": False})
    # The rods' tilt from vertical [est]: the paper balances "within about 30 deg"
    # (0.52 rad); 0.8 rad (46 deg) is above every lean a built-in scenario asks for (trim
    # -0.085 rad, 2 m/s leans ~0.2 rad). It is not the controller's limit: without the
    # supervisor the balance recovers initial tilts to 0.92..1.14 rad (`diablo-drake roa`,
    # "no supervisor"); we trip earlier on purpose, where the recovery already needs the
    # wheels near their stall torque and a misjudged estimate would throw the robot.
    max_pendulum_rad: float = spec(0.8, lo=0.0, hi=100.0, lo_open=True)
    # Head attitude against its command [est]: commands move the head up to 1 rad (pitch
    # hold), so the test is on the error; 0.6 rad is several times the largest error of
    # the built-in scenarios, and beyond it the head is being thrown, not steered.
    max_pitch_error_rad: float = spec(0.6, lo=0.0, hi=100.0, lo_open=True)
    max_roll_error_rad: float = spec(0.5, lo=0.0, hi=100.0, lo_open=True)
    # Estimated roller clearance [est]: at the shortest leg (0.06 m) and level head the
    # rollers clear the ground by 23 mm; 5 mm means the head is about to land.
    min_clearance_m: float = spec(0.005, lo=0.0, hi=100.0)
    # A frame repeated for 20 ms [est]: longer than any sensor delay the loop tolerates
    # (the Monte Carlo draws up to 10 ms), short against the ~0.3 s fall time constant.
    stale_s: float = spec(0.02, lo=0.0, hi=100.0, lo_open=True)
    check_stale: bool = True
    # How often the checks run [est]: every 10 ms, a whole number of controller periods
    # (rounded). A fall takes ~0.3 s to develop and the staleness test counts seconds, so a
    # trip comes at most 9 ms later than a check every tick would give; the checks then
    # cost a tenth (docs/performance.md). Until a non-finite command trips it, the drives
    # refuse that command (zero torque).
    # No faster than the controller; a period above stale_s sees a stale frame at the first
    # check after it (stale_ticks is then 1).
    check_period_s: float = spec(0.01, lo=at("controllers.balance.dt_s"), hi=0.1,
                                 note="rounded to whole controller periods")
    # Safe-mode damping [est]: 0.5 N m s/rad stops a wheel at 1 m/s (10.7 rad/s) with
    # 5 N m; 2 N m s/rad lets the legs fold under the 20 kg head at a few rad/s.
    wheel_damping_nms: float = spec(0.5, lo=0.0, hi=100.0)
    joint_damping_nms: float = spec(2.0, lo=0.0, hi=100.0)
    # A third of the 17 N m stall: enough to damp, too little to throw the robot.
    safe_torque_nm: float = spec(5.0, lo=0.0, hi=100.0, lo_open=True)

    @property
    def check_period(self) -> float:
        """The checks' period: ``check_period_s`` as a whole number of controller periods."""
        return max(1, round(self.check_period_s / self.dt_s)) * self.dt_s

    @property
    def stale_ticks(self) -> int:
        """Checks in a row that see the same frame before it counts as stale."""
        return max(1, round(self.stale_s / self.check_period))


def estimated_clearance(estimate, geometry: Geometry) -> float:
    """The lowest roller's height above flat ground, from the estimate (m)."""
    pitch = value_of(estimate[_E_PITCH])
    hip = min(value_of(estimate[i_leg]) * math.cos(value_of(estimate[i_rod]))
              for i_leg, i_rod in zip(_E_LEG, _E_PENDULUM, strict=True))
    # roller axle (x, z) in the head frame, pitched by +pitch about +y: z' = -x sin + z cos
    drop = min(-x * math.sin(pitch) + geometry.roller_z_m * math.cos(pitch)
               for x in geometry.roller_x_m)
    return geometry.wheel_radius_m + hip + drop - geometry.roller_radius_m


def fall_reason(estimate, command, config: SupervisorConfig, geometry: Geometry) -> str:
    """The first fall test the estimate fails ('' if none). Not while seated: the crawl,
    stand-up, sit-down and recovery put the head on its rollers and the rods far over on
    purpose (``COMMAND["mode"]``, written by the mode manager's shaper; -1: none). The
    jump stays watched (its flight and landing keep well inside these limits), so motors
    that die and let the legs fold, which the contact estimate reads as a lift-off, still
    end in safe mode."""
    if round(value_of(command[_C_MODE])) in SEATED_MODES:
        return ""
    if max(abs(value_of(estimate[i])) for i in _E_PENDULUM) > config.max_pendulum_rad:
        return "pendulum beyond its limit"
    if abs(value_of(estimate[_E_PITCH]) - value_of(command[_C_PITCH])) \
            > config.max_pitch_error_rad:
        return "pitch away from its command"
    if abs(value_of(estimate[_E_ROLL]) - value_of(command[_C_ROLL])) \
            > config.max_roll_error_rad:
        return "roll away from its command"
    if estimated_clearance(estimate, geometry) < config.min_clearance_m:
        return "head near the ground"
    return ""


def _finite(values) -> bool:
    if isinstance(values, np.ndarray):  # Python scalars iterate faster than numpy's
        values = values.tolist()
    try:  # floats, the common case
        return all(map(math.isfinite, values))
    except TypeError:  # AutoDiffXd
        return all(math.isfinite(value_of(v)) for v in values)


@TemplateSystem.define("SafetySupervisor_", T_list=SCALARS)
def SafetySupervisor_(T):
    class Impl(LeafSystem_[T]):
        """Fall detection, watchdog and the damped safe mode.

        .. pydrake_system::

            name: SafetySupervisor
            input_ports:
            - torque_command
            - estimate
            - command
            - joints
            - imu
            - operator_command (optional)
            - motor_derate (with derate)
            output_ports:
            - status
            - torque_route
            - safe_torque

        ``torque_command``: ``ACTUATORS`` (N m), the controller's command, checked (the
        motors' torque is the output of :func:`add_supervisor`'s switch, which this
        routes); ``estimate``, ``command``, ``joints``, ``imu``: what the controller reads
        (``ESTIMATE``, ``COMMAND``, ``JOINTS``, ``IMU``); ``status``: ``STATUS`` (safe 0/1,
        the ``REASONS`` code, the time safe mode began or -1); ``torque_route``: an
        ``InputPortIndex``, ``ROUTE_COMMAND`` in normal mode and ``ROUTE_SAFE`` in safe mode
        (the selector of :func:`add_supervisor`'s switch); ``safe_torque``: the damped
        safe-mode torques, from the joints' rates. The status is discrete state updated
        every ``check_period_s``; the outputs are memoryless maps of it and of the inputs.
        With ``derate`` (thermal derating on) ``motor_derate`` carries the drivers' envelope
        scales and the status goes on with ``DERATE_STATUS``, the least of them and since
        when it has been under 1 (unconnected: 1).
        """

        def _construct(self, config: SupervisorConfig = None, geometry: Geometry = None,
                       derate: bool = False, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.config = config or SupervisorConfig()
            self.geometry = geometry or Geometry()
            self.derate = bool(derate)
            # Lists of Python floats in the update: this runs at every check, and elementwise
            # list work is several times cheaper than small numpy arrays (same values, same
            # tests). The state is stored back as constants: the mode is a decision, it
            # carries no derivative.
            self._values = np.ndarray.tolist if T is float else \
                (lambda a: [value_of(v) for v in a.tolist()])
            self._constants = np.array if T is float else \
                (lambda v: np.array([T(x) for x in v]))
            self.torque_port = self.DeclareVectorInputPort("torque_command", ACTUATORS.size)
            self.estimate_port = self.DeclareVectorInputPort("estimate", ESTIMATE.size)
            self.command_port = self.DeclareVectorInputPort("command", COMMAND.size)
            self.joints_port = self.DeclareVectorInputPort("joints", JOINTS.size)
            self.imu_port = self.DeclareVectorInputPort("imu", IMU.size)
            # The command as the controller received it: a NaN field must trip the checks
            # even where shaping turns it into a finite one (the speed shaper's clamps read
            # a NaN speed error as the largest deceleration). Unconnected: not checked.
            self.operator_port = self.DeclareVectorInputPort("operator_command", COMMAND.size)
            status_names, initial = STATUS, [0.0, 0.0, -1.0]
            if self.derate:  # the drivers' envelope scales (MotorThermal's derate)
                self.derate_port = self.DeclareVectorInputPort("motor_derate", ACTUATORS.size)
                status_names, initial = STATUS + DERATE_STATUS, initial + [1.0, -1.0]
            self.status_state = self.DeclareDiscreteState(np.array(initial))
            # no frame yet: NaN never equals a reading, so a frame stuck from t = 0 counts
            # from its first check, as one stuck later does
            watchdog = np.zeros(_WATCHDOG_SIZE)
            watchdog[_EST] = watchdog[_IMU] = watchdog[_RATE] = math.nan
            self.watchdog_state = self.DeclareDiscreteState(watchdog)
            self.state_groups = {self.status_state: StateGroup("status", status_names),
                                 self.watchdog_state: StateGroup("watchdog",
                                                                 WATCHDOG_STATE_FIELDS)}
            self.DeclarePeriodicDiscreteUpdateEvent(self.config.check_period, 0.0,
                                                    self._update)
            status = {self.discrete_state_ticket(self.status_state)}
            self.DeclareStateOutputPort("status", self.status_state)
            # Recomputed at each check (after the status update), not every tick.
            self.DeclareAbstractOutputPort(
                "torque_route", lambda: AbstractValue.Make(InputPortIndex(ROUTE_COMMAND)),
                self._calc_route, prerequisites_of_calc=status)
            self.DeclareVectorOutputPort(
                "safe_torque", ACTUATORS.size,
                lambda context, output: output.SetFromVector(
                    as_array(self.safe_torque(self.joints_port.Eval(context)))),
                prerequisites_of_calc={self.joints_port.ticket()})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.config, other.geometry, other.derate,
                            converter=converter)

        def safe_torque(self, joints):
            """Velocity damping from the encoders' rates, limited; 0 for a bad rate."""
            cfg = self.config
            out = []
            for name in ACTUATORS.names:
                rate = joints[JOINTS[f"{name}_rate"]]
                c = cfg.wheel_damping_nms if name.endswith("wheel") else cfg.joint_damping_nms
                if not math.isfinite(value_of(rate)):
                    out.append(T(0.0))
                    continue
                out.append(clamp(-c * rate, -cfg.safe_torque_nm, cfg.safe_torque_nm))
            return out

        def _calc_route(self, context, output):
            safe = context.get_discrete_state(self.status_state).GetAtIndex(_SAFE)
            output.set_value(InputPortIndex(ROUTE_SAFE if value_of(safe) == 1.0
                                            else ROUTE_COMMAND))

        def _update(self, context, discrete_state):
            cfg = self.config
            values = self._values
            status = values(context.get_discrete_state(self.status_state).CopyToVector())
            old = values(context.get_discrete_state(self.watchdog_state).CopyToVector())
            est_v = values(self.estimate_port.Eval(context))
            imu_v = values(self.imu_port.Eval(context))
            joints = values(self.joints_port.Eval(context))
            rates = [joints[i] for i in _J_RATES]
            n_est, n_imu, n_rate = old[_N_EST], old[_N_IMU], old[_N_RATE]
            if cfg.check_stale:
                # list == on fresh float lists is np.array_equal: no entry is the same
                # object as its old one, so a NaN never equals itself
                n_est = n_est + 1.0 if est_v == old[_EST] else 0.0
                n_imu = n_imu + 1.0 if imu_v == old[_IMU] else 0.0
                n_rate = [n + 1.0 if r == r_old else 0.0
                          for n, r, r_old in zip(n_rate, rates, old[_RATE], strict=True)]
            watchdog = [n_est, n_imu, *est_v, *imu_v, *n_rate, *rates]
            new = None  # the status, if it changes (most ticks it does not)
            if status[_SAFE] == 1.0:
                if value_of(self.command_port.Eval(context)[_C_MODE]) == MODE["recovery"]:
                    # the mode manager found the robot at rest, level on its rollers, and
                    # takes it from here (fold, stand up); the watchdog stays on
                    new = [0.0, status[_REASON], status[_T_SAFE]]
            elif status[_SAFE] == 0.0:
                reason = self._check(context, est_v, n_est, n_imu, n_rate)
                if reason:
                    new = [1.0, float(_CODE[reason]), value_of(context.get_time())]
            if self.derate:
                new = self._derating(context, status, new)
            constants = self._constants
            discrete_state.set_value(self.watchdog_state, constants(watchdog))
            if new is not None:
                discrete_state.set_value(self.status_state, constants(new))

        def _derating(self, context, status, new):
            """The status with the drivers' least envelope scale and its start appended
            (None: unchanged)."""
            scale = min(self._values(self.derate_port.Eval(context))) \
                if self.derate_port.HasValue(context) else 1.0
            since = -1.0 if scale >= 1.0 else \
                (status[4] if status[4] >= 0.0 else value_of(context.get_time()))
            head = status[:3] if new is None else new
            if new is None and [scale, since] == status[3:]:
                return None
            return head + [scale, since]

        def _check(self, context, estimate, n_est, n_imu, n_rate) -> str:
            cfg = self.config
            if not _finite(estimate):
                return "estimate not finite"
            if not _finite(self.torque_port.Eval(context)):
                return "torque command not finite"
            if self.operator_port.HasValue(context) and \
                    not _finite(self.operator_port.Eval(context)):
                return "operator command not finite"
            if n_est >= cfg.stale_ticks:
                return "estimate stale"
            if n_imu >= cfg.stale_ticks:
                return "imu stale"
            for name, n in zip(ACTUATORS.names, n_rate, strict=True):
                if n >= cfg.stale_ticks:
                    return f"{name} encoder stale"
            return fall_reason(estimate, self.command_port.Eval(context).tolist(), cfg,
                               self.geometry)

    return Impl


SafetySupervisor = SafetySupervisor_[None]


def add_supervisor(builder, config: SupervisorConfig, geometry: Geometry,
                   name: str = "supervisor", derate: bool = False):
    """Add a :class:`SafetySupervisor` and the C++ ``PortSwitch`` that routes the motors'
    torque by its ``torque_route``: the controller's command (switch input ``command``) or
    the safe torque (``safe``). The caller connects the supervisor's inputs and the switch's
    ``command`` input. Returns ``(supervisor, switch)``; the torque out is
    ``switch.get_output_port()``. No Python call per tick: the safe torque is evaluated only
    in safe mode.
    """
    supervisor = builder.AddNamedSystem(name, SafetySupervisor(config, geometry, derate))
    assert (ROUTE_COMMAND, ROUTE_SAFE) == (1, 2)  # add_port_switch's order
    switch = add_port_switch(
        builder, f"{name}_switch", ACTUATORS.size,
        (("command", None), ("safe", supervisor.GetOutputPort("safe_torque"))),
        supervisor.GetOutputPort("torque_route"))
    return supervisor, switch
