"""The public Python API (issue: the library), used as a newcomer would: only the names
``diablo_drake`` exports, checked against the plant's true state."""

import re
from pathlib import Path

import numpy as np
import pytest

import diablo_drake as dd

ROOT = Path(__file__).resolve().parents[1]


def _base_pose(built, context):
    plant = built.plant
    X = plant.EvalBodyPoseInWorld(plant.GetMyContextFromRoot(context), built.robot.head)
    return X.translation(), X.rotation().ToRollPitchYaw().vector()


def test_exports_are_documented():
    for name in dd.__all__:
        obj = getattr(dd, name)
        assert obj.__doc__ and obj.__doc__.strip(), name


def test_plain_simulator_balances_with_no_helper_call():
    from pydrake.systems.analysis import Simulator

    cfg = dd.load_config("balance")
    built = dd.build_diablo_diagram(cfg)
    simulator = Simulator(built.diagram)
    simulator.AdvanceTo(2.0)
    context = simulator.get_context()
    p, rpy = _base_pose(built, context)
    # Standing: the hips stay near R + L cos(theta) = 0.29 m, the head level (not seated at
    # 0.13 m, not fallen), and the supervisor never tripped.
    assert p[2] > 0.25 and abs(rpy[1]) < 0.1
    status = built.loggers["supervisor"].FindLog(context).data()
    assert status[0].max() == 0.0


def test_seed_drives_the_noise_without_set_random_context():
    from pydrake.systems.analysis import Simulator

    def estimate(seed):
        built = dd.build_diablo_diagram(dd.load_config("balance", {"seed": seed}))
        sim = Simulator(built.diagram)
        sim.AdvanceTo(0.05)
        return built.diagram.GetOutputPort("estimate").Eval(sim.get_context())

    a, b, c = estimate(1), estimate(1), estimate(2)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 1e-6


def test_exported_command_drives_the_robot():
    """A constant 0.5 m/s command wired into the exported port: more than 1 m in 3 s."""
    from pydrake.systems.analysis import Simulator

    built = dd.build_diablo_diagram(dd.load_config("balance"), export_command=True)
    assert "commands" not in built.systems
    simulator = Simulator(built.diagram)
    context = simulator.get_mutable_context()
    built.diagram.GetInputPort("command").FixValue(context, dd.command_vector(speed_mps=0.5))
    simulator.AdvanceTo(3.0)
    p, rpy = _base_pose(built, context)
    assert p[0] > 1.0, p
    assert abs(rpy[1]) < 0.2


def test_command_vector_names_its_fields():
    from diablo_drake.signals import COMMAND

    v = dd.command_vector(speed_mps=0.3, leg_length_m=0.15, mode="jump")
    assert v[COMMAND["speed"]] == 0.3 and v[COMMAND["leg_length"]] == 0.15
    assert v[COMMAND["mode_request"]] >= 0
    with pytest.raises(ValueError, match="speed"):
        dd.command_vector(sped_mps=1.0)


def test_yaw_gains_from_overrides_change_the_yaw_response():
    """The yaw gains are reachable through load_config's overrides: a tenth of the designed
    gain tracks a 1 rad/s yaw-rate command worse than the design."""
    rates = {}
    for scale in (1.0, 0.1):
        cfg = dd.load_config("yaw-turn", {"controllers": {"yaw": {"gain_scale": scale}},
                                          "sensors": {"noise": False}})
        rates[scale] = dd.DiabloSimulation(cfg).run(2.5).metrics["yaw_rate_rmse_radps"]
    assert rates[0.1] > 1.5 * rates[1.0], rates


def test_reset_seed_and_initial():
    sim = dd.DiabloSimulation(dd.load_config("balance"))
    first = sim.run(0.3)
    sim.reset()
    again = sim.run(0.3)
    np.testing.assert_array_equal(first.logs["estimate"].data, again.logs["estimate"].data)
    sim.reset(seed=7)
    other = sim.run(0.3)
    assert not np.array_equal(first.logs["estimate"].data, other.logs["estimate"].data)
    sim.reset(initial={"pose": "trim"})
    trim = sim.run(1.0)
    # at rest at the trim: no lurch (the pendulum starts at the trim and stays near it)
    pend = trim.truth["pendulum"]
    assert abs(pend[-1] - pend[0]) < 0.02
    assert "fell" in trim.metrics and not trim.fell
    cols = trim.columns()
    assert "t" in cols and len(cols["t"]) == len(pend)


def test_python_errors_name_the_python_argument(capsys):
    """A bad duration from Python names the parameter of the call; from the command line,
    the flag."""
    from diablo_drake.cli import main
    from diablo_drake.scenarios.config import to_diagram_config
    from diablo_drake.scenarios.run import run_scenario

    sim = dd.DiabloSimulation("balance")
    for bad in (-1.0, float("nan"), "abc"):
        with pytest.raises(dd.ConfigError, match=r"^DiabloSimulation\.run: duration_s=") as err:
            sim.run(bad)
        assert "--" not in str(err.value)
    config = dd.load_config("balance")
    with pytest.raises(dd.ConfigError, match=r"^to_diagram_config: duration=0: allowed"):
        to_diagram_config(config, 0)
    with pytest.raises(dd.ConfigError, match=r"^run_scenario: duration=-2\.0: allowed"):
        run_scenario(config, duration=-2.0)
    with pytest.raises(ValueError, match=r"^reset: seed=-1: allowed"):
        sim.reset(seed=-1)
    assert main(["simulate", "balance", "--duration", "-1", "--quiet"]) == 2
    assert "--duration=-1.0: allowed range" in capsys.readouterr().err


def test_linearize_is_stable_apart_from_named_neutral_modes():
    analysis = dd.DiabloSimulation(dd.load_config("balance")).linearize(settle_s=2.0)
    assert analysis.spectral_radius < 1.0
    assert analysis.neutral_modes and all(m.reason for m in analysis.neutral_modes)
    assert all(name for name in analysis.state_names)


def test_render_draws_this_diagram(tmp_path):
    """A registered extra controller shows in the rendered controller graph."""
    from diablo_drake.control.roll import RollLaw

    specs = dd.default_controllers()
    specs["watch"] = dd.ControllerSpec(lambda cfg: RollLaw(dt_s=cfg.dt_s), None)
    sim = dd.DiabloSimulation(dd.load_config("balance"), controllers=specs)
    written = sim.render(tmp_path, formats=())
    text = (tmp_path / "controller.dot").read_text()
    assert "watch_controller" in text
    assert {p.name for p in written} >= {"diablo.dot", "station.dot", "controller.dot"}


def test_station_and_controller_ports():
    from pydrake.systems.framework import DiagramBuilder

    cfg = dd.load_config("balance")
    builder = DiagramBuilder()
    station = dd.MakeDiabloStation(cfg, builder)
    controller = builder.AddSystem(dd.MakeDiabloController(cfg))
    names = {station.get_output_port(i).get_name() for i in range(station.num_output_ports())}
    assert names >= {"imu", "joints", "plant_state", "torque", "query_object",
                     "contact_results"}
    ins = {station.get_input_port(i).get_name() for i in range(station.num_input_ports())}
    assert ins == {"torque_command", "applied_spatial_force"}
    c_in = {controller.get_input_port(i).get_name()
            for i in range(controller.num_input_ports())}
    assert c_in >= {"imu", "joints", "command"}
    c_out = {controller.get_output_port(i).get_name()
             for i in range(controller.num_output_ports())}
    assert c_out >= {"torque_command", "estimate", "mode", "status"}


def test_config_repr_and_linearization_variant():
    cfg = dd.load_config("balance", {"controllers": {"yaw": {"gain_scale": 2.0}}})
    assert "gain_scale" in repr(cfg)
    lin = cfg.for_linearization()
    assert lin.linearization and lin.supervisor is None and not lin.sensors.noise
    assert not cfg.linearization  # the original is untouched


def test_readme_quick_start_runs(tmp_path, monkeypatch):
    text = (ROOT / "README.md").read_text()
    match = re.search(r"## Python quick start.*?```python\n(.*?)```", text, re.S)
    assert match, "README has a Python quick start block"
    code = match.group(1)
    assert len(code.strip().splitlines()) <= 20
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README quick start", "exec"), {})


def test_readme_wire_it_yourself_runs(tmp_path, monkeypatch):
    """Station, controller, a command source, a logger and a Simulator in at most 25
    lines; the robot drives off at the commanded speed, upright."""
    text = (ROOT / "README.md").read_text()
    match = re.search(r"## Wire it yourself.*?```python\n(.*?)```", text, re.S)
    assert match, "README has a plain-Drake block"
    code = match.group(1)
    assert len(code.strip().splitlines()) <= 25
    monkeypatch.chdir(tmp_path)
    ns = {}
    exec(compile(code, "README wire it yourself", "exec"), ns)
    state = ns["state"]
    assert abs(state.forward_speed - 0.5) < 0.1 and abs(state.pitch) < 0.1
    assert state.position[0] > 0.8
    assert ns["logger"].FindLog(ns["simulator"].get_context()).data().shape[1] >= 300


def test_config_doc_schema_is_current():
    from diablo_drake.config import schema_markdown

    text = (ROOT / "docs" / "config.md").read_text()
    assert schema_markdown() in text, \
        "docs/config.md schema: run scripts/update_config_doc.py"


def test_reproduction_summary_is_the_committed_report():
    import json

    from diablo_drake.scenarios.reproduce import summary_table

    folder = ROOT / "docs" / "reproduction"
    report = json.loads((folder / "report.json").read_text())
    assert summary_table(report) in (folder / "report.md").read_text(), \
        "docs/reproduction/report.md: run diablo-drake reproduce --out docs/reproduction"


def test_a_software_error_is_not_a_fall(monkeypatch, capsys):
    """A KeyError planted in a control law: simulate exits 1 with the traceback, and --json
    says "error" with fell null (the first wave reported it as a fall, exit 0)."""
    import json

    from diablo_drake import cli
    from diablo_drake.control.roll import RollLaw

    def broken(self, estimate, command, memory):
        raise KeyError("planted")

    monkeypatch.setattr(RollLaw, "step", broken)
    rc = cli.main(["simulate", "balance", "--duration", "0.05", "--json"])
    out, err = capsys.readouterr()
    assert rc == 1
    report = json.loads(out)
    assert report["fell"] is None and "KeyError" in report["error"]
    assert "Traceback" in err and "planted" in err
    with pytest.raises(KeyError):
        dd.DiabloSimulation("balance")  # the library raises it: a bug shows as a bug


def test_simulation_with_exported_command_starts_standing():
    sim = dd.DiabloSimulation("balance", export_command=True)
    assert not sim.run(0.5).fell
    sim.command_port().FixValue(sim.context, dd.command_vector(speed_mps=0.3))
    r = sim.run(1.5)
    assert r.truth["speed"][-1] > 0.15


def test_base_state_is_the_plants_own_pose_and_speed():
    """base_state after a turning drive, against the plant's state vector read directly:
    the floating base's quaternion as roll-pitch-yaw by scipy, its position, the yaw rate
    from the world angular velocity by the Euler-angle kinematics, and the forward speed of
    the wheels' midpoint from their translational Jacobians."""
    from pydrake.multibody.tree import JacobianWrtVariable
    from scipy.spatial.transform import Rotation

    cfg = dd.load_config("balance", {"commands": [{"t": 0.0, "speed_mps": 0.4,
                                                   "yaw_rate_radps": 0.6}]})
    sim = dd.DiabloSimulation(cfg)
    sim.run(1.5)
    state = dd.base_state(sim)
    plant, joint = sim.plant, sim.built.robot.base_joint
    c = plant.GetMyContextFromRoot(sim.context)
    q, v = plant.GetPositions(c), plant.GetVelocities(c)
    i, k = joint.position_start(), joint.velocity_start()
    w, x, y, z = q[i:i + 4]
    yaw, pitch, roll = Rotation.from_quat([x, y, z, w]).as_euler("ZYX")
    np.testing.assert_allclose([state.roll, state.pitch, state.yaw], [roll, pitch, yaw],
                               atol=1e-12)
    np.testing.assert_allclose(state.position, q[i + 4:i + 7], atol=1e-12)
    w_B = Rotation.from_quat([x, y, z, w]).inv().apply(v[k:k + 3])  # body rates
    yaw_rate = (np.sin(roll) * w_B[1] + np.cos(roll) * w_B[2]) / np.cos(pitch)
    assert state.yaw_rate == pytest.approx(yaw_rate, abs=1e-12)
    assert 0.3 < yaw_rate < 0.9
    world = plant.world_frame()
    v_mid = np.mean([plant.CalcJacobianTranslationalVelocity(
        c, JacobianWrtVariable.kV, plant.GetBodyByName(f"{s}_wheel").body_frame(),
        np.zeros(3), world, world) @ v for s in ("left", "right")], axis=0)
    speed = v_mid[0] * np.cos(yaw) + v_mid[1] * np.sin(yaw)
    assert state.forward_speed == pytest.approx(speed, abs=1e-12)
    assert 0.25 < speed < 0.55
    # the same through the station and a root context, as a plain-Drake user has them
    station_state = dd.base_state(sim.built.station, sim.context)
    assert station_state.forward_speed == state.forward_speed


def test_station_draws_itself_in_a_meshcat():
    from pydrake.geometry import Meshcat, MeshcatParams
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    try:
        meshcat = Meshcat(MeshcatParams(host="localhost", port=0))
    except (RuntimeError, SystemExit) as err:
        pytest.skip(f"Meshcat could not start: {err}")
    cfg = dd.load_config("balance")
    builder = DiagramBuilder()
    station = dd.MakeDiabloStation(cfg, builder, meshcat=meshcat)
    zero = builder.AddSystem(ConstantVectorSource(np.zeros(6)))
    builder.Connect(zero.get_output_port(), station.GetInputPort("torque_command"))
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(0.05)
    assert meshcat.HasPath("/drake/visualizer/diablo")
    assert station.GetSubsystemByName("camera_follower")
    # without meshcat: the same station as before, no visualiser inside
    plain = dd.MakeDiabloStation(cfg, DiagramBuilder())
    assert not plain.HasSubsystemNamed("camera_follower")
