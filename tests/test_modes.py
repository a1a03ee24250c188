"""The mode machinery (control/modes.py): the contact estimate against the mixer's own
forward map and against physics (weight at rest, zero in free fall), the transitions, the
shaper's identity in balance, and AutoDiff conversion. The scenarios themselves (stand-up,
sit-down, jump, recovery) are asserted in tests/test_reproduce.py."""

import math

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd

from diablo_drake.control.mixer import mix
from diablo_drake.control.mode_outputs import CommandShaper, ModeTorque, shaped_command
from diablo_drake.control.modes import (
    MODE,
    MODE_STATE,
    PHASE,
    ModeConfig,
    ModeManager,
    leg_forces,
)
from diablo_drake.signals import ACTUATORS, COMMAND, ESTIMATE, IMU, JOINTS

L_LINK = 0.14
WEIGHT = 22.9 * 9.81
M_U = 2.95


def _estimate(leg=0.2, **fields):
    e = np.zeros(ESTIMATE.size)
    knee = -2.0 * math.acos(leg / (2 * L_LINK))
    for side in ("left", "right"):
        e[ESTIMATE[f"leg_length_{side}"]] = leg
        e[ESTIMATE[f"knee_{side}"]] = knee
    for name, value in fields.items():
        e[ESTIMATE[name]] = value
    return e


def _command(request=-1.0):
    c = np.zeros(COMMAND.size)
    c[COMMAND["leg_length"]], c[COMMAND["mode_request"]], c[COMMAND["mode"]] = 0.2, request, -1
    return c


def test_leg_forces_invert_the_mixer():
    rng = np.random.default_rng(0)
    for _ in range(20):
        leg = rng.uniform(0.07, 0.26)
        e = _estimate(leg)
        F = rng.uniform(-50, 150, 2)
        tau_H = rng.uniform(-5, 5)
        torque = mix([tau_H, 0.0], F, [0.0, 0.0], [0.0], [0.0], e, L_LINK)
        np.testing.assert_allclose(leg_forces(e, torque, L_LINK), F, rtol=1e-9, atol=1e-9)


def _manager_step(manager, state, estimate, command, torque, imu, status=(0, 0, -1), t=0.0):
    return np.array([float(v) for v in manager.step(t, state, estimate, command, torque,
                                                      np.asarray(status, float), imu)])


def _initial(manager):
    return manager.CreateDefaultContext().get_discrete_state(0).CopyToVector()


def _standing_torque(leg, share_n):
    """Knee torques that push each leg with share_n (what the height controller does)."""
    return mix([0.0, 0.0], [share_n, share_n], [0.0, 0.0], [0.0], [0.0], _estimate(leg), L_LINK)


def test_contact_estimate_reads_the_weight_at_rest_and_zero_in_free_fall():
    manager = ModeManager(ModeConfig(), L_LINK, M_U, WEIGHT)
    body_share = 0.5 * (WEIGHT - 2 * M_U * 9.81)  # each leg carries half of what it lifts
    rest_imu = np.zeros(IMU.size)
    rest_imu[IMU["accel_z"]] = 9.81
    state = _initial(manager)
    for _ in range(100):  # the 10 ms low-pass settles
        state = _manager_step(manager, state, _estimate(), _command(),
                              _standing_torque(0.2, body_share), rest_imu)
    ground = state[MODE_STATE["force_left"]] + state[MODE_STATE["force_right"]]
    assert ground == pytest.approx(WEIGHT, rel=1e-6)  # body share + the wheels' own weight
    assert state[MODE_STATE["airborne"]] == 0.0
    # free fall: the accelerometer reads 0 and the legs push nothing
    fall_imu = np.zeros(IMU.size)
    airborne_at = None
    for k in range(60):
        state = _manager_step(manager, state, _estimate(), _command(), np.zeros(6), fall_imu,
                              t=0.001 * k)
        if state[MODE_STATE["airborne"]] and airborne_at is None:
            airborne_at = k
    assert airborne_at is not None and 5 <= airborne_at <= 40  # filter + 10 ms dwell
    assert abs(state[MODE_STATE["force_left"]]) < 1.0
    # a lifted robot in balance goes to the jump's flight (wheels stopped)
    assert state[MODE_STATE["mode"]] == MODE["jump"]
    assert state[MODE_STATE["phase"]] == PHASE["flight"]


def test_after_a_fall_it_recovers_only_from_a_level_rest():
    manager = ModeManager(ModeConfig(), L_LINK, M_U, WEIGHT)
    imu = np.zeros(IMU.size)
    imu[IMU["accel_z"]] = 9.81
    state = _initial(manager)
    state = _manager_step(manager, state, _estimate(0.04), _command(), np.zeros(6), imu,
                          status=(1, 1, 0.0), t=1.0)
    assert state[MODE_STATE["mode"]] == MODE["safe"]
    on_side = _estimate(0.04, roll=1.2)
    for k in range(2000):
        side = _manager_step(manager, state, on_side, _command(), np.zeros(6), imu,
                             status=(1, 1, 0.0), t=1.001 + 0.001 * k)
    assert side[MODE_STATE["mode"]] == MODE["safe"]  # on its side: it stays safe
    level = state
    for k in range(2000):
        level = _manager_step(manager, level, _estimate(0.04), _command(), np.zeros(6), imu,
                              status=(1, 1, 0.0), t=1.001 + 0.001 * k)
        if level[MODE_STATE["mode"]] == MODE["recovery"]:
            break
    assert level[MODE_STATE["mode"]] == MODE["recovery"]
    assert 0.5 <= 0.001 * k <= 0.6  # after half a second at rest


def test_requests_are_taken_only_from_the_modes_that_allow_them():
    manager = ModeManager(ModeConfig(), L_LINK, M_U, WEIGHT)
    imu = np.zeros(IMU.size)
    imu[IMU["accel_z"]] = 9.81
    torque = _standing_torque(0.2, 0.5 * (WEIGHT - 2 * M_U * 9.81))
    state = _initial(manager)
    state = _manager_step(manager, state, _estimate(), _command(MODE["stand_up"]), torque, imu)
    assert state[MODE_STATE["mode"]] == MODE["balance"]  # stand-up only from crawl
    state = _manager_step(manager, state, _estimate(), _command(MODE["sit_down"]), torque, imu,
                          t=0.001)
    assert state[MODE_STATE["mode"]] == MODE["sit_down"]


def test_shaper_is_the_identity_in_balance_and_ramps_elsewhere():
    config = ModeConfig()
    state = np.zeros(MODE_STATE.size)
    c = _command()
    c[COMMAND["speed"]] = 1.3
    out, ramp = shaped_command(c, state, config)
    expected = c.copy()
    expected[COMMAND["mode"]], expected[COMMAND["hold"]] = MODE["balance"], 0.0
    np.testing.assert_array_equal(out, expected)
    assert ramp is None
    state[MODE_STATE["mode"]] = MODE["crawl"]
    out, _ = shaped_command(c, state, config)
    # crawl: the balance stack held, the wheels' law drives at the commanded speed
    assert out[COMMAND["hold"]] == 1.0 and out[COMMAND["speed"]] == 1.3
    state[MODE_STATE["mode"]] = MODE["recovery"]
    out, _ = shaped_command(c, state, config)
    assert out[COMMAND["hold"]] == 1.0 and out[COMMAND["speed"]] == 0.0
    state[MODE_STATE["mode"]], state[MODE_STATE["phase_start_leg_m"]] = MODE["stand_up"], 0.04
    shaper = CommandShaper(config)
    context = shaper.CreateDefaultContext()
    shaper.get_input_port(0).FixValue(context, c)
    shaper.get_input_port(1).FixValue(context, state)
    for t, leg in ((0.0, 0.04), (1.0, 0.12), (2.0, 0.2), (3.0, 0.2)):  # smoothstep, 2 s
        context.SetTime(t)
        assert shaper.get_output_port(0).Eval(context)[COMMAND["leg_length"]] == \
            pytest.approx(leg)


def _autodiff_input(name, size):
    """A plausible input: standing at 0.2 m, driving at 0.3 m/s, 1 g on the IMU."""
    value = np.zeros(size)
    if name == "estimate":
        value = _estimate(speed=0.3, pitch_rate=0.05)
    elif name == "imu":
        value[IMU["accel_z"]] = 9.81
    elif name == "command":
        value[COMMAND["leg_length"]], value[COMMAND["speed"]] = 0.2, 0.3
    elif name in ("torque", "stack_torque"):
        value[:] = 0.5
    return value


@pytest.mark.parametrize("make", [
    lambda: ModeManager(ModeConfig(), L_LINK, M_U, WEIGHT),
    lambda: CommandShaper(ModeConfig()),
    lambda: ModeTorque(ModeConfig()),
])
def test_autodiff_conversion(make):
    """The AutoDiff system gives the float system's values (finite, the same size), and
    finite derivatives, at the same inputs: its output and, if it has one, its update."""
    system = make()
    ad = system.ToAutoDiffXd()
    contexts = system.CreateDefaultContext(), ad.CreateDefaultContext()
    for k in range(system.num_input_ports()):
        port = system.get_input_port(k)
        value = _autodiff_input(port.get_name(), port.size())
        port.FixValue(contexts[0], value)
        ad.get_input_port(k).FixValue(contexts[1],
                                      np.array([AutoDiffXd(v, [1.0]) for v in value]))

    def check(float_values, ad_values):
        float_values = np.asarray(float_values, dtype=float)
        assert len(ad_values) == len(float_values) > 0
        values = np.array([v.value() for v in ad_values])
        derivatives = [v.derivatives() for v in ad_values]
        assert np.all(np.isfinite(values)) and np.all(np.isfinite(float_values))
        assert all(np.all(np.isfinite(d)) for d in derivatives)
        np.testing.assert_array_equal(values, float_values)

    if system.num_discrete_state_groups():
        updates = [s.EvalUniquePeriodicDiscreteUpdate(c).get_vector().CopyToVector()
                   for s, c in ((system, contexts[0]), (ad, contexts[1]))]
        check(*updates)
    output = system.get_output_port(0)
    assert output.size() == ad.get_output_port(0).size()
    check(output.Eval(contexts[0]), ad.get_output_port(0).Eval(contexts[1]))
    assert len(output.Eval(contexts[0])) == output.size()


def test_crawl_torques_hold_the_folded_pose():
    config = ModeConfig()
    state = np.zeros(MODE_STATE.size)
    state[MODE_STATE["mode"]] = MODE["crawl"]
    knee = -2.0 * math.acos(config.crawl_leg_m / (2 * L_LINK))
    joints = np.zeros(JOINTS.size)
    for side in ("left", "right"):
        joints[JOINTS[f"{side}_knee_angle"]] = knee
        joints[JOINTS[f"{side}_hip_angle"]] = config.crawl_pendulum_rad - 0.5 * knee
    torque = ModeTorque(config)
    context = torque.CreateDefaultContext()
    for port, value in (("stack_torque", np.full(6, 9.0)), ("mode", state),
                        ("estimate", _estimate(config.crawl_leg_m)), ("joints", joints),
                        ("command", _command())):
        torque.GetInputPort(port).FixValue(context, value)
    out = torque.get_output_port(0).Eval(context)
    np.testing.assert_allclose(out, 0.0, atol=1e-9)  # in the pose, at rest: no torque
    assert ACTUATORS.size == 6


def test_a_lifted_robot_stops_its_wheels(tmp_path):
    """Lifted by a hand on the head (250 N up, more than its weight), the contact estimate
    notices within 50 ms of the wheels leaving the ground (true clearance > 5 mm) and the
    wheels are only damped: the balance law would spin them up chasing the swinging rods."""
    from diablo_drake.scenarios.config import load_scenario
    from diablo_drake.scenarios.run import run_scenario

    path = tmp_path / "lifted.yaml"
    path.write_text(
        "name: lifted\nduration_s: 1.4\ninitial: {leg_length_m: 0.20}\n"
        "commands:\n  - {t: 0.0, speed_mps: 0.0, leg_length_m: 0.20}\n"
        "pushes: [{t: 1.0, duration_s: 0.4, force_n: [0.0, 0.0, 250.0]}]\n")
    result = run_scenario(load_scenario(path))
    cols, t = result.columns(), result.times
    off = t[np.argmax(cols["wheel_clearance_m"] > 0.005)]
    flight = (cols["mode"] == MODE["jump"]) & (cols["mode_phase"] == PHASE["flight"])
    assert flight.any()
    detected = t[np.argmax(flight)]
    assert detected - off < 0.05, (off, detected)
    assert np.max(np.abs(cols["tau_left_wheel"][flight])) < 5.0
    assert np.max(np.abs(cols["tau_right_wheel"][flight])) < 5.0


@pytest.mark.parametrize("mode, phase", [("balance", 0), ("crawl", 0), ("jump", "flight"),
                                         ("stand_up", 0)])
def test_the_mode_switches_pass_what_the_shaper_and_mode_torque_give(mode, phase):
    """The controller's C++ route (mode_outputs.add_mode_switches): in balance the Selector's
    command and the stack's torques, elsewhere the Python systems' outputs. The oracle is the
    Python systems' own outputs on the same context, in every mode (they are exact in
    balance too, where the switch does not evaluate them)."""
    from diablo_drake.config import load_config
    from diablo_drake.control.modes import ROUTE_BALANCE, ROUTE_MODES
    from diablo_drake.diagram import build_diablo_diagram

    built = build_diablo_diagram(load_config("balance", warn=False))
    ctx = built.diagram.CreateDefaultContext()
    built.diagram.ForcedPublish(ctx)
    manager = built.systems["mode_manager"]
    sub = manager.GetMyContextFromRoot(ctx)
    state = sub.get_discrete_state(0).CopyToVector()
    state[MODE_STATE["mode"]] = MODE[mode]
    state[MODE_STATE["phase"]] = PHASE[phase] if isinstance(phase, str) else phase
    sub.SetDiscreteState(0, state)
    route = manager.GetOutputPort("route").Eval(sub)
    assert route == (ROUTE_BALANCE if mode == "balance" else ROUTE_MODES)
    controller = built.systems["controller"]
    c_ctx = controller.GetMyContextFromRoot(ctx)
    shaper, mode_torque = built.systems["command_shaper"], built.systems["mode_torque"]
    np.testing.assert_array_equal(
        controller.GetOutputPort("shaped_command").Eval(c_ctx),
        shaper.GetOutputPort("command").Eval(shaper.GetMyContextFromRoot(ctx)))
    supervisor_in = built.systems["supervisor"].GetInputPort("torque_command")
    np.testing.assert_array_equal(
        supervisor_in.Eval(built.systems["supervisor"].GetMyContextFromRoot(ctx)),
        mode_torque.GetOutputPort("torque_command").Eval(mode_torque.GetMyContextFromRoot(ctx)))
    if mode == "balance":  # the command as is, with mode and hold written in
        command = built.systems["speed_shaper"].GetOutputPort("command").Eval(
            built.systems["speed_shaper"].GetMyContextFromRoot(ctx)).copy()
        command[COMMAND["mode"]], command[COMMAND["hold"]] = MODE["balance"], 0.0
        np.testing.assert_array_equal(
            controller.GetOutputPort("shaped_command").Eval(c_ctx), command)
