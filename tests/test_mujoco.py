"""The second engine (diablo_drake.mujoco): the MJCF against the Drake plant, the laws in
the MuJoCo loop, and ``diablo-drake crosscheck``."""

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from diablo_drake.config import load_config  # noqa: E402
from diablo_drake.model import kinematics, robot  # noqa: E402
from diablo_drake.mujoco.model import MOTOR_JOINTS, StateMap, drake_plant, mjcf  # noqa: E402
from diablo_drake.params import Geometry  # noqa: E402
from diablo_drake.signals import SIDES  # noqa: E402

TOL = 1e-6  # the agreement bound (they agree to ~1e-15: the same numbers, parsed)


@pytest.fixture(scope="module")
def engines():
    config = load_config("balance", warn=False)
    model = mujoco.MjModel.from_xml_string(mjcf(config))
    plant, _, handles = drake_plant(config)
    return model, mujoco.MjData(model), plant, handles, StateMap.build(plant, model)


def _body(model, name):
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)


def test_mjcf_mass_inertia_limits_and_wheel_agree_with_the_plant(engines):
    model, data, plant, handles, _ = engines
    context = plant.CreateDefaultContext()
    assert abs(model.body_subtreemass[_body(model, "head")] - plant.CalcTotalMass(context)) \
        < TOL
    # each body's spatial inertia about its origin, in its own frame
    for index in plant.GetBodyIndices(handles.model_instance):
        body = plant.get_body(index)
        b = _body(model, body.name())
        M = body.CalcSpatialInertiaInBodyFrame(context)
        assert abs(model.body_mass[b] - M.get_mass()) < TOL, body.name()
        assert np.abs(model.body_ipos[b] - M.get_com()).max() < TOL, body.name()
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, model.body_iquat[b])
        R = R.reshape(3, 3)
        I_mj = R @ np.diag(model.body_inertia[b]) @ R.T  # about the CoM, body frame
        I_drake = M.Shift(M.get_com()).CalcRotationalInertia().CopyToFullMatrix3()
        assert np.abs(I_mj - I_drake).max() < TOL, body.name()
    # the knee's limits and the wheel radius
    for side in SIDES:
        knee = handles.leg(side).knee
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{side}_knee_joint")
        assert model.jnt_limited[j]
        assert np.abs(model.jnt_range[j] - [knee.position_lower_limits()[0],
                                            knee.position_upper_limits()[0]]).max() < TOL
        g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{side}_wheel_sphere")
        assert model.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE
        assert abs(model.geom_size[g][0] - Geometry().wheel_radius_m) < TOL
    assert model.neq == 2 and all(model.eq_type == mujoco.mjtEq.mjEQ_CONNECT)
    assert model.nu == 6 and model.opt.timestep == 0.001


@pytest.mark.parametrize("leg_length", np.linspace(0.04, 0.268, 6))
def test_mjcf_com_and_leg_kinematics_agree_over_the_leg_range(engines, leg_length):
    """At poses over the legs' range (rods leaning, head pitched, yawed), the CoM, every
    body's pose, the legs' (length, rod angle) and the loop pins agree with Drake's."""
    model, data, plant, handles, states = engines
    context = plant.CreateDefaultContext()
    for pendulum, pitch, yaw in ((0.0, 0.0, 0.0), (0.3, -0.2, 0.7), (-0.4, 0.3, -1.2)):
        robot.standing_state(plant, context, handles, leg_length_m=leg_length,
                             pendulum_rad=pendulum, pitch_rad=pitch)
        q = plant.GetPositions(context)
        if yaw:  # a heading too: the base's quaternion, turned about z
            from pydrake.math import RigidTransform, RotationMatrix

            X = handles.base_joint.GetPose(context)
            handles.base_joint.SetPose(context, RigidTransform(
                RotationMatrix.MakeZRotation(yaw).multiply(X.rotation()), X.translation()))
            q = plant.GetPositions(context)
        data.qpos[:] = states.qpos(q)
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        head = _body(model, "head")
        assert np.abs(data.subtree_com[head]
                      - plant.CalcCenterOfMassPositionInWorld(context)).max() < TOL
        for index in plant.GetBodyIndices(handles.model_instance):
            body = plant.get_body(index)
            X = plant.EvalBodyPoseInWorld(context, body)
            b = _body(model, body.name())
            assert np.abs(data.xpos[b] - X.translation()).max() < TOL, body.name()
            assert np.abs(data.xmat[b].reshape(3, 3) - X.rotation().matrix()).max() < TOL
        g = handles.geometry
        R_WH = data.xmat[head].reshape(3, 3)
        for side in SIDES:
            # the leg in the heading frame, as metrics' leg_from_plant measures it
            hip = robot.hip_position_in_head(handles, side)
            d_W = data.xpos[_body(model, f"{side}_wheel")] - (data.xpos[head] + R_WH @ hip)
            c, s = math.cos(-yaw), math.sin(-yaw)
            d = np.array([c * d_W[0] - s * d_W[1], s * d_W[0] + c * d_W[1], d_W[2]])
            length, rod = math.hypot(d[0], d[2]), math.atan2(-d[0], -d[2])
            assert abs(length - leg_length) < TOL
            assert abs(rod - pendulum) < TOL
            expected = robot.leg_from_plant(plant, context, handles, side)
            assert abs(length - expected[0]) < TOL and abs(rod - expected[1]) < TOL
            # the loop is closed at the pose Drake puts on the loop manifold
            pins = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"{side}_{b}_loop_pin")
                    for b in ("coupler", "shin")]
            assert np.linalg.norm(data.site_xpos[pins[0]] - data.site_xpos[pins[1]]) < TOL
            knee = data.qpos[model.jnt_qposadr[mujoco.mj_name2id(
                model, mujoco.mjtObj.mjOBJ_JOINT, f"{side}_knee_joint")]]
            assert abs(kinematics.leg_length(knee, g.thigh_length_m) - leg_length) < TOL


def test_state_map_round_trips_the_plant_state(engines):
    model, data, plant, handles, states = engines
    context = plant.CreateDefaultContext()
    robot.standing_state(plant, context, handles, leg_length_m=0.2, pendulum_rad=0.1)
    x = plant.GetPositionsAndVelocities(context)
    rng = np.random.default_rng(0)
    v = rng.normal(size=plant.num_velocities())
    plant.SetVelocities(context, v)
    x = plant.GetPositionsAndVelocities(context)
    qpos = states.qpos(x[:plant.num_positions()])
    # MuJoCo's free joint: linear velocity in the world, angular in the body
    R = plant.EvalBodyPoseInWorld(context, handles.head).rotation().matrix()
    base = handles.base_joint.velocity_start()
    qvel = np.zeros(model.nv)
    qvel[0:3] = v[base + 3:base + 6]
    qvel[3:6] = R.T @ v[base:base + 3]
    qvel[states.mj_v] = v[states.drake_v]
    assert np.abs(states.drake_state(qpos, qvel) - x).max() < 1e-12
    assert [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, model.actuator_trnid[i][0])
            for i in range(model.nu)] == list(MOTOR_JOINTS)


def test_sensor_models_are_the_datasheet_formulas():
    """The sensor functions the MuJoCo loop and the Drake systems share, against the models
    written out here with numpy: IMU (y + b) + sigma e, encoders quantised to 2 pi / 16384
    with rates plus sigma e; the Drake systems' outputs are the same numbers."""
    from diablo_drake.hardware.sensors import (
        ImuSensor,
        JointEncoders,
        SensorNoise,
        encoder_reading,
        imu_reading,
    )

    rng = np.random.default_rng(1)
    noise = SensorNoise(scale=1.3)
    bias = rng.normal(size=6) * 0.01
    ideal, e = rng.normal(size=6), rng.normal(size=6)
    sigma = np.array([0.0037 * 1.3] * 3 + [0.026 * 1.3] * 3)  # BMI088 (SensorNoise), x1.3
    expected = (ideal + bias) + sigma * e
    assert imu_reading(ideal.tolist(), bias.tolist(), sigma.tolist(), e.tolist()) \
        == expected.tolist()
    imu = ImuSensor(noise, bias)
    ctx = imu.CreateDefaultContext()
    imu.GetInputPort("angular_velocity").FixValue(ctx, ideal[:3])
    imu.GetInputPort("specific_force").FixValue(ctx, ideal[3:])
    imu.GetInputPort("noise").FixValue(ctx, e)
    np.testing.assert_allclose(imu.GetOutputPort("imu").Eval(ctx), expected, rtol=0,
                               atol=1e-15)

    state, e = rng.normal(size=12), rng.normal(size=6)
    step = 2 * np.pi / 16384
    expected = np.concatenate([np.round(state[:6] / step) * step,
                               state[6:] + noise.joint_rate_sigma_radps * 1.3 * e])
    np.testing.assert_allclose(encoder_reading(state[:6].tolist(), state[6:].tolist(), noise,
                                               e.tolist()), expected, rtol=0, atol=1e-15)
    encoders = JointEncoders(list(range(6)), list(range(6, 12)), 12, noise)
    ctx = encoders.CreateDefaultContext()
    encoders.GetInputPort("plant_state").FixValue(ctx, state)
    encoders.GetInputPort("noise").FixValue(ctx, e)
    np.testing.assert_allclose(encoders.GetOutputPort("joints").Eval(ctx), expected, rtol=0,
                               atol=1e-15)


def test_the_laws_balance_on_mujoco():
    """``balance`` (0.1 rad start tilt, noise on) for 3 s on MuJoCo: up, and settled at the
    statics' lean. Bounds: the trim lean is set by the mass properties (identical) and the
    laws' trim, so the settled mean is held to 5 mrad of the balance design's trim at
    0.20 m (-0.0875 rad here; Drake settles at the same, docs/crosscheck.md); the peak is
    the start tilt's plus the recovery's overshoot, which stays under 0.2 rad."""
    from diablo_drake.control.balance import BalanceSchedule
    from diablo_drake.mujoco.loop import simulate

    config = load_config("balance", warn=False)
    result = simulate(config, 3.0)
    m = result.metrics
    assert not m["fell"], m["fell_reason"]
    trim = float(BalanceSchedule.from_params(config.params).trim(0.20, 0.0)[0])
    assert abs(m["settled_pendulum_mean_rad"] - trim) < 0.005
    assert m["max_abs_pendulum_rad"] < 0.2
    assert m["max_abs_pitch_rad"] < 0.05
    # the loops stay closed to a fraction of a millimetre (MuJoCo's soft connect)
    assert result.extras["loop_error_m"].max() < 5e-4


def test_crosscheck_cli_json_has_the_documented_keys(capsys, tmp_path, monkeypatch):
    from diablo_drake.cli import main

    monkeypatch.chdir(tmp_path)
    assert main(["crosscheck", "balance", "--duration", "1", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["plot"] is None and not list(tmp_path.iterdir())  # no figure unasked
    assert set(report) >= {"scenario", "duration_s", "fell", "fell_time_s", "realtime_factor",
                           "metrics", "within_tolerance", "outside_tolerance", "mujoco",
                           "engines", "plot", "known_differences", "differences_doc"}
    assert set(report["realtime_factor"]) == {"drake", "mujoco"}
    assert set(report["engines"]) == {"drake", "mujoco"}
    row = report["metrics"][0]
    assert set(row) == {"metric", "drake", "mujoco", "difference", "tolerance_abs",
                        "tolerance_rel", "within", "reason"}
    from diablo_drake.mujoco.crosscheck import REPORTED, TOLERANCES

    assert [r["metric"] for r in report["metrics"]] == [*TOLERANCES, *REPORTED]
    assert report["fell"] == {"drake": False, "mujoco": False}


def test_crosscheck_figure_only_when_asked(tmp_path, monkeypatch):
    from diablo_drake.mujoco.crosscheck import figure_path

    monkeypatch.chdir(tmp_path)
    assert figure_path("balance", None, json_output=True) is None
    assert figure_path("balance", "none") is None
    assert figure_path("balance", "f.png", json_output=True) == "f.png"
    assert not list(tmp_path.iterdir())
    assert figure_path("yaw-turn", None) == str(Path("out") / "crosscheck" / "yaw-turn.png")
    assert (tmp_path / "out" / "crosscheck").is_dir()


def _docs_outside_tolerance() -> dict:
    """docs/crosscheck.md's results table: the metrics outside tolerance, by scenario."""
    text = (Path(__file__).parents[1] / "docs" / "crosscheck.md").read_text()
    rows = text.split("## The results", 1)[1].split("\n\n", 2)[1].splitlines()[2:]
    return {row.split("|")[1].strip(): set(re.findall(r"`(\w+)`", row.split("|")[3]))
            for row in rows}


def test_known_differences_are_the_docs_results():
    from diablo_drake.mujoco.crosscheck import KNOWN_DIFFERENCES, SCENARIOS

    documented = _docs_outside_tolerance()
    assert set(documented) == set(SCENARIOS)
    assert {s: set(KNOWN_DIFFERENCES.get(s, {})) for s in SCENARIOS} == documented
    assert "\n## What differs, and why\n" in (Path(__file__).parents[1] / "docs"
                                               / "crosscheck.md").read_text()


def test_crosscheck_report_points_to_the_known_differences():
    from diablo_drake.mujoco.crosscheck import format_report, known_differences

    def row(metric, within):
        return {"metric": metric, "drake": 0.06, "mujoco": 0.03, "difference": -0.03,
                "tolerance_abs": 0.01, "tolerance_rel": 0.3, "within": within, "reason": ""}

    outside = ["max_abs_split_rad", "distance_m"]
    report = {"scenario": "yaw-turn", "duration_s": 9.0, "fell": {"drake": False,
                                                                  "mujoco": False},
              "metrics": [row("max_abs_split_rad", False), row("distance_m", False),
                          row("speed_rmse_mps", True)],
              "within_tolerance": False, "outside_tolerance": outside,
              "known_differences": known_differences("yaw-turn", outside),
              "mujoco": {"mean_wheel_penetration_m": 2.4e-4, "max_loop_pin_gap_m": 2e-5}}
    assert list(report["known_differences"]) == ["max_abs_split_rad"]
    lines = format_report(report).splitlines()
    split = next(line for line in lines if line.strip().startswith("max_abs_split_rad"))
    assert split.endswith("OUTSIDE (known)")
    distance = next(line for line in lines if line.strip().startswith("distance_m"))
    assert distance.endswith("OUTSIDE")
    assert any(line.strip().startswith("known difference: max_abs_split_rad")
               and "docs/crosscheck.md" in line for line in lines)
    assert any("not among the known differences" in line and line.endswith("distance_m")
               for line in lines)


def test_crosscheck_bad_scenario_is_one_line(capsys, tmp_path):
    from diablo_drake.cli import main

    assert main(["crosscheck", "no-such-scenario"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no-such-scenario" in err[0]
    slow = tmp_path / "slow.yaml"  # MuJoCo steps once per controller period, at 1 ms
    slow.write_text("name: slow\ncontrollers: {balance: {dt_s: 0.002}}\n")
    assert main(["crosscheck", str(slow)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "dt_s=0.002" in err[0]


def test_crosscheck_without_mujoco_says_how_to_install(capsys, monkeypatch):
    import sys

    from diablo_drake.cli import main

    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco -> ImportError
    assert main(["crosscheck", "balance"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pip install 'diablo-drake[mujoco]'" in err[0]


def test_velocities_and_gyro_agree_with_the_plant(engines):
    """Independent of StateMap's own convention: at a random state, every body's spatial
    velocity (MuJoCo's mj_objectVelocity) and the gyro (IMU site) are Drake's."""
    model, data, plant, handles, states = engines
    context = plant.CreateDefaultContext()
    robot.standing_state(plant, context, handles, leg_length_m=0.15, pendulum_rad=0.2,
                         pitch_rad=-0.1)
    rng = np.random.default_rng(3)
    v = rng.normal(size=plant.num_velocities())
    plant.SetVelocities(context, v)
    x = plant.GetPositionsAndVelocities(context)
    # MuJoCo's qvel from Drake's v by the documented free-joint convention, checked below
    R = plant.EvalBodyPoseInWorld(context, handles.head).rotation().matrix()
    b = handles.base_joint.velocity_start()
    data.qpos[:] = states.qpos(x[:plant.num_positions()])
    data.qvel[:] = 0.0
    data.qvel[0:3], data.qvel[3:6] = v[b + 3:b + 6], R.T @ v[b:b + 3]
    data.qvel[states.mj_v] = v[states.drake_v]
    mujoco.mj_forward(model, data)
    for index in plant.GetBodyIndices(handles.model_instance):
        body = plant.get_body(index)
        V = plant.EvalBodySpatialVelocityInWorld(context, body)
        out = np.zeros(6)  # (angular, linear), world frame, at the body origin
        mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_XBODY,
                                 _body(model, body.name()), out, 0)
        assert np.abs(out[:3] - V.rotational()).max() < TOL, body.name()
        assert np.abs(out[3:] - V.translational()).max() < TOL, body.name()
    gyro = data.sensordata[model.sensor_adr[mujoco.mj_name2id(
        model, mujoco.mjtObj.mjOBJ_SENSOR, "gyro")]:][:3]
    assert np.abs(gyro - R.T @ v[b:b + 3]).max() < TOL  # IMU frame = head frame


def test_push_is_a_force_at_the_head_origin(engines):
    """The push wrench (xfrc_applied at the CoM) is the force at the head's origin, as
    Drake's PushSource applies it: no moment about the origin (the free joint's anchor)."""
    from diablo_drake.mujoco.loop import MujocoLoop

    loop = MujocoLoop(load_config("balance", {"pushes": [
        {"t": 0.0, "duration_s": 0.1, "force_n": [30.0, -20.0, 10.0]}]}, warn=False))
    m, d = loop.model, loop.data
    d.qpos[:] = loop.map.qpos(loop.q0)
    mujoco.mj_forward(m, d)
    loop._push(0.05)
    head = loop._head
    qfrc = np.zeros(m.nv)
    mujoco.mj_applyFT(m, d, d.xfrc_applied[head, :3].copy(), d.xfrc_applied[head, 3:].copy(),
                      d.xipos[head].copy(), head, qfrc)
    assert np.abs(qfrc[0:3] - [30.0, -20.0, 10.0]).max() < 1e-9
    assert np.abs(qfrc[3:6]).max() < 1e-9  # moment about the head's origin
    loop._push(0.2)
    assert not d.xfrc_applied[head].any()


def test_mujoco_warnings_go_to_the_logger_not_to_a_file(tmp_path, monkeypatch, caplog):
    """MuJoCo's own handler appends its warnings to MUJOCO_LOG.TXT in the working directory;
    diablo_drake.mujoco logs them instead, and the diverged state is still counted."""
    import diablo_drake.mujoco  # noqa: F401  (installs the handler)

    monkeypatch.chdir(tmp_path)
    model = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body><freejoint/><geom size='0.1'/></body></worldbody></mujoco>")
    data = mujoco.MjData(model)
    data.qvel[0] = float("nan")
    with caplog.at_level("WARNING", logger="diablo_drake.mujoco"):
        mujoco.mj_step(model, data)
    assert data.warning[mujoco.mjtWarning.mjWARN_BADQVEL].number == 1
    assert any("QVEL" in r.getMessage() for r in caplog.records)
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_one_seed_draws_the_same_run_on_both_engines():
    """``montecarlo --engine``: a seed's draw gives both engines the same config, and the
    MuJoCo loop built from it carries the draw (friction, bias, delay, torque scales, push)
    as the draw states it."""
    from diablo_drake.analysis import montecarlo as mc
    from diablo_drake.config import to_dict
    from diablo_drake.hardware.delay import delay_taps
    from diablo_drake.hardware.motor import TorqueEnvelope
    from diablo_drake.mujoco.loop import MujocoLoop
    from diablo_drake.scenarios.config import load_scenario

    scenario = load_scenario("balance", warn=False)
    d = mc.draw(7, 1.0)
    drake = mc.simulate_result(scenario, d, 0.02, "drake")
    mj = mc.simulate_result(scenario, d, 0.02, "mujoco")
    assert to_dict(drake.config) == to_dict(mj.config)
    assert set(drake.metrics) <= set(mj.metrics)
    loop = MujocoLoop(mc.run_config(scenario, d, 1.0))
    model = loop.model
    wheel = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "left_wheel_sphere")
    assert model.geom_friction[wheel, 0] == d.wheel_friction
    assert loop.bias == list(d.imu_bias)
    assert loop.sensors.delay == delay_taps(d.sensor_delay_s, 0.001)
    nominal_envelope = TorqueEnvelope.from_motor(loop.config.robot.motor)
    assert [env.ceiling_nm for env in loop.motors.envelopes] == pytest.approx(
        [s * nominal_envelope.ceiling_nm for s in d.motor_torque_scale])
    (t, duration, force), = loop.pushes
    assert (t, duration, tuple(force)) == (d.push_t_s, mc.PUSH_DURATION_S, d.push_force_n)
    head = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "head")
    nominal = MujocoLoop(load_config("balance", warn=False)).model
    assert model.body_mass[head] == pytest.approx(d.head_mass_scale * nominal.body_mass[head])


@pytest.mark.parametrize("scenario, overrides, end", [
    ("jump", None, 2.6),  # crouch, thrust, flight, landing, back to balance
    ("balance", {"faults": [{"t": 0.5, "duration_s": 0.001, "kind": "imu_nan"}]}, 0.8),
    ("balance", {"faults": [{"t": 0.3, "duration_s": 0.5, "kind": "encoder_stuck",
                             "target": "left_knee"}]}, 0.4),  # the drivers' rate watchdog
    ("sit-down", None, 3.0),  # balance, sit-down, crawl (the mode torque)
    pytest.param("recovery", None, 6.5, marks=pytest.mark.slow),  # safe, recovery, stand-up
])
def test_the_mujoco_stack_is_the_controller_diagram_tick_for_tick(scenario, overrides, end):
    """The MuJoCo loop's controller (``ControllerStack``) against Drake's controller diagram
    (``build_controller``) fed the same readings, commands and measured torques, tick by
    tick: the torque commands, the modes and the supervisor's status agree bit for bit
    (the same law objects, called in the diagram's order). Covers the mode manager, the
    command shaper, the mode torque and the supervisor's latch."""
    from pydrake.systems.analysis import Simulator

    from diablo_drake.control.modes import MODE
    from diablo_drake.controller import build_controller
    from diablo_drake.mujoco.loop import MujocoLoop
    from diablo_drake.scenarios.config import to_diagram_config

    config = load_config(scenario, overrides, warn=False) if overrides else \
        load_config(scenario, warn=False)
    config = to_diagram_config(config, end)
    loop = MujocoLoop(config)
    stack, ticks = loop.stack, []
    outputs, update = stack.outputs, stack.update

    def recording_outputs(t, joints, raw):
        torque = outputs(t, joints, raw)
        ticks.append({"torque": torque, "mode": list(stack.mode_state),
                      "status": list(stack.status)})
        return torque

    def recording_update(k, t, imu, joints, raw, measured):
        ticks[-1].update(imu=list(imu), joints=list(joints), raw=list(raw),
                         measured=list(measured))
        update(k, t, imu, joints, raw, measured)

    stack.outputs, stack.update = recording_outputs, recording_update
    loop.run(end)
    ticks = [tick for tick in ticks if "imu" in tick]
    modes = {int(tick["mode"][0]) for tick in ticks}
    safe = [tick["status"][0] for tick in ticks]

    diagram, _ = build_controller(config)
    context = diagram.CreateDefaultContext()
    ports = {name: diagram.GetInputPort(name) for name in ("imu", "joints", "command",
                                                            "torque")}
    def fix(tick):
        for name, key in (("imu", "imu"), ("joints", "joints"), ("command", "raw"),
                          ("torque", "measured")):
            ports[name].FixValue(context, np.array(tick[key]))

    fix(ticks[0])
    simulator = Simulator(diagram, context)
    simulator.Initialize()
    for k, tick in enumerate(ticks):
        fix(tick)
        for port in ("torque", "mode", "status"):  # NaN equals NaN here
            np.testing.assert_array_equal(
                diagram.GetOutputPort("torque_command" if port == "torque" else port).Eval(
                    context), tick[port], err_msg=f"{port} at tick {k}")
        simulator.AdvanceTo((k + 1) * config.dt_s)
    expected = {"jump": {MODE["balance"], MODE["jump"]},
                "sit-down": {MODE["sit_down"], MODE["crawl"]},
                "recovery": {MODE["safe"], MODE["recovery"], MODE["stand_up"]}}
    assert expected.get(scenario, set()) <= modes  # the modes ran
    if scenario == "balance":
        assert max(safe) == 1.0  # the supervisor latched


def test_sensor_path_is_the_station_faults_and_delay():
    """``SensorPath`` against the station's ``SensorFaults`` then ``SensorDelay`` systems
    fed the same frames: stuck, dropout and NaN faults and a delay of 2.5 periods, bit for
    bit (NaN for NaN), from the initialization events on."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder

    from diablo_drake.hardware.delay import SensorDelay
    from diablo_drake.hardware.faults import Fault, SensorFaults
    from diablo_drake.mujoco.stack import SensorPath
    from diablo_drake.signals import IMU, JOINTS

    dt = 0.001
    faults = [Fault(kind="imu_stuck", t=0.005, duration_s=0.004, target="gyro"),
              Fault(kind="encoder_stuck", t=0.007, duration_s=0.005, target="left_knee"),
              Fault(kind="imu_dropout", t=0.013, duration_s=0.002),
              Fault(kind="imu_nan", t=0.016, duration_s=0.001, target="accel")]
    config = load_config({"faults": [dict(kind=f.kind, t=f.t, duration_s=f.duration_s,
                                          target=f.target) for f in faults],
                          "sensors": {"delay_s": 0.0025}}, warn=False)
    builder = DiagramBuilder()
    stages = [builder.AddSystem(SensorFaults(faults, dt)),
              builder.AddSystem(SensorDelay(0.0025, dt))]
    for port in ("imu", "joints"):
        builder.Connect(stages[0].GetOutputPort(port), stages[1].GetInputPort(port))
        builder.ExportInput(stages[0].GetInputPort(port), port)
        builder.ExportOutput(stages[1].GetOutputPort(port), port)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    rng = np.random.default_rng(3)
    frames = [(rng.normal(size=IMU.size), rng.normal(size=JOINTS.size)) for _ in range(25)]
    path = SensorPath(config)

    def fix(imu, joints):
        diagram.GetInputPort("imu").FixValue(context, imu)
        diagram.GetInputPort("joints").FixValue(context, joints)

    fix(*frames[0])
    simulator = Simulator(diagram, context)
    simulator.Initialize()
    start = path.start(*(f.tolist() for f in frames[0]))
    np.testing.assert_array_equal(start[0], frames[0][0])  # no fault at t = 0
    for k, (imu, joints) in enumerate(frames):
        fix(imu, joints)
        ours = path.read(k * dt, imu.tolist(), joints.tolist())
        for port, mine in zip(("imu", "joints"), ours, strict=True):
            np.testing.assert_array_equal(diagram.GetOutputPort(port).Eval(context), mine,
                                          err_msg=f"{port} at tick {k}")
        simulator.AdvanceTo((k + 1) * dt)
