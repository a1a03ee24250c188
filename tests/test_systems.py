"""Each LeafSystem with fixed inputs against hand-computed outputs, and its AutoDiff copy."""

import math

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd

from diablo_drake.control.balance import BalanceController, BalanceLaw, BalanceSchedule
from diablo_drake.control.commands import CommandProfile, CommandSource
from diablo_drake.control.height import HeightController, HeightLaw
from diablo_drake.control.mixer import Mixer
from diablo_drake.control.roll import RollController, RollLaw
from diablo_drake.control.split import SplitAngleController, SplitLaw
from diablo_drake.control.yaw import YawController, YawLaw
from diablo_drake.estimation.complementary import StateEstimator
from diablo_drake.hardware.motor import MotorModel, TorqueEnvelope
from diablo_drake.hardware.noise import WhiteNoiseSource
from diablo_drake.hardware.sensors import ImuSensor, JointEncoders, SensorNoise
from diablo_drake.model import kinematics, planar
from diablo_drake.params import Motor
from diablo_drake.signals import ACTUATORS, COMMAND, ESTIMATE, IMU, JOINTS


def _output(system, inputs, port=0):
    context = system.CreateDefaultContext()
    for k, value in enumerate(inputs):
        system.get_input_port(k).FixValue(context, value)
    return system.get_output_port(port).Eval(context), context


def _update(system, inputs, initialize=False):
    """One periodic update (or the priming) of a held system; its new output."""
    context = system.CreateDefaultContext()
    for k, value in enumerate(inputs):
        system.get_input_port(k).FixValue(context, value)
    if initialize:
        system.prime(context, *inputs)
    else:
        context.SetDiscreteState(system.EvalUniquePeriodicDiscreteUpdate(context))
    return system.get_output_port(0).Eval(context), context


def _check_autodiff(system, inputs):
    ad = system.ToAutoDiffXd()
    context = ad.CreateDefaultContext()
    for k, value in enumerate(inputs):
        ad.get_input_port(k).FixValue(context, np.array([AutoDiffXd(v, [1.0]) for v in value]))
    if ad.num_discrete_state_groups():
        ad.EvalUniquePeriodicDiscreteUpdate(context)
    ad.get_output_port(0).Eval(context)
    assert not ad.HasAnyDirectFeedthrough() or ad.num_discrete_state_groups() == 0


def _command(**fields):
    c = np.zeros(COMMAND.size)
    c[COMMAND["leg_length"]] = 0.2
    for name, value in fields.items():
        c[COMMAND[name]] = value
    return c


def _estimate(**fields):
    e = np.zeros(ESTIMATE.size)
    knee = float(kinematics.knee_from_leg_length(0.2))
    for side in ("left", "right"):
        e[ESTIMATE[f"leg_length_{side}"]] = 0.2
        e[ESTIMATE[f"knee_{side}"]] = knee
    for name, value in fields.items():
        e[ESTIMATE[name]] = value
    return e


def test_motor_envelope():
    """Table II's curve, by hand in rpm: 17 N m up to where the line through the rated point
    (9.6 N m at 115 rpm) and no-load (220 rpm) reaches it; on the line 9.6 (220 - n) / 105."""
    motor = MotorModel()
    w0 = 220 * 2 * math.pi / 60
    command = np.array([20.0, 12.0, -15.0, 5.0, -20.0, 3.0])
    rates = np.array([0.0, 0.5 * w0, 0.5 * w0, w0 * 1.1, -0.25 * w0, -w0])
    tau, _ = _output(motor, [command, rates])
    # stall; driving at 110 rpm; braking: up to the ceiling; beyond no-load: 0; driving at
    # 55 rpm backwards; braking at no-load speed: 3 (within the ceiling)
    np.testing.assert_allclose(
        tau, [17.0, 9.6 * 110 / 105, -15.0, 0.0, -9.6 * 165 / 105, 3.0], rtol=1e-12)
    _check_autodiff(motor, [command, rates])


def test_motor_envelope_rated_point_corner_and_voltage():
    rpm = 2 * math.pi / 60
    table = TorqueEnvelope.from_motor(Motor())
    assert table.driving_limit(115 * rpm) == pytest.approx(9.6, rel=1e-12)
    # the corner: 9.6 (220 - n) / 105 = 17 at n = 220 - 17 * 105 / 9.6 = 34.06 rpm
    assert table.corner_speed_radps / rpm == pytest.approx(220 - 17 * 105 / 9.6, rel=1e-12)
    assert table.driving_limit(20 * rpm) == 17.0
    # the earlier straight line from stall to no-load: 8.1 N m at the rated speed
    linear = TorqueEnvelope.from_motor(Motor(envelope="linear"))
    assert linear.driving_limit(115 * rpm) == pytest.approx(17 * 105 / 220, rel=1e-12)
    # half the bus voltage: half the no-load speed, the same gradient
    half = TorqueEnvelope.from_motor(Motor(bus_voltage_v=12.0))
    assert half.no_load_radps == pytest.approx(110 * rpm, rel=1e-12)
    assert half.driving_limit(55 * rpm) == pytest.approx(9.6 * 55 / 105, rel=1e-12)
    # a current limit of 3 A: a ceiling of 3 x 17 / 15.5 N m, and the shaft power 0.76 x
    # 24 V x 3 A = 54.7 W caps it at 18 rad/s (the ceiling 3.29 and the line 4.40 are higher)
    low = TorqueEnvelope.from_motor(Motor(current_limit_a=3.0))
    assert low.driving_limit(0.0) == pytest.approx(3 * 17 / 15.5, rel=1e-12)
    assert low.driving_limit(18.0) == pytest.approx(0.76 * 24 * 3 / 18.0, rel=1e-12)


def test_encoders_quantise_and_select():
    state = np.arange(20) * 0.001 + 0.00005
    encoders = JointEncoders(range(6), range(10, 16), 20, SensorNoise())
    joints, _ = _output(encoders, [state, np.zeros(6)])
    step = 2 * math.pi / 16384
    np.testing.assert_allclose(joints[:6], np.round(state[:6] / step) * step)
    np.testing.assert_allclose(joints[6:], state[10:16])
    exact = JointEncoders(range(6), range(10, 16), 20, SensorNoise(enabled=False))
    np.testing.assert_allclose(_output(exact, [state])[0][:6], state[:6])
    _check_autodiff(encoders, [state, np.zeros(6)])


@pytest.mark.parametrize("sensor", ["encoders", "imu"])
def test_sensor_own_noise_stream_is_the_white_noise_source(sensor):
    """A sensor drawing its own stream (what the station builds) reads, at every tick and
    for a reseeded context, exactly what the same sensor reads from a WhiteNoiseSource of
    that seed and stream on its noise port; and that source gives the samples of the
    documented generator, computed here: ``default_rng([seed, stream, k // 1000])``'s
    standard normals, row ``k % 1000``, for the sample ``k`` held at ``t``."""
    dt, seed, stream = 1e-3, 7, 2
    noise = SensorNoise()
    if sensor == "encoders":
        def make(own):
            return JointEncoders(range(6), range(10, 16), 20, noise, own)
        ideal = [np.arange(20) * 0.01]
    else:
        def make(own):
            return ImuSensor(noise, np.arange(6) * 0.01, own)
        ideal = [np.ones(3), np.array([0.0, 0.0, 9.81])]
    own, ported = make((dt, seed, stream)), make(None)
    source = WhiteNoiseSource(6, dt, seed, stream)
    c_own, c_ported, c_source = (s.CreateDefaultContext() for s in (own, ported, source))
    for k, value in enumerate(ideal):
        own.get_input_port(k).FixValue(c_own, value)
        ported.get_input_port(k).FixValue(c_ported, value)
    for new_seed in (seed, 11):
        own.set_seed(c_own, new_seed)
        source.set_seed(c_source, new_seed)
        for t in (0.0, 0.0005, 0.001, 0.0123, 1.7):
            for c in (c_own, c_ported, c_source):
                c.SetTime(t)
            k = int(np.floor(t / dt + 1e-9))
            expected = np.random.default_rng([new_seed, stream, k // 1000]).standard_normal(
                (1000, 6))[k % 1000]
            samples = source.get_output_port().Eval(c_source)
            np.testing.assert_array_equal(samples, expected)
            ported.get_input_port(len(ideal)).FixValue(c_ported, samples)
            np.testing.assert_array_equal(own.get_output_port().Eval(c_own),
                                          ported.get_output_port().Eval(c_ported))
    assert own.num_input_ports() == len(ideal)  # no noise port: the stream is its own
    with pytest.raises(ValueError, match="draws no noise of its own"):
        ported.set_seed(c_ported, 3)


def test_imu_adds_bias_and_scaled_noise():
    noise = SensorNoise(scale=2.0)
    bias = np.arange(6) * 0.01
    imu = ImuSensor(noise, bias)
    out, _ = _output(imu, [np.ones(3), np.array([0, 0, 9.81]), np.ones(6)])
    expected = np.array([1, 1, 1, 0, 0, 9.81]) + bias + 2 * np.array([0.0037] * 3 + [0.026] * 3)
    np.testing.assert_allclose(out, expected)
    _check_autodiff(imu, [np.ones(3), np.array([0, 0, 9.81]), np.ones(6)])


def _static_sensors(pitch, roll, hip, knee, wheel):
    up = np.array([-math.sin(pitch), math.cos(pitch) * math.sin(roll),
                   math.cos(pitch) * math.cos(roll)])
    imu = np.concatenate([np.zeros(3), 9.81 * up])
    joints = np.zeros(JOINTS.size)
    for side in ("left", "right"):
        joints[JOINTS[f"{side}_hip_angle"]] = hip
        joints[JOINTS[f"{side}_knee_angle"]] = knee
        joints[JOINTS[f"{side}_wheel_angle"]] = wheel
    return imu, joints


def test_estimator_reads_a_static_pose():
    pitch, roll, hip, knee = 0.3, -0.1, 0.5, -1.4
    imu, joints = _static_sensors(pitch, roll, hip, knee, 2.0)
    estimator = StateEstimator()
    est, context = _update(estimator, [imu, joints], initialize=True)
    assert est[ESTIMATE["pitch"]] == pytest.approx(pitch, abs=1e-12)
    assert est[ESTIMATE["roll"]] == pytest.approx(roll, abs=1e-12)
    theta = pitch + hip + knee / 2
    assert est[ESTIMATE["pendulum"]] == pytest.approx(theta, abs=1e-12)
    assert est[ESTIMATE["leg_length_left"]] == pytest.approx(kinematics.leg_length(knee))
    assert est[ESTIMATE["x"]] == 0.0 and est[ESTIMATE["split"]] == 0.0
    # a periodic update of the same readings changes nothing
    context.SetDiscreteState(estimator.EvalUniquePeriodicDiscreteUpdate(context))
    est2 = estimator.get_output_port(0).Eval(context)
    np.testing.assert_allclose(est2, est, atol=1e-12)
    _check_autodiff(estimator, [imu, joints])


def _primed_level_estimator():
    """A StateEstimator primed on level, static readings (knee at -1.4 rad)."""
    estimator = StateEstimator()
    imu, joints = _static_sensors(0.0, 0.0, 0.0, -1.4, 0.0)
    context = estimator.CreateDefaultContext()
    estimator.get_input_port(1).FixValue(context, joints)
    estimator.get_input_port(0).FixValue(context, imu)
    estimator.prime(context, *[estimator.get_input_port(k).Eval(context) for k in (0, 1)])
    return estimator, context, imu


def test_estimator_attitude_converges_with_its_time_constant():
    """Start believing level; a tilted accelerometer pulls pitch in with tau = 0.5 s."""
    estimator, context, _ = _primed_level_estimator()
    tilted, _ = _static_sensors(0.05, 0.0, 0.0, -1.4, 0.0)
    estimator.get_input_port(0).FixValue(context, tilted)
    for _ in range(500):  # one time constant
        context.SetDiscreteState(estimator.EvalUniquePeriodicDiscreteUpdate(context))
    pitch = estimator.get_output_port(0).Eval(context)[ESTIMATE["pitch"]]
    assert pitch == pytest.approx(0.05 * (1 - math.exp(-1)), rel=0.02)


@pytest.mark.parametrize("axis,rate", [("gyro_x", "roll_rate"), ("gyro_y", "pitch_rate"),
                                       ("gyro_z", "yaw_rate")])
def test_estimator_reads_each_imu_channel_by_its_name(axis, rate):
    """Level and still, one gyro axis turning: only the body rate about that axis reads it;
    the accelerometer's x and z set the pitch."""
    imu, joints = _static_sensors(0.0, 0.0, 0.0, -1.4, 0.0)
    imu[IMU[axis]] = 0.2
    est, _ = _update(StateEstimator(), [imu, joints], initialize=True)
    rates = {r: est[ESTIMATE[r]] for r in ("roll_rate", "pitch_rate", "yaw_rate")}
    assert rates.pop(rate) == pytest.approx(0.2, abs=1e-12)
    assert all(abs(v) < 1e-12 for v in rates.values()), rates
    tilted = np.zeros(IMU.size)
    tilted[IMU["accel_x"]], tilted[IMU["accel_z"]] = -math.sin(0.1), math.cos(0.1)
    est, _ = _update(StateEstimator(), [9.81 * tilted, joints], initialize=True)
    assert est[ESTIMATE["pitch"]] == pytest.approx(0.1, abs=1e-12)


def test_estimator_integrates_the_gyro():
    estimator, context, imu = _primed_level_estimator()
    imu[2] = 0.5  # yaw rate, rad/s
    estimator.get_input_port(0).FixValue(context, imu)
    for _ in range(100):
        context.SetDiscreteState(estimator.EvalUniquePeriodicDiscreteUpdate(context))
    est = estimator.get_output_port(0).Eval(context)
    assert est[ESTIMATE["yaw_rate"]] == pytest.approx(0.5)
    assert est[ESTIMATE["yaw"]] == pytest.approx(0.05, rel=1e-9)


@pytest.fixture(scope="module")
def schedule():
    return BalanceSchedule.from_params()


def test_balance_law_at_trim_gives_the_trim_torque(schedule):
    p = planar.lumped_parameters(0.2)
    eq = planar.trim(p, 0.0)
    e = _estimate(pendulum=eq.q[1])
    u, memory = BalanceLaw(schedule).step(e, _command(), np.zeros(3))
    np.testing.assert_allclose(u, eq.u, atol=1e-3)
    controller = BalanceController(BalanceLaw(schedule))
    torque, _ = _update(controller, [e, _command()])
    np.testing.assert_allclose(torque, u)
    _check_autodiff(controller, [e, _command()])


def test_balance_law_is_minus_K_times_the_deviation(schedule):
    from diablo_drake.control.design import design_balance

    p = planar.lumped_parameters(0.2)
    eq = planar.trim(p, 0.0)
    deviation = np.array([0.01, 0.02, -0.03, 0.1, -0.2, 0.3])
    e = _estimate(pendulum=eq.q[1])
    for k, name in enumerate(["pitch", "pendulum", "x", "pitch_rate", "pendulum_rate", "speed"]):
        e[ESTIMATE[name]] += deviation[k]
    u, _ = BalanceLaw(schedule).step(e, _command(), np.zeros(3))
    K = design_balance(0.2).K
    expected = eq.u - K[:, :6] @ deviation
    np.testing.assert_allclose(u, expected, rtol=2e-3, atol=1e-2)


def test_height_law():
    law = HeightLaw(carried_mass=13.5)
    e = _estimate(leg_length_left=0.19, pendulum_left=0.1, leg_rate_right=0.1)
    forces, _ = law.step(e, _command(leg_accel=1.0), [])
    m = 6.75
    common = 1.0 + 300 * 0.005 - 24 * 0.05  # PD on the mean leg length (0.195 m, 0.05 m/s)
    assert forces[0] == pytest.approx(m * common + m * 9.81 * math.cos(0.1))
    assert forces[1] == pytest.approx(m * common + m * 9.81)
    _check_autodiff(HeightController(law), [e, _command()])


def test_controller_docstrings_show_their_ports(schedule):
    from diablo_drake.controller import LawController

    for system in (BalanceController(BalanceLaw(schedule)),
                   HeightController(HeightLaw(carried_mass=13.5)), RollController(RollLaw()),
                   YawController(YawLaw(gain=(1.0, 0.0, 0.1, 0.0))),
                   SplitAngleController(SplitLaw())):
        doc = type(system).__doc__
        block = doc.split(".. pydrake_system::", 1)[1]
        inputs = [system.get_input_port(k).get_name() for k in range(system.num_input_ports())]
        outputs = [system.get_output_port(k).get_name()
                   for k in range(system.num_output_ports())]
        listed = [line.strip()[2:] for line in block.splitlines() if line.strip()[:2] == "- "]
        assert listed == inputs + outputs, (type(system).__name__, listed)
        assert "<" not in doc and "output_ports:" in block
    assert "output_ports" not in LawController.__doc__  # any law's: named by the law
    assert "``output_name``" in LawController.__doc__


def test_roll_yaw_split_laws():
    e = _estimate(roll=0.1, roll_rate=-0.2, yaw=0.05, yaw_rate=0.1, split=0.2, split_rate=1.0)
    dF, _ = RollLaw().step(e, _command(roll=0.05), [])
    assert dF[0] == pytest.approx(800 * (0.05 - 0.1) + 75 * 0.2) and dF[1] == -dF[0]
    K = (70.0, -20.0, 30.0, -9.0)
    law = YawLaw(gain=K)
    (dtau,), (yaw_d,) = law.step(e, _command(yaw_rate=0.3, split=0.1), [0.04])
    assert yaw_d == pytest.approx(0.04 + 0.0003)
    expected = K[0] * (yaw_d - 0.05) + K[1] * (0.1 - 0.2) + K[2] * 0.2 + K[3] * (0.0 - 1.0)
    assert dtau == pytest.approx(expected)
    (ds,), _ = SplitLaw(kp=21.0, kd=2.0, kg=0.0).step(e, _command(split=0.1, split_rate=0.5),
                                                     [])
    assert ds == pytest.approx(21 * (0.1 - 0.2) + 2 * (0.5 - 1.0))
    # with the gravity feed-forward: kg times the commanded split on top
    (ds,), _ = SplitLaw(kp=21.0, kd=2.0, kg=-16.0).step(
        e, _command(split=0.1, split_rate=0.5), [])
    assert ds == pytest.approx(21 * (0.1 - 0.2) + 2 * (0.5 - 1.0) - 16.0 * 0.1)
    for system in (RollController(RollLaw()), YawController(law),
                   SplitAngleController(SplitLaw())):
        _check_autodiff(system, [e, _command()])


def test_mixer_maps_with_the_leg_jacobian():
    knee = -math.pi / 2
    e = _estimate(knee_left=knee, knee_right=knee)
    mixer = Mixer()
    inputs = [np.array([4.0, 2.0]), np.array([60.0, 70.0]), np.array([5.0, -5.0]),
              np.array([0.5]), np.array([1.0]), e]
    tau, _ = _output(mixer, inputs)
    J = 0.14 * math.sin(math.pi / 4)  # -L sin(knee / 2)
    T_left, T_right = -2.0 - 0.5, -2.0 + 0.5
    expected = {
        "left_hip": T_left, "right_hip": T_right,
        "left_knee": T_left / 2 + J * 65.0, "right_knee": T_right / 2 + J * 65.0,
        "left_wheel": 1.0 - 0.5, "right_wheel": 1.0 + 0.5,
    }
    np.testing.assert_allclose(tau, [expected[n] for n in ACTUATORS.names])
    # The hip and knee torques are J^T [F, T]: check against kinematics.leg_jacobian.
    np.testing.assert_allclose(kinematics.leg_jacobian(knee).T @ [65.0, T_left],
                               [tau[ACTUATORS["left_hip"]], tau[ACTUATORS["left_knee"]]])
    _check_autodiff(mixer, [np.asarray(v, dtype=float) for v in inputs])


def test_command_profile():
    profile = CommandProfile(
        times=(0.0, 1.0, 3.0),
        values={"speed_mps": (0.0, 1.0, 1.0), "yaw_rate_radps": (0, 0, 0.5),
                "leg_length_m": (0.2, 0.1, 0.1), "pitch_rad": (0, 0, 0), "roll_rad": (0, 0, 0),
                "split_rad": (0, 0, 0)},
        split_amplitude_rad=0.5, split_frequency_hz=0.5, split_start_s=1.0,
    )
    c = profile.evaluate(0.5)
    assert c[COMMAND["speed"]] == pytest.approx(0.5)
    assert c[COMMAND["leg_length"]] == pytest.approx(0.15)  # smoothstep mid-point
    assert c[COMMAND["leg_rate"]] == pytest.approx(-0.1 * 1.5)
    c = profile.evaluate(1.5)
    assert c[COMMAND["yaw_rate"]] == pytest.approx(0.125)
    # the wave's envelope grows in by a smoothstep over its first period (2 s): 5/32 at 1/4
    assert c[COMMAND["split"]] == pytest.approx(0.5 * 5 / 32 * math.sin(math.pi * 0.5))
    assert profile.evaluate(3.5)[COMMAND["split"]] == pytest.approx(0.5)  # full amplitude
    assert profile.evaluate(1.0)[COMMAND["split_rate"]] == 0.0  # switched on at zero rate
    h = 1e-6
    for t in (1.7, 2.9, 4.2):  # the rate is the split's derivative (central difference)
        fd = (profile.evaluate(t + h)[COMMAND["split"]]
              - profile.evaluate(t - h)[COMMAND["split"]]) / (2 * h)
        assert profile.evaluate(t)[COMMAND["split_rate"]] == pytest.approx(fd, abs=1e-5)
    c = profile.evaluate(10.0)
    assert c[COMMAND["speed"]] == 1.0 and c[COMMAND["leg_rate"]] == 0.0
    source = CommandSource(profile)
    context = source.CreateDefaultContext()
    context.SetTime(0.5)
    np.testing.assert_allclose(source.get_output_port(0).Eval(context), profile.evaluate(0.5))
    ad = source.ToAutoDiffXd()
    ad.get_output_port(0).Eval(ad.CreateDefaultContext())


def test_layouts_are_consistent():
    assert IMU.size == 6 and JOINTS.size == 12 and ACTUATORS.size == 6
    assert ESTIMATE.names[:6] == ["pitch", "pendulum", "x", "pitch_rate", "pendulum_rate",
                                  "speed"]


def _every_tenth():
    """A system whose update changes its state at every tenth tick and does nothing (returns
    DidNothing) at the others; it counts its updates and its output's computations."""
    from pydrake.systems.framework import EventStatus, LeafSystem

    class EveryTenth(LeafSystem):
        def __init__(self):
            super().__init__()
            self.updates = self.outputs = 0
            self.state = self.DeclareDiscreteState(1)
            self.DeclarePeriodicDiscreteUpdateEvent(0.001, 0.0, self._update)
            self.DeclareVectorOutputPort(
                "y", 1, self._calc, prerequisites_of_calc={self.discrete_state_ticket(self.state)})

        def _update(self, context, discrete_state):
            self.updates += 1
            if self.updates % 10:
                return EventStatus.DidNothing()
            discrete_state.get_mutable_vector(self.state).SetAtIndex(0, self.updates)
            return EventStatus.Succeeded()

        def _calc(self, context, output):
            self.outputs += 1
            output.SetAtIndex(0, context.get_discrete_state(self.state).GetAtIndex(0))

    return EveryTenth()


def _read_after_every_tick(diagram, system, ticks=100):
    from pydrake.systems.analysis import Simulator

    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    system_context = system.GetMyContextFromRoot(context) if diagram is not system else context
    for _ in range(ticks):
        simulator.AdvanceTo(context.get_time() + 0.001)
        system.get_output_port().Eval(system_context)
    return system.get_output_port().Eval(system_context)[0]


def test_an_update_that_did_nothing_is_not_applied_alone():
    """Drake does not apply a discrete update whose handler returns DidNothing when nothing
    else updates at that tick: the output computed from the state stays cached."""
    system = _every_tenth()
    value = _read_after_every_tick(system, system)
    n = system.updates
    assert n >= 100
    assert value == 10 * (n // 10)
    assert system.outputs == n // 10 + 1  # once per change, and once for the initial state


def test_an_update_that_did_nothing_is_applied_beside_a_busy_one():
    """In a diagram where another system updates at the same tick, the diagram's update is
    applied whole, the idle system's unchanged state included: its output is recomputed
    after every tick. So DidNothing spares a system of ours its work, not the recomputation
    downstream of its state (what benchmarks/variants.py's ``manager_idle`` leaves in)."""
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import DiscreteTimeDelay

    builder = DiagramBuilder()
    system = builder.AddSystem(_every_tenth())
    busy = builder.AddSystem(DiscreteTimeDelay(0.001, 1, 1))  # updates every tick
    builder.Connect(system.get_output_port(), busy.get_input_port())
    value = _read_after_every_tick(builder.Build(), system)
    n = system.updates
    assert value == 10 * (n // 10)  # the state itself is still only changed every tenth
    assert system.outputs >= n  # but the output is recomputed after every tick
