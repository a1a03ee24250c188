"""The controller's laws at 1 kHz on MuJoCo: the same objects the Drake diagram wraps.

One tick ``k`` (``t = k dt``) does what the Drake diagram does at that time, in its order:

1. ``mj_step1``: MuJoCo's position and velocity stages at the state x(k), and the sensors
   that read them (gyro, joint angles and rates). The accelerometer holds the reading of
   the step just taken, as Drake's sampled accelerations do.
2. The sensor models: ``hardware/sensors.py``'s (encoders quantised to 16384 counts/rev,
   driver rates and IMU with the same seeded white noise, ``hardware/noise.py``'s
   ``(seed, stream, sample)`` stream, and the run's IMU bias, ``station.imu_bias``).
3. The torque for the step from x(k): the mixer (``control/mixer.py: compiled``) of what
   the controllers' held outputs drive and the held estimate, through the motors' envelope
   at the true joint rates (``hardware/motor.py``), as Drake's plant reads them in its step
   at k.
4. The held updates, all from the values held before them (Drake's discrete updates at one
   time are simultaneous): the estimator (:class:`~diablo_drake.estimation.complementary.
   ComplementaryFilter`) on this tick's readings, the five laws on the held estimate and
   the shaped command, the speed shaper.
5. ``mj_step2``: MuJoCo's actuation, acceleration and constraint stages and the
   integration to x(k + 1).

At t = 0 the estimator calibrates itself from the first readings and the laws start from
that estimate (``held_controller_system``'s initialization), then tick 0 runs.

Not in this loop: the mode manager, the command shaper's other modes, the mode torque and
the safety supervisor (in balance mode they pass the stack's command and torque through),
sensor faults, delays, payloads. :func:`check_supported` refuses a config that needs them.
"""

from __future__ import annotations

import dataclasses as dc
import time

import numpy as np

from diablo_drake.control.mixer import compiled
from diablo_drake.control.mode_outputs import shaped_command
from diablo_drake.errors import InputError
from diablo_drake.hardware.motor import available_torque
from diablo_drake.hardware.sensors import encoder_reading, imu_reading
from diablo_drake.signals import ACTUATORS


class UnsupportedConfigError(InputError):
    """A config the MuJoCo loop cannot run (it needs the modes, faults, delays, ...)."""


def check_supported(config) -> None:
    """Raise :class:`UnsupportedConfigError` naming what ``config`` needs that this loop lacks."""
    needs = []
    profile = config.command_profile()
    if profile.mode_requests:
        needs.append("mode requests in its commands (the mode manager)")
    if config.initial.pose == "crawl":
        needs.append("initial.pose: crawl (the crawl mode)")
    if config.faults:
        needs.append("faults")
    if config.sensors.delay_s > 0.0:
        needs.append("sensors.delay_s > 0")
    if config.payload_kg > 0.0:
        needs.append("payload_kg > 0")
    if config.terrain.kind == "step":
        needs.append("terrain.kind: step (the mode manager's step reflex and flight gate)")
    if abs(config.dt_s - 0.001) > 1e-12:
        needs.append(f"controllers.balance.dt_s={config.dt_s} (MuJoCo steps at 1 ms)")
    if needs:
        raise UnsupportedConfigError(f"scenario {config.name!r} needs what the MuJoCo loop does "
                                f"not have: {', '.join(needs)}")


# --------------------------------------------------------------------------------------------
# Laws, as held_controller_system calls them
# --------------------------------------------------------------------------------------------
class HeldLaw:
    """A controller law held at its period, called as
    :func:`diablo_drake.systems.held_controller_system` calls it: at start
    :func:`~diablo_drake.systems.start_law`, at each tick ``law.step(estimate, command,
    memory)``. The output is held (a list of floats, as the system's discrete state reads
    back)."""

    def __init__(self, law):
        self.law = law
        self.output: list = []
        self.memory: list = []

    def start(self, estimate, command) -> None:
        from diablo_drake.systems import start_law

        output, memory = start_law(self.law, estimate, command)
        self.output = _floats(output)
        self.memory = _floats(memory) if self.law.memory_size else []

    def update(self, estimate, command) -> None:
        output, memory = self.law.step(estimate, command, self.memory)
        self.output = _floats(output)
        self.memory = _floats(memory) if self.law.memory_size else []


def _floats(values) -> list:
    return np.asarray(values, dtype=float).tolist()


# --------------------------------------------------------------------------------------------
# The run
# --------------------------------------------------------------------------------------------
@dc.dataclass
class MujocoResult:
    """A MuJoCo run's logs in the Drake run's layout (``SimulationResult``'s): ``logs``
    name -> :class:`~diablo_drake.simulation.Log` (``state`` is the Drake plant's
    ``[q; v]``), ``truth`` (:class:`~diablo_drake.scenarios.metrics.TruthEvaluator` on it),
    ``metrics`` (:func:`~diablo_drake.scenarios.metrics.compute_metrics`), and MuJoCo's own
    extras (``extras``: the tyres' penetration and the loops' constraint error)."""

    config: object
    metrics: dict
    logs: dict
    truth: dict
    wall_time_s: float
    extras: dict

    @property
    def times(self) -> np.ndarray:
        return self.logs["state"].times

    @property
    def fell(self) -> bool:
        return bool(self.metrics["fell"])

    def columns(self) -> dict:
        from diablo_drake.scenarios import metrics as mx

        return mx.log_columns(self.times, self.truth, self.logs["torque"].data,
                              self.logs["estimate"].data, self.logs["command"].data)


class MujocoLoop:
    """The robot of ``config`` on MuJoCo, with the controller's laws in the loop.

    Parameters
    ----------
    config:
        A :class:`~diablo_drake.config.DiabloConfig` (:func:`check_supported`).
    contact:
        :class:`~diablo_drake.mujoco.model.MujocoContact` (default parameters).
    controllers:
        The registered controllers (:func:`diablo_drake.controller.default_controllers`);
        their ``make_law`` makes the laws, what they declare they drive wires them (the
        Drake mixer's routes, :func:`diablo_drake.controller.mixer_routes`).
    """

    def __init__(self, config, contact=None, controllers=None):
        import mujoco

        from diablo_drake.controller import default_controllers, mixer_routes
        from diablo_drake.estimation.complementary import ComplementaryFilter
        from diablo_drake.hardware.motor import TorqueEnvelope
        from diablo_drake.hardware.noise import NoiseStream
        from diablo_drake.hardware.sensors import imu_sigma
        from diablo_drake.mujoco.model import (
            MOTOR_JOINTS,
            MujocoContact,
            StateMap,
            drake_plant,
            mjcf,
        )
        from diablo_drake.params import Geometry
        from diablo_drake.station import (  # the station's own noise streams
            ENCODER_NOISE_STREAM,
            IMU_NOISE_STREAM,
            imu_bias,
            initial_positions,
        )

        check_supported(config)
        t0 = time.perf_counter()
        self.config = config
        self.contact = contact or MujocoContact()
        dt = config.dt_s
        if abs(self.contact.timestep_s - dt) > 1e-12:
            raise ValueError(f"MujocoContact.timestep_s={self.contact.timestep_s}: the loop "
                             f"steps MuJoCo once per controller period ({dt} s)")
        self.dt = dt
        self.xml = mjcf(config, self.contact)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        self.plant, self.scene_graph, self.handles = drake_plant(config)
        self.map = StateMap.build(self.plant, self.model)
        self.q0 = initial_positions(config, self.plant, self.handles)
        self.geometry = Geometry()

        specs = default_controllers() if controllers is None else dict(controllers)
        laws = {name: spec.make_law(config) for name, spec in specs.items()}
        self.laws = {name: HeldLaw(law) for name, law in laws.items()}
        # what each law drives, as the Drake diagram's mixer sums it (its routes)
        routes = mixer_routes(specs, laws)
        self._driving = tuple(self.laws[name] for name in routes)
        self._terms = tuple(route.terms for route in routes.values())
        self._mix = compiled(self._terms)
        self.filter = ComplementaryFilter(dc.replace(config.estimator, dt_s=dt), self.geometry)
        shaping = config.controllers.speed_shaping
        self.shaper = None
        if shaping.enabled:
            from diablo_drake.control.balance import BalanceSchedule
            from diablo_drake.control.speed_shaper import SpeedShaper

            self.shaper = SpeedShaper(shaping, BalanceSchedule.from_params(config.params), dt)
        self.shaper_state = None  # [speed, accel]: the speed shaper's law, on floats
        nominal = TorqueEnvelope.from_motor(config.robot.motor)
        self.envelopes = [nominal.scaled(float(s)) for s in config.robot.motor_torque_scale]
        self.noise = config.noise
        self.encoder_noise = NoiseStream(6, dt, ENCODER_NOISE_STREAM)
        self.imu_noise = NoiseStream(6, dt, IMU_NOISE_STREAM)
        self.bias = imu_bias(config).tolist()
        self.sigma = imu_sigma(self.noise)
        self.profile = config.command_profile()
        self.pushes = tuple((float(p.t), float(p.duration_s), np.asarray(p.force_n, float))
                            for p in config.pushes)

        m = self.model
        self._head = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "head")
        self._imu = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "imu")

        def adr(name):
            return int(m.sensor_adr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, name)])

        self._gyro, self._accel = adr("gyro"), adr("accelerometer")
        self._angles = [adr(f"{n}_angle") for n in ACTUATORS.names]
        self._rates = [adr(f"{n}_rate") for n in ACTUATORS.names]
        self._dof = [int(m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)])
                     for j in MOTOR_JOINTS]
        self._wheel_geoms = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"{s}_wheel_sphere")
                             for s in ("left", "right")]
        self._loops = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"{s}_{b}_loop_pin")
                       for s in ("left", "right") for b in ("coupler", "shin")]
        from diablo_drake.control.modes import MODE, MODE_STATE, ModeConfig

        # the mode manager's state in balance, for the command shaper's balance branch
        balance = [0.0] * MODE_STATE.size
        balance[MODE_STATE["mode"]] = float(MODE["balance"])
        self._balance_state, self._modes = balance, config.modes or ModeConfig()
        self.build_time_s = time.perf_counter() - t0

    # -- one tick's pieces ---------------------------------------------------------------------
    def _readings(self, k: int, first: bool) -> tuple[list, list]:
        d = self.data
        sd = d.sensordata
        gyro = sd[self._gyro:self._gyro + 3].tolist()
        if first:
            # Drake's plant has taken no step at t = 0 and its sampled accelerations are
            # zero: the accelerometer reads gravity alone, in the IMU frame.
            R = d.site_xmat[self._imu].reshape(3, 3)
            accel = (R.T @ np.array([0.0, 0.0, -self.model.opt.gravity[2]])).tolist()
        else:
            accel = sd[self._accel:self._accel + 3].tolist()
        angles = [float(sd[i]) for i in self._angles]
        rates = [float(sd[i]) for i in self._rates]
        if not self.noise.enabled:
            return gyro + accel, angles + rates
        seed = int(self.config.seed)
        imu = imu_reading(gyro + accel, self.bias, self.sigma,
                          self.imu_noise.sample(seed, k).tolist())
        joints = encoder_reading(angles, rates, self.noise,
                                 self.encoder_noise.sample(seed, k).tolist())
        return imu, joints

    def _command(self, raw: list) -> list:
        """The command the laws read this tick, from the scenario's ``raw`` one."""
        shaped = raw if self.shaper is None else self.shaper.shaped(raw, self.shaper_state)
        # the command shaper's balance mode (the loop runs no other): mode and hold written in
        shaped, _ = shaped_command(shaped, self._balance_state, self._modes)
        return [float(v) for v in shaped]

    def _torque(self) -> list:
        command = self._mix([law.output for law in self._driving], self.estimate,
                            self.geometry.thigh_length_m)
        qvel = self.data.qvel
        return [float(available_torque(tau, float(qvel[i]), env))
                for tau, i, env in zip(command, self._dof, self.envelopes, strict=True)]

    def _push(self, t: float) -> None:
        d = self.data
        force = np.zeros(3)
        for t0, duration, f in self.pushes:
            if t0 <= t < t0 + duration:
                force += f
        # Drake applies the push at the head's origin; MuJoCo's xfrc_applied acts at the
        # body's CoM, so the lever from the CoM to the origin adds its torque.
        lever = d.xpos[self._head] - d.xipos[self._head]
        d.xfrc_applied[self._head, :3] = force
        d.xfrc_applied[self._head, 3:] = np.cross(lever, force)

    # -- the run -------------------------------------------------------------------------------
    def run(self, duration_s: float | None = None, progress=None) -> MujocoResult:
        """Run from the config's initial pose at rest for ``duration_s`` (default the
        config's), stopping at a fall (the metrics' per-sample fall tests)."""
        import mujoco

        from diablo_drake.diagram import LOG_PERIOD_S  # the Drake loggers' 200 Hz
        from diablo_drake.scenarios import metrics as mx
        from diablo_drake.simulation import Log

        diverged = [int(getattr(mujoco.mjtWarning, w))
                    for w in ("mjWARN_BADQPOS", "mjWARN_BADQVEL", "mjWARN_BADQACC")]

        end = self.config.duration_s if duration_s is None else float(duration_s)
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[:] = self.map.qpos(self.q0)
        d.qvel[:] = 0.0
        dt = self.dt
        n_ticks = int(round(end / dt))
        every = int(round(LOG_PERIOD_S / dt))
        evaluator = mx.TruthEvaluator(self.plant, self.scene_graph, self.handles,
                                      self.config.terrain)
        log = {"times": [], "state": [], "torque": [], "estimate": [], "command": []}
        truth_cols: list[dict] = []
        extras = {"wheel_penetration_m": [], "loop_error_m": []}
        fell_at = failure = None
        truth_time = 0.0
        wall0 = time.perf_counter()
        for k in range(n_ticks + 1):
            t = k * dt
            mujoco.mj_step1(m, d)
            imu, joints = self._readings(k, first=k == 0)
            if k == 0:  # the systems' initialization events
                self.estimate, self.filter_state = self.filter.start(imu, joints)
                if self.shaper is not None:
                    self.shaper_state = self.shaper.start(self.profile.evaluate(0.0))
            raw = self.profile.evaluate(t).tolist()
            command = self._command(raw)
            if k == 0:
                for law in self.laws.values():
                    law.start(self.estimate, command)
            torque = self._torque()
            if k % every == 0:
                t_truth = time.perf_counter()
                state = self.map.drake_state(d.qpos, d.qvel)
                log["times"].append(t)
                log["state"].append(state)
                log["torque"].append(torque)
                log["estimate"].append(list(self.estimate))
                log["command"].append(command)
                extras["wheel_penetration_m"].append(self._penetration())
                extras["loop_error_m"].append(self._loop_error())
                one = evaluator.evaluate(state[:, None])
                truth_cols.append(one)
                if mx.fall_check(np.array([t]), one)[0]:
                    fell_at = t
                truth_time += time.perf_counter() - t_truth
                if progress is not None and k % 500 == 0:
                    progress.update(t)
                if fell_at is not None or k == n_ticks:
                    break
            estimate, self.filter_state = self.filter.step(
                imu, joints, self.filter_state, self.estimate, False)
            for law in self.laws.values():
                law.update(self.estimate, command)
            if self.shaper is not None:  # on the command read at this tick
                self.shaper_state = self.shaper.step(raw, self.shaper_state)
            self.estimate = estimate
            if self.pushes:
                self._push(t)
            d.ctrl[:] = torque
            mujoco.mj_step2(m, d)
            # MuJoCo resets a state that goes bad and counts a warning (the state itself
            # stays finite): a diverged run ends here, as a failure
            if any(d.warning[w].number for w in diverged):
                failure = (t, "MuJoCo's state diverged (reset by MuJoCo)")
                break
        wall = time.perf_counter() - wall0 - truth_time
        times = np.array(log["times"])
        logs = {name: Log(times, np.array(log[name]).T)
                for name in ("state", "torque", "estimate", "command")}
        truth = {key: np.concatenate([c[key] for c in truth_cols]) for key in truth_cols[0]}
        metrics = mx.compute_metrics(
            self.config.name, times, truth, logs["torque"].data, logs["estimate"].data,
            logs["command"].data, duration_s=end, wall_time_s=wall, failure=failure,
            build_time_s=self.build_time_s)
        extras = {key: np.array(v) for key, v in extras.items()}
        return MujocoResult(self.config, metrics, logs, truth, wall, extras)

    def _penetration(self) -> float:
        """The deepest tyre contact now (m, >= 0): MuJoCo's contact distance is negative
        inside."""
        d = self.data
        deepest = 0.0
        for i in range(d.ncon):
            c = d.contact[i]
            if c.geom1 in self._wheel_geoms or c.geom2 in self._wheel_geoms:
                deepest = max(deepest, -float(c.dist))
        return deepest

    def _loop_error(self) -> float:
        """The larger of the two parallelograms' pin gaps now (m)."""
        p = self.data.site_xpos
        a, b, c, e = self._loops
        return float(max(np.linalg.norm(p[a] - p[b]), np.linalg.norm(p[c] - p[e])))


def simulate(config, duration_s: float | None = None, contact=None, controllers=None,
             progress=None) -> MujocoResult:
    """Run ``config`` (a :class:`~diablo_drake.config.DiabloConfig` or a name for
    :func:`~diablo_drake.config.load_config`) on MuJoCo: :class:`MujocoLoop`."""
    from diablo_drake.config import DiabloConfig, load_config

    if not isinstance(config, DiabloConfig):
        config = load_config(config, warn=False)
    return MujocoLoop(config, contact, controllers).run(duration_s, progress=progress)


__all__ = ["HeldLaw", "MujocoLoop", "MujocoResult", "UnsupportedConfigError",
           "check_supported", "simulate"]
