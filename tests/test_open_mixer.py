"""The open mixer: a sixth controller that drives the motors is this file plus one
registration line, with no edit to the mixer, the controller builder or the config module.

The controller here is a wheel-speed damper: a torque on each wheel motor against the
estimated forward speed, ``tau = -kd * speed / 2`` per wheel, declared straight into the
two wheel motors. Its gain lives at ``controllers.wheel_damper`` and is checked like the
built-in gains; it runs in the stack, shows in the rendered controller and in the
linearisation's state names, and the torque command is what the registered declarations
say: checked against the virtual-model map written out here from the leg Jacobian
(``model/kinematics.py``), not against the mixer's code.
"""

import dataclasses as dc
from typing import ClassVar

import numpy as np
import pytest

import diablo_drake as dd
from diablo_drake.fields import spec

# --------------------------------------------------------------------------------------------
# The sixth controller: its gains, its law, its spec
# --------------------------------------------------------------------------------------------
KD = 0.8  # N m s/m


@dc.dataclass
class WheelDamperGains:
    """The wheel-speed damper's gain."""

    kd: float = spec(0.2, lo=0.0, hi=5.0, unit="N m s/m")


@dc.dataclass(frozen=True)
class WheelDamperLaw(dd.ControlLaw):
    """[tau_left, tau_right] = -kd * speed / 2 on each wheel motor (memoryless)."""

    kd: float
    dt_s: float
    output_name: ClassVar[str] = "wheel_damping"
    output_fields: ClassVar[tuple] = ("tau_left", "tau_right")

    def step(self, estimate, command, memory):
        tau = -0.5 * self.kd * estimate[dd.ESTIMATE["speed"]]
        return [tau, tau], memory


SPEC = dd.ControllerSpec(
    lambda config: WheelDamperLaw(config.controllers.wheel_damper.kd, config.dt_s),
    drives={"tau_left": {"left_wheel": 1.0}, "tau_right": {"right_wheel": 1.0}},
    config=WheelDamperGains)


@pytest.fixture
def damper():
    dd.register_controller("wheel_damper", SPEC)  # the one registration line
    yield
    from diablo_drake.controller import unregister_controller

    unregister_controller("wheel_damper")


def _config(**overrides):
    return dd.load_config("balance", {"controllers": {"wheel_damper": {"kd": KD}},
                                      "sensors": {"noise": False}, **overrides})


# --------------------------------------------------------------------------------------------
# Config: controllers.wheel_damper, validated like the others
# --------------------------------------------------------------------------------------------
def test_its_gains_live_in_the_config_tree(damper):
    cfg = _config()
    assert cfg.controllers.wheel_damper.kd == KD
    assert dd.load_config("balance").controllers.wheel_damper.kd == 0.2  # the default
    # validated like a declared field: range, type, unknown keys, each one line
    with pytest.raises(dd.ConfigError, match=r"controllers\.wheel_damper\.kd=9\.0: allowed "
                                             r"range \[0, 5\]"):
        dd.load_config("balance", {"controllers": {"wheel_damper": {"kd": 9}}})
    with pytest.raises(dd.ConfigError, match=r"controllers\.wheel_damper\.kd='x': expected "
                                             "a number"):
        dd.load_config("balance", {"controllers": {"wheel_damper": {"kd": "x"}}})
    with pytest.raises(dd.ConfigError, match=r"unknown key 'controllers\.wheel_damper\.k'.*"
                                             "did you mean 'kd'"):
        dd.load_config("balance", {"controllers": {"wheel_damper": {"k": 1.0}}})
    # it survives a copy with overrides (to_dict, load) and the --set syntax
    assert cfg.replace({"duration_s": 1.0}).controllers.wheel_damper.kd == KD
    from diablo_drake.config import parse_set

    set_kd = parse_set(["controllers.wheel_damper.kd=1.5"])
    assert dd.load_config("balance", set_kd).controllers.wheel_damper.kd == 1.5


def test_unregistered_it_is_an_unknown_key():
    with pytest.raises(dd.ConfigError, match=r"unknown key 'controllers\.wheel_damper'"):
        dd.load_config("balance", {"controllers": {"wheel_damper": {"kd": 1.0}}})
    assert "wheel_damper" not in dd.default_controllers()


def test_a_built_in_name_is_not_registered_over():
    with pytest.raises(ValueError, match="built-in"):
        dd.register_controller("balance", SPEC)


# --------------------------------------------------------------------------------------------
# The stack: it drives the motors as declared
# --------------------------------------------------------------------------------------------
def _held(system, context):
    return system.GetMyContextFromRoot(context).get_discrete_state(
        system.output_state).CopyToVector()


def test_the_torque_command_is_the_declared_sum(damper):
    """After 0.5 s of a 0.3 m/s drive: the controller's torque command equals the five
    built-in outputs mapped by hand (virtual model control with the leg Jacobian) plus the
    damper's output on the two wheel motors, and the damper's output is its law's."""
    from diablo_drake.model.kinematics import leg_jacobian
    from diablo_drake.params import Geometry

    cfg = _config(commands=[{"t": 0.0, "speed_mps": 0.3}])
    sim = dd.DiabloSimulation(cfg)
    assert "wheel_damper" in sim.built.systems
    result = sim.run(0.5)
    assert not result.fell
    ctx = sim.context
    s = sim.built.systems
    held = {name: _held(s[name], ctx) for name in ("balance", "height", "roll", "yaw",
                                                   "split", "wheel_damper")}
    estimate = s["estimator"].GetOutputPort("estimate").Eval(
        s["estimator"].GetMyContextFromRoot(ctx))
    # the damper's held output is its law's, of the estimate a tick before (within what
    # the speed changes in 1 ms)
    assert held["wheel_damper"][0] == held["wheel_damper"][1]
    speed = estimate[dd.ESTIMATE["speed"]]
    assert speed > 0.2
    assert held["wheel_damper"][0] == pytest.approx(-0.5 * KD * speed, abs=2e-3)
    tau_H, tau_w = held["balance"]
    L = Geometry().thigh_length_m
    expected = {}
    for k, (side, sign) in enumerate((("left", -1.0), ("right", 1.0))):
        T = -0.5 * tau_H + sign * 0.5 * held["split"][0]
        F = held["height"][k] + held["roll"][k]
        hip, knee = leg_jacobian(estimate[dd.ESTIMATE[f"knee_{side}"]], L).T @ [F, T]
        expected[f"{side}_hip"], expected[f"{side}_knee"] = hip, knee
        expected[f"{side}_wheel"] = 0.5 * tau_w + sign * held["yaw"][0] \
            + held["wheel_damper"][k]
    torque = sim.built.controller.GetOutputPort("torque_command").Eval(
        sim.built.controller.GetMyContextFromRoot(ctx))
    np.testing.assert_allclose(torque, [expected[n] for n in dd.ACTUATORS.names],
                               rtol=1e-12, atol=1e-12)


def test_the_balance_takes_up_its_drag(damper):
    """Driving steadily at 0.5 m/s, the damper takes kd * v / 2 from each wheel; the balance
    law's integrators then hold the speed with a lumped wheel torque larger by the
    damper's whole torque (within 10 %: the speed still settles at 2 s), and both runs
    balance."""
    drive = {"commands": [{"t": 0.0, "speed_mps": 0.5}], "duration_s": 2.0}
    damped = dd.DiabloSimulation(_config(**drive))
    specs = dd.default_controllers()
    del specs["wheel_damper"]
    plain = dd.DiabloSimulation(_config(**drive), controllers=specs)
    assert not damped.run().fell and not plain.run().fell
    drag = _held(damped.built.systems["wheel_damper"], damped.context).sum()
    assert drag == pytest.approx(-KD * 0.5, rel=0.1)
    tau_w = [_held(sim.built.systems["balance"], sim.context)[1] for sim in (damped, plain)]
    assert tau_w[0] - tau_w[1] == pytest.approx(-drag, rel=0.1)


def test_it_shows_in_render_and_in_the_state_names(damper, tmp_path):
    from diablo_drake.analysis.linearization import state_layout

    sim = dd.DiabloSimulation(_config())
    sim.render(tmp_path, formats=())
    text = (tmp_path / "controller.dot").read_text()
    assert "wheel_damper_controller" in text
    mixer = sim.built.systems["mixer"]
    ports = [mixer.get_input_port(k).get_name() for k in range(mixer.num_input_ports())]
    assert ports == ["balance_torque", "leg_force", "leg_force_delta", "wheel_torque_delta",
                     "rod_torque_delta", "wheel_damper", "estimate"]
    built = dd.build_diablo_diagram(_config().for_linearization())
    names, slices = state_layout(built)
    assert names[slices["wheel_damper.out"]] == ["wheel_damper.out.tau_left",
                                                 "wheel_damper.out.tau_right"]


def test_the_mujoco_loop_sums_the_same_declarations(damper):
    pytest.importorskip("mujoco")
    from diablo_drake.mujoco.loop import MujocoLoop

    loop = MujocoLoop(_config())
    stack = loop.stack  # the controller the loop runs
    assert "wheel_damper" in loop.laws and len(stack._terms) == 6
    # the same torque from the same held outputs as the Drake mixer's, and the same as
    # the mixer's definition (the loops of sum_efforts and to_motors), bit for bit
    from diablo_drake.control.mixer import Mixer, sum_efforts, to_motors

    sim = dd.DiabloSimulation(_config())
    mixer = sim.built.systems["mixer"]
    context = mixer.CreateDefaultContext()
    rng = np.random.default_rng(0)
    outputs = []
    for law, k in zip(stack._driving, range(len(stack._terms)), strict=True):
        out = rng.normal(size=law.law.output_size).tolist()
        law.output = out
        outputs.append(out)
        mixer.get_input_port(k).FixValue(context, out)
    estimate = rng.normal(size=dd.ESTIMATE.size).tolist()
    mixer.GetInputPort("estimate").FixValue(context, estimate)
    assert isinstance(mixer, Mixer)
    L = stack.geometry.thigh_length_m
    before_the_envelope = stack._mix(outputs, estimate, L)
    np.testing.assert_array_equal(mixer.get_output_port().Eval(context), before_the_envelope)
    assert before_the_envelope == to_motors(sum_efforts(outputs, stack._terms), estimate, L)


# --------------------------------------------------------------------------------------------
# Declarations: virtual efforts and their checks
# --------------------------------------------------------------------------------------------
def test_a_declaration_into_virtual_efforts_maps_with_the_leg_jacobian():
    """A route into the left rod torque and the right leg force: the motors get J^T [F, T]
    per side (kinematics.leg_jacobian), nothing elsewhere."""
    from diablo_drake.control.mixer import Mixer, Route
    from diablo_drake.model.kinematics import leg_jacobian

    route = Route.declared("trim", {"a": {"rod_torque_left": 2.0},
                                    "b": {"leg_force_right": -1.0}}, ("a", "b"))
    mixer = Mixer(None, (route,))
    context = mixer.CreateDefaultContext()
    estimate = np.zeros(dd.ESTIMATE.size)
    estimate[dd.ESTIMATE["knee_left"]], estimate[dd.ESTIMATE["knee_right"]] = -1.0, -1.4
    mixer.GetInputPort("trim").FixValue(context, [0.7, 30.0])
    mixer.GetInputPort("estimate").FixValue(context, estimate)
    tau = mixer.get_output_port().Eval(context)
    left = leg_jacobian(-1.0).T @ [0.0, 1.4]
    right = leg_jacobian(-1.4).T @ [-30.0, 0.0]
    A = dd.ACTUATORS
    np.testing.assert_allclose([tau[A["left_hip"]], tau[A["left_knee"]]], left, atol=1e-15)
    np.testing.assert_allclose([tau[A["right_hip"]], tau[A["right_knee"]]], right,
                               atol=1e-15)
    assert tau[A["left_wheel"]] == tau[A["right_wheel"]] == 0.0
    ad = mixer.ToAutoDiffXd()  # and it converts for the linearisation
    assert ad.num_input_ports() == 2


def test_declarations_are_checked():
    from diablo_drake.control.mixer import Route

    with pytest.raises(ValueError, match="drives target 'left_elbow': allowed"):
        Route.declared("x", {"a": {"left_elbow": 1.0}}, ("a",))
    with pytest.raises(ValueError, match=r"names \['b'\], not output fields"):
        Route.declared("x", {"b": {"left_hip": 1.0}}, ("a",))
    with pytest.raises(ValueError, match="2 entries for an output of 1"):
        Route.declared("x", ({}, {}), ("a",))
    with pytest.raises(ValueError, match="mixer_input='torque': allowed"):
        dd.ControllerSpec(lambda c: None, "torque")
    with pytest.raises(ValueError, match="not both"):
        dd.ControllerSpec(lambda c: None, "leg_force", drives=({}, {}))
    specs = dd.default_controllers()
    specs["twin"] = dd.ControllerSpec(specs["roll"].make_law, "leg_force_delta")
    with pytest.raises(ValueError, match="controller 'roll' already feeds"):
        dd.MakeDiabloController(dd.load_config("balance"), specs)
    # a config record must be registered before the config is loaded
    specs = dict(dd.default_controllers(), wheel_damper=SPEC)
    with pytest.raises(ValueError, match=r"register it first \(register_controller"):
        dd.MakeDiabloController(dd.load_config("balance"), specs)


def test_the_written_out_sum_is_the_loops_bit_for_bit():
    """The mixer's straight-line form (control/mixer.py: compiled) against its definition,
    the loops of sum_efforts and to_motors, on random declarations (targets in any order,
    several routes on one target, the motors directly) and random values; and in
    AutoDiffXd, the derivative of each torque is the declared map's column."""
    from pydrake.autodiffutils import AutoDiffXd

    from diablo_drake.control.mixer import TARGETS, Route, compiled, sum_efforts, to_motors

    rng = np.random.default_rng(3)
    for _ in range(20):
        routes = []
        for r in range(rng.integers(1, 6)):
            size = int(rng.integers(1, 4))
            drives = [{str(t): float(rng.choice([1.0, -1.0, 0.5, rng.normal()]))
                       for t in rng.choice(TARGETS, size=rng.integers(1, 4), replace=False)}
                      for _ in range(size)]
            routes.append(Route.declared(f"r{r}", drives, [f"f{i}" for i in range(size)]))
        terms = tuple(route.terms for route in routes)
        outputs = [rng.normal(size=route.size).tolist() for route in routes]
        estimate = rng.normal(size=dd.ESTIMATE.size).tolist()
        assert compiled(terms)(outputs, estimate, 0.14) == to_motors(
            sum_efforts(outputs, terms), estimate, 0.14)
    # AutoDiffXd: d torque / d output entry
    route = routes[0]
    ad = [[AutoDiffXd(v, np.eye(route.size)[i]) for i, v in enumerate(outputs[0])]]
    knees = [AutoDiffXd(v, np.zeros(route.size)) for v in estimate]
    torque = compiled((route.terms,))(ad, knees, 0.14)
    from diablo_drake.control.mixer import motor_map

    gradient = [t.derivatives() if isinstance(t, AutoDiffXd) else np.zeros(route.size)
                for t in torque]  # a motor nothing drives is a plain 0.0
    np.testing.assert_allclose(gradient, motor_map(route, estimate, 0.14), atol=1e-14)
