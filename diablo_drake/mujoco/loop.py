"""The whole controller at 1 kHz on MuJoCo: the same objects the Drake diagram wraps.

One tick ``k`` (``t = k dt``) does what the Drake diagram does at that time, in its order:

1. ``mj_step1``: MuJoCo's position and velocity stages at the state x(k), and the sensors
   that read them (gyro, joint angles and rates). The accelerometer holds the reading of
   the step just taken, as Drake's sampled accelerations do.
2. The sensor models: ``hardware/sensors.py``'s (encoders quantised to 16384 counts/rev,
   driver rates and IMU with the same seeded white noise, ``hardware/noise.py``'s
   ``(seed, stream, sample)`` stream, and the run's IMU bias, ``station.imu_bias``), then
   the station's sensor faults and sensor delay (:class:`~diablo_drake.mujoco.stack.
   SensorPath`).
3. The torque for the step from x(k) (:class:`~diablo_drake.mujoco.stack.ControllerStack`):
   the command as the mode manager's held mode routes it, the mixer of what the
   controllers' held outputs drive, the mode torque where the balance stack is not in
   charge, the supervisor's safe torque once it has latched; then the motors' envelope at
   the true joint rates and the weak-motor faults (:class:`~diablo_drake.mujoco.stack.
   MotorPath`), as Drake's plant reads them in its step at k.
4. The held updates, all from the values held before them (Drake's discrete updates at one
   time are simultaneous): the supervisor's check (every ``supervisor.check_period_s``),
   the mode manager (on the torques the plant applied over the step just taken, as the
   drivers report them), the estimator (:class:`~diablo_drake.estimation.complementary.
   ComplementaryFilter`) on this tick's readings, the laws on the held estimate and the
   routed command, the speed shaper.
5. ``mj_step2``: MuJoCo's actuation, acceleration and constraint stages and the
   integration to x(k + 1).

At t = 0 the estimator calibrates itself from the first readings and the laws start from
that estimate (``held_controller_system``'s initialization), then tick 0 runs.

The payload is a body on the head (``model.py``); registered sensors beyond the IMU and the
encoders (and faults on them), the motors' thermal derating and controller periods other
than MuJoCo's 1 ms step are not in this loop: :func:`check_supported` refuses them.
"""

from __future__ import annotations

import dataclasses as dc
import time

import numpy as np

from diablo_drake.errors import InputError
from diablo_drake.hardware.sensors import encoder_reading, imu_reading
from diablo_drake.mujoco.stack import ControllerStack, HeldLaw, MotorPath, SensorPath
from diablo_drake.signals import ACTUATORS


class UnsupportedConfigError(InputError):
    """A config the MuJoCo loop cannot run (it needs the modes, faults, delays, ...)."""


def check_supported(config) -> None:
    """Raise :class:`UnsupportedConfigError` naming what ``config`` needs that this loop lacks."""
    needs = []
    if abs(config.dt_s - 0.001) > 1e-12:
        needs.append(f"controllers.balance.dt_s={config.dt_s} (MuJoCo steps at 1 ms)")
    if config.robot.motor.thermal.derate:
        needs.append("robot.motor.thermal.derate (the motors' thermal model)")
    from diablo_drake.hardware.faults import GENERIC_SENSOR_KINDS

    others = sorted({f.sensor for f in config.faults if f.kind in GENERIC_SENSOR_KINDS
                     and f.sensor not in ("imu", "encoders")})
    if others:
        needs.append(f"faults on sensors {others} (the loop reads the IMU and the encoders)")
    if needs:
        raise UnsupportedConfigError(f"scenario {config.name!r} needs what the MuJoCo loop does "
                                f"not have: {', '.join(needs)}")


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

        from diablo_drake.hardware.noise import NoiseStream
        from diablo_drake.hardware.sensors import imu_sigma
        from diablo_drake.mujoco.model import (
            MOTOR_JOINTS,
            MujocoContact,
            StateMap,
            drake_plant,
            mjcf,
        )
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
        from diablo_drake.model.robot import actuated_state_indices

        # the motors' rates in the Drake state (the energy metrics, as the Drake run's)
        self._actuated_velocities = list(actuated_state_indices(self.plant, self.handles)[1])
        self.stack = ControllerStack(config, controllers)
        self.sensors = SensorPath(config)
        self.motors = MotorPath(config)
        self.laws = self.stack.laws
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
    def run(self, duration_s: float | None = None, progress=None, *,
            stop_at_fall: bool = False) -> MujocoResult:
        """Run from the config's initial pose at rest for ``duration_s`` (default the
        config's). As the Drake run does, it goes on after a fall (the supervisor's safe
        mode and the recovery act then) unless ``stop_at_fall`` (the metrics' per-sample
        fall tests, outside the seated modes); a diverged MuJoCo state ends it as a
        failure."""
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
        stack = self.stack
        names = ["state", "torque", "estimate", "command"]
        if stack.modes is not None:
            names.append("mode")
        if stack.supervisor is not None:
            names.append("supervisor")
        log = {name: [] for name in ["times", *names]}
        truth_cols: list[dict] = []
        extras = {"wheel_penetration_m": [], "loop_error_m": []}
        fell_at = failure = None
        truth_time = 0.0
        measured = [0.0] * ACTUATORS.size  # the drivers' report: no step taken yet
        wall0 = time.perf_counter()
        for k in range(n_ticks + 1):
            t = k * dt
            mujoco.mj_step1(m, d)
            imu, joints = self._readings(k, first=k == 0)
            raw = self.profile.evaluate(t).tolist()
            if k == 0:  # the systems' initialization events
                stack.start(*self.sensors.start(imu, joints), raw)
            imu, joints = self.sensors.read(t, imu, joints)
            command = stack.outputs(t, joints, raw)
            torque = self.motors.applied(t, command, [float(d.qvel[i]) for i in self._dof])
            if k % every == 0:
                t_truth = time.perf_counter()
                state = self.map.drake_state(d.qpos, d.qvel)
                log["times"].append(t)
                log["state"].append(state)
                log["torque"].append(torque)
                log["estimate"].append(list(stack.estimate))
                log["command"].append(stack.command)
                if stack.modes is not None:
                    log["mode"].append(list(stack.mode_state))
                if stack.supervisor is not None:
                    log["supervisor"].append(list(stack.status))
                extras["wheel_penetration_m"].append(self._penetration())
                extras["loop_error_m"].append(self._loop_error())
                one = evaluator.evaluate(state[:, None])
                truth_cols.append(one)
                if stop_at_fall and mx.fall_check(
                        np.array([t]), one,
                        seated=mx.seated(np.array(stack.command)[:, None]))[0]:
                    fell_at = t
                truth_time += time.perf_counter() - t_truth
                if progress is not None and k % 500 == 0:
                    progress.update(t)
                if fell_at is not None or k == n_ticks:
                    break
            stack.update(k, t, imu, joints, raw, measured)
            if self.pushes:
                self._push(t)
            d.ctrl[:] = torque
            measured = torque
            mujoco.mj_step2(m, d)
            # MuJoCo resets a state that goes bad and counts a warning (the state itself
            # stays finite): a diverged run ends here, as a failure
            if any(d.warning[w].number for w in diverged):
                failure = (t, "MuJoCo's state diverged (reset by MuJoCo)")
                break
        wall = time.perf_counter() - wall0 - truth_time
        times = np.array(log["times"])
        logs = {name: Log(times, np.array(log[name]).T) for name in names}
        truth = {key: np.concatenate([c[key] for c in truth_cols]) for key in truth_cols[0]}
        metrics = mx.compute_metrics(
            self.config.name, times, truth, logs["torque"].data, logs["estimate"].data,
            logs["command"].data, duration_s=end, wall_time_s=wall, failure=failure,
            build_time_s=self.build_time_s,
            status=logs["supervisor"].data if "supervisor" in logs else None,
            joint_rates=logs["state"].data[self._actuated_velocities],
            motor=self.config.robot.motor, ambient_c=self.config.world.ambient_c)
        # The contact-based obstacle metrics (impacts, slip, crossed, safe stop) read Drake's
        # contact results at each plant step; this loop has no such recorder (yet), so they
        # are present and None, as in a Drake run without terrain blocks.
        from diablo_drake.scenarios.contacts import obstacle_metrics

        metrics.update(obstacle_metrics(None, self.config.terrain, fell=bool(metrics["fell"]),
                                        safe_mode=bool(metrics.get("safe_mode_entered"))))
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
