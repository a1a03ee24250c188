"""The safety supervisor: pass-through in normal mode, fall detection from the estimate,
the watchdog, the damped safe mode, and the torque switch (a non-finite command: the
drives refuse it until the next check trips). Oracles: the inputs
themselves, the damping law computed here, and the plant's own geometry (roller clearance)."""

import math

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder

from diablo_drake.control.supervisor import (
    REASONS,
    STATUS,
    SupervisorConfig,
    add_supervisor,
    estimated_clearance,
)
from diablo_drake.params import Geometry
from diablo_drake.signals import ACTUATORS, COMMAND, ESTIMATE, IMU, JOINTS

CFG = SupervisorConfig()
RNG = np.random.default_rng(7)


def _standing_estimate(**values):
    e = np.zeros(ESTIMATE.size)
    for side in ("left", "right"):
        e[ESTIMATE[f"leg_length_{side}"]] = 0.2
        e[ESTIMATE[f"pendulum_{side}"]] = -0.085
    e[ESTIMATE["pendulum"]] = -0.085
    for name, v in values.items():
        e[ESTIMATE[name]] = v
    return e


def supervised(config=CFG):
    """``add_supervisor``'s supervisor and switch in a diagram of their own: the
    supervisor's inputs exported (``torque_command`` also feeds the switch), outputs
    ``torque_command`` (the switch's) and ``status``. Returns ``(diagram, supervisor)``."""
    builder = DiagramBuilder()
    supervisor, switch = add_supervisor(builder, config, Geometry())
    for name in ("torque_command", "estimate", "command", "joints", "imu"):
        builder.ExportInput(supervisor.GetInputPort(name), name)
    builder.ConnectInput("torque_command", switch.GetInputPort("command"))
    builder.ExportOutput(switch.get_output_port(), "torque_command")
    builder.ExportOutput(supervisor.GetOutputPort("status"), "status")
    return builder.Build(), supervisor


class Harness:
    """A supervisor and its switch driven tick by tick (one check per tick) with fixed
    inputs."""

    def __init__(self, config=CFG):
        self.sys, self.supervisor = supervised(config)
        self.ctx = self.sys.CreateDefaultContext()
        self.set(torque=RNG.normal(0, 3, 6), estimate=_standing_estimate(),
                 command=np.zeros(COMMAND.size), joints=RNG.normal(0, 1, JOINTS.size),
                 imu=RNG.normal(0, 1, IMU.size))

    def set(self, **ports):
        names = {"torque": "torque_command"}
        for key, value in ports.items():
            self.sys.GetInputPort(names.get(key, key)).FixValue(self.ctx, value)
            setattr(self, key, np.asarray(value, float))

    def tick(self, n=1, fresh=True):
        for _ in range(n):
            if fresh:  # a live sensor: every frame differs
                self.set(imu=self.imu + RNG.normal(0, 1e-3, IMU.size),
                         estimate=self.estimate + 1e-9,
                         joints=self.joints + RNG.normal(0, 1e-3, JOINTS.size))
            sub = self.supervisor.GetMyMutableContextFromRoot(self.ctx)
            sub.SetDiscreteState(self.supervisor.EvalUniquePeriodicDiscreteUpdate(sub))
            self.ctx.SetTime(self.ctx.get_time() + CFG.dt_s)

    def torque_out(self):
        return self.sys.GetOutputPort("torque_command").Eval(self.ctx)

    def status(self):
        return dict(zip(STATUS, self.sys.GetOutputPort("status").Eval(self.ctx), strict=True))

    def damped(self):
        """The safe-mode law, computed independently: -c * rate, limited."""
        out = []
        for name in ACTUATORS.names:
            c = CFG.wheel_damping_nms if "wheel" in name else CFG.joint_damping_nms
            rate = self.joints[JOINTS[f"{name}_rate"]]
            out.append(0.0 if not math.isfinite(rate)
                       else float(np.clip(-c * rate, -CFG.safe_torque_nm, CFG.safe_torque_nm)))
        return np.array(out)


def test_normal_mode_is_the_identity_with_no_delay():
    h = Harness()
    h.tick(5)
    assert h.status()["safe"] == 0.0
    np.testing.assert_array_equal(h.torque_out(), h.torque)
    h.set(torque=np.arange(6.0))  # a new command shows at once: no held state on torques
    np.testing.assert_array_equal(h.torque_out(), np.arange(6.0))


@pytest.mark.parametrize("field, value, reason", [
    ("pendulum_left", 0.81, "pendulum beyond its limit"),
    ("pendulum_right", -0.81, "pendulum beyond its limit"),
    ("pitch", 0.61, "pitch away from its command"),
    ("roll", -0.51, "roll away from its command"),
    ("pitch", math.nan, "estimate not finite"),
])
def test_fall_and_bad_estimate_latch_damped_safe_mode(field, value, reason):
    h = Harness()
    h.tick(3)
    e = h.estimate.copy()
    e[ESTIMATE[field]] = value
    h.set(estimate=e)
    h.tick(1, fresh=False)
    s = h.status()
    assert s["safe"] == 1.0 and REASONS[int(s["reason"])] == reason
    assert s["safe_since_s"] == pytest.approx(3 * CFG.dt_s)
    np.testing.assert_allclose(h.torque_out(), h.damped())
    h.set(estimate=_standing_estimate())  # latched: a good estimate does not leave it
    h.tick(5)
    assert h.status()["safe"] == 1.0


def test_thresholds_are_on_the_error_to_the_command():
    h = Harness()
    command = np.zeros(COMMAND.size)
    command[COMMAND["pitch"]] = 1.0  # the pitch-hold scenario's head pitch
    h.set(command=command, estimate=_standing_estimate(pitch=1.0 + 0.59))
    h.tick(3)
    assert h.status()["safe"] == 0.0


def test_nan_torque_command_trips_and_the_drives_refuse_it():
    from diablo_drake.hardware.motor import MotorModel

    h = Harness()
    h.tick(2)
    bad = h.torque.copy()
    bad[2] = math.nan
    h.set(torque=bad)
    # until the next check the command passes (the switch has no Python call per tick) and
    # the motors' drives refuse the bad entry: no torque on it, the others as the envelope
    motors = MotorModel()
    ctx = motors.CreateDefaultContext()
    motors.GetInputPort("torque_command").FixValue(ctx, h.torque_out())
    motors.GetInputPort("joint_rates").FixValue(ctx, np.zeros(6))
    applied = motors.GetOutputPort("torque").Eval(ctx)
    assert applied[2] == 0.0
    ceiling = 17.0  # at rest: the current limit's torque (Table II's stall torque)
    np.testing.assert_array_equal(np.delete(applied, 2),
                                  np.clip(np.delete(bad, 2), -ceiling, ceiling))
    h.tick(1)  # the check: safe mode, the damped torques
    assert REASONS[int(h.status()["reason"])] == "torque command not finite"
    np.testing.assert_allclose(h.torque_out(), h.damped())
    joints = h.joints.copy()
    joints[JOINTS["left_wheel_rate"]] = math.inf  # and a bad rate gives no torque
    h.set(joints=joints)
    out = h.torque_out()
    assert np.all(np.isfinite(out)) and out[ACTUATORS["left_wheel"]] == 0.0


def test_the_switch_routes_as_the_status_says():
    """add_supervisor's C++ PortSwitch: the command in normal mode, the damped torque (the
    law computed here) in safe mode, as the supervisor's torque_route says."""
    from diablo_drake.control.supervisor import ROUTE_COMMAND, ROUTE_SAFE

    h = Harness()
    route = h.supervisor.GetOutputPort("torque_route")
    sub = h.supervisor.GetMyMutableContextFromRoot(h.ctx)
    assert route.Eval(sub) == ROUTE_COMMAND
    np.testing.assert_array_equal(h.torque_out(), h.torque)
    sub.SetDiscreteState(0, np.array([1.0, 1.0, 0.0]))  # latched (a fall)
    assert route.Eval(sub) == ROUTE_SAFE
    np.testing.assert_allclose(h.torque_out(), h.damped())


@pytest.mark.parametrize("port, reason", [("imu", "imu stale"), ("estimate", "estimate stale")])
def test_watchdog_catches_a_repeated_frame(port, reason):
    h = Harness()
    h.tick(3)
    n = CFG.stale_ticks

    def tick_with_one_port_frozen():
        if port == "imu":
            h.set(estimate=h.estimate + 1e-9)
        else:
            h.set(imu=h.imu + 1e-3)
        h.tick(1, fresh=False)

    for _ in range(n - 1):  # the frame read at tick 3 repeated n - 1 times: not yet stale
        tick_with_one_port_frozen()
    assert h.status()["safe"] == 0.0
    tick_with_one_port_frozen()  # repeated for n periods = stale_s
    assert REASONS[int(h.status()["reason"])] == reason
    assert h.status()["safe_since_s"] == pytest.approx((2 + n) * CFG.dt_s)


@pytest.mark.parametrize("motor", ACTUATORS.names)
def test_watchdog_catches_a_frozen_encoder_and_names_it(motor):
    """A stuck encoder's driver rate reads 0 while every other channel stays live: the
    motor is named after stale_ticks checks, not one before."""
    h = Harness()
    h.tick(3)
    i_rate = JOINTS[f"{motor}_rate"]
    for k in range(CFG.stale_ticks + 1):
        joints = h.joints + RNG.normal(0, 1e-3, JOINTS.size)
        joints[i_rate] = 0.0
        h.set(joints=joints, imu=h.imu + 1e-3, estimate=h.estimate + 1e-9)
        h.tick(1, fresh=False)
        # the first zero is new; it has repeated stale_ticks times after k = stale_ticks
        assert h.status()["safe"] == (1.0 if k == CFG.stale_ticks else 0.0)
    assert REASONS[int(h.status()["reason"])] == f"{motor} encoder stale"


@pytest.mark.parametrize("port", ["imu", "joints"])
def test_watchdog_counts_a_frame_stuck_from_the_start_like_any_other(port):
    """No frame before t = 0: a frame stuck from the first check (equal to the watchdog's
    zero-initialised state, say) trips after stale_ticks repeats, as one stuck later
    does."""
    h = Harness()
    h.set(**{port: np.zeros(IMU.size if port == "imu" else JOINTS.size)})
    for _ in range(CFG.stale_ticks):
        assert h.status()["safe"] == 0.0
        h.set(estimate=h.estimate + 1e-9,
              **({"joints": h.joints + 1e-3} if port == "imu" else {"imu": h.imu + 1e-3}))
        h.tick(1, fresh=False)
    assert h.status()["safe"] == 0.0  # the first check saw a new frame
    h.tick(1, fresh=False)
    assert h.status()["safe"] == 1.0


def test_watchdog_off_for_noise_free_sensors():
    h = Harness(SupervisorConfig(check_stale=False))
    h.tick(3 * CFG.stale_ticks, fresh=False)
    assert h.status()["safe"] == 0.0


@pytest.mark.parametrize("leg, pendulum, pitch", [(0.06, 0.0, 0.0), (0.2, -0.085, 0.0),
                                                  (0.12, 0.3, 0.4), (0.2, -0.2, -0.3)])
def test_estimated_clearance_matches_the_plant(leg, pendulum, pitch):
    """The rollers' lowest point from the plant's geometry in that pose (truth)."""
    from diablo_drake.model import robot
    from diablo_drake.scenarios.metrics import TruthEvaluator

    built = _built()
    plant = built.plant
    ctx = plant.CreateDefaultContext()
    robot.standing_state(plant, ctx, built.robot, leg_length_m=leg, pendulum_rad=pendulum,
                         pitch_rad=pitch)
    ev = TruthEvaluator(plant, built.scene_graph, built.robot, built.config.terrain)
    ev.points = [p for p in ev.points if p[0] is not built.robot.head]  # rollers only
    truth = ev.evaluate(plant.GetPositionsAndVelocities(ctx)[:, None])["clearance"][0]
    e = _standing_estimate(pitch=pitch)
    for side in ("left", "right"):
        e[ESTIMATE[f"leg_length_{side}"]] = leg
        e[ESTIMATE[f"pendulum_{side}"]] = pendulum
    assert estimated_clearance(e, built.robot.geometry) == pytest.approx(truth, abs=1e-6)


_CACHE = {}


def _built():
    from diablo_drake.config import load_config
    from diablo_drake.diagram import build_diablo_diagram

    if "b" not in _CACHE:  # the defaults: standing at 0.2 m, constant commands, noise on
        _CACHE["b"] = build_diablo_diagram(load_config({}, warn=False))
    return _CACHE["b"]


def test_supervisor_converts_and_passes_derivatives():
    from pydrake.autodiffutils import AutoDiffXd, ExtractGradient

    ad = supervised()[0].ToAutoDiffXd()
    ctx = ad.CreateDefaultContext()
    tau = [AutoDiffXd(float(k), np.eye(6)[k]) for k in range(6)]
    ad.GetInputPort("torque_command").FixValue(ctx, tau)
    for name, size in (("estimate", ESTIMATE.size), ("command", COMMAND.size),
                       ("joints", JOINTS.size), ("imu", IMU.size)):
        ad.GetInputPort(name).FixValue(ctx, [AutoDiffXd(0.0)] * size)
    out = ad.GetOutputPort("torque_command").Eval(ctx)
    np.testing.assert_array_equal(ExtractGradient(out), np.eye(6))


def test_diagram_wires_the_supervisor_and_logs_it():
    built = _built()
    assert "supervisor" in built.systems and "supervisor" in built.loggers
    assert built.systems["supervisor"].config.check_stale  # noise on: the watchdog checks
