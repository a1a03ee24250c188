"""The closed loop as an input-output model (``linearize(inputs=..., outputs=...)``).

Oracles independent of the code under test and of python-control's arithmetic: central
finite differences of the double diagram's own update (B) and of the metrics'
``TruthEvaluator`` (C); the DC gain of the deflated model by numpy against the integral
action's steady state (estimated speed = command) and the odometry's radius; the nonlinear
diagram's response to a small speed step; the 2D design's margins.
"""

from __future__ import annotations

import numpy as np
import pytest

import diablo_drake as dd
from diablo_drake.analysis import closed_loop as cl
from diablo_drake.analysis.io_model import SignalError, truth_signals

INPUTS = ["command.speed", "command.yaw_rate", "torque_command.left_wheel", "balance.out.tau_w"]
OUTPUTS = ["speed", "yaw_rate", "pitch", "pendulum", "leg_length", "roll", "estimate.speed",
           "torque.left_wheel", "balance.out.tau_w"]
STEP_MPS = 0.05


def _config():
    # the speed shaper is jerk-limited: nonlinear even for small steps
    return dd.load_config("balance", overrides={
        "controllers": {"speed_shaping": {"enabled": False}}, "sensors": {"noise": False},
        "initial": {"pendulum_rad": 0.0}})


@pytest.fixture(scope="module")
def analysis():
    return dd.DiabloSimulation(_config()).linearize(inputs=INPUTS, outputs=OUTPUTS)


def test_shapes_names_and_conversions(analysis):
    a = analysis
    n = len(a.state_names)
    assert a.A.shape == (n, n) and a.B.shape == (n, 4) and a.C.shape == (9, n)
    assert a.D.shape == (9, 4) and a.period == pytest.approx(1e-3)
    assert a.input_names == INPUTS and a.output_names == OUTPUTS
    assert np.array_equal(a.A, a.Phi)
    full = a.to_drake(deflate=False)
    np.testing.assert_array_equal(full.A(), a.A)
    np.testing.assert_array_equal(full.B(), a.B)
    assert full.time_period() == pytest.approx(a.period)
    control = pytest.importorskip("control")
    sys = a.to_control()
    assert list(sys.input_labels) == [name.replace(".", "_") for name in INPUTS]
    assert list(sys.output_labels) == [name.replace(".", "_") for name in OUTPUTS]
    assert sys.nstates == len(a.linear_model().state_names) < n
    assert isinstance(sys, control.StateSpace) and sys.dt == pytest.approx(a.period)


def test_discrete_and_unknown_names_are_refused_in_one_line():
    sim = dd.DiabloSimulation(_config())
    for inputs, outputs, word in ((["command.mode"], [], "discrete"),
                                  (["hold"], [], "discrete"),
                                  (["command.speedy"], [], "allowed"),
                                  (["command.speed"], ["velocity"], "allowed")):
        with pytest.raises(SignalError, match=word) as err:  # before any settling
            sim.linearize(inputs=inputs, outputs=outputs)
        assert isinstance(err.value, dd.InputError) and "\n" not in str(err.value)


def test_B_and_C_match_finite_differences(analysis):
    """B: central differences of the double diagram's update in the command and the torque
    injection; C: of the metrics' TruthEvaluator (double) in the plant state."""  # noqa: N802
    from diablo_drake.scenarios.metrics import TruthEvaluator

    a = analysis
    built, context = a.io_build()
    # a torque of 1e-6 N m stays inside SAP's convergence tolerance (the warm start is
    # returned as it is: a zero difference); 1e-3 N m is well inside the linear range
    for j, (port, index, h) in enumerate((("command", 0, 1e-6), ("command", 1, 1e-6),
                                          ("torque_injection", 4, 1e-3))):
        p = built.diagram.GetInputPort(port)
        u0 = p.Eval(context).copy()
        steps = []
        for sign in (1, -1):
            u = u0.copy()
            u[index] += sign * h
            p.FixValue(context, u)
            steps.append(cl.step(built, context))
        p.FixValue(context, u0)
        fd = (steps[0] - steps[1]) / (2 * h)
        np.testing.assert_allclose(a.B[:, j], fd, atol=2e-5 * max(1.0, np.abs(fd).max()))
    evaluator = TruthEvaluator(built.plant, built.scene_graph, built.robot,
                               built.config.terrain)
    sp = a.linearization.slices["plant"]
    x = a.linearization.x_star[sp]
    h = 1e-6
    rng = np.random.default_rng(2)
    for _ in range(3):
        d = rng.standard_normal(len(x))
        d /= np.linalg.norm(d)
        plus, minus = (evaluator.evaluate((x + s * h * d)[:, None]) for s in (1, -1))
        for i, name in enumerate(OUTPUTS[:6]):
            fd = (_metric(plus, name) - _metric(minus, name)) / (2 * h)
            assert a.C[i, sp] @ d == pytest.approx(fd, abs=1e-5 * max(1.0, abs(fd))), name


def _metric(truth: dict, name: str) -> float:
    """A TruthEvaluator value; the mean leg length is its two sides' mean."""
    if name == "leg_length":
        return 0.5 * (truth["leg_length_left"][0] + truth["leg_length_right"][0])
    return truth[name][0]


def test_truth_signals_match_the_metrics(analysis):
    from diablo_drake.scenarios.metrics import TruthEvaluator

    built, context = analysis.io_build()
    ours = truth_signals(built.plant, built.plant.GetMyContextFromRoot(context), built.robot)
    state = analysis.linearization.x_star[analysis.linearization.slices["plant"]][:, None]
    theirs = TruthEvaluator(built.plant, built.scene_graph, built.robot,
                            built.config.terrain).evaluate(state)
    for name, value in ours.items():
        assert float(value) == pytest.approx(_metric(theirs, name), abs=1e-12), name


def test_dc_gain_of_the_deflated_model(analysis):
    """command.speed -> estimate.speed is 1 (the x integral holds x_d - x at 0); -> true
    speed is the ratio of the plant's rolling radius to the odometry's, within 0.5 % of 1;
    yaw rate likewise. The full model has I - A singular (the neutral modes)."""
    model = analysis.linear_model()
    G = model.dc_gain()
    row, col = model.output_names.index, model.input_names.index
    assert G[row("estimate.speed"), col("command.speed")] == pytest.approx(1.0, abs=1e-6)
    assert G[row("speed"), col("command.speed")] == pytest.approx(1.0, abs=5e-3)
    assert G[row("yaw_rate"), col("command.yaw_rate")] == pytest.approx(1.0, abs=5e-3)
    # an injected wheel torque is cancelled by the loop's integral action
    assert G[row("torque.left_wheel"), col("torque_command.left_wheel")] == pytest.approx(
        0.0, abs=1e-6)
    with pytest.raises(cl.ClosedLoopError, match="singular"):
        analysis.linear_model(deflate=False).dc_gain()
    # deflation is exact: the same frequency response as the full model away from DC
    w = np.array([0.3, 3.0, 30.0, 300.0])
    np.testing.assert_allclose(model.frequency_response(w),
                               analysis.linear_model(deflate=False).frequency_response(w),
                               rtol=1e-6, atol=1e-9)
    control = pytest.importorskip("control")
    np.testing.assert_allclose(control.dcgain(analysis.to_control()), G, atol=1e-8)


def _nonlinear_speed(config, amplitude, *, linear_build: bool, settle_s=2.0, duration_s=2.0):
    """True speed after a step on the exported command, every 5 ms from the step on."""
    from pydrake.systems.analysis import Simulator

    from diablo_drake.diagram import build_diablo_diagram

    leg = config.initial.leg_length_m
    if not linear_build:
        sim = dd.DiabloSimulation(config, export_command=True)
        sim.command_port().FixValue(sim.context, dd.command_vector(leg_length_m=leg))
        sim.run(settle_s)
        t0 = sim.context.get_time()
        sim.command_port().FixValue(sim.context, dd.command_vector(leg_length_m=leg,
                                                                   speed_mps=amplitude))
        result = sim.run(duration_s)
        keep = result.times >= t0 - 1e-9
        return result.times[keep] - t0, result.truth["speed"][keep]
    built = build_diablo_diagram(config.for_linearization(), export_command=True)
    simulator = Simulator(built.diagram)
    context = simulator.get_mutable_context()
    port = built.diagram.GetInputPort("command")
    port.FixValue(context, dd.command_vector(leg_length_m=leg))
    simulator.Initialize()
    simulator.AdvanceTo(settle_s)
    port.FixValue(context, dd.command_vector(leg_length_m=leg, speed_mps=amplitude))
    plant_context = built.plant.GetMyContextFromRoot(context)
    times = 0.005 * np.arange(int(round(duration_s / 0.005)) + 1)
    speed = []
    for t in times:
        simulator.AdvanceTo(settle_s + t)
        speed.append(float(truth_signals(built.plant, plant_context, built.robot)["speed"]))
    return times, np.array(speed)


@pytest.mark.parametrize("linear_build, bound", [
    # the same build and arithmetic as the linear model: what is left is the step's own
    # nonlinearity at 0.05 m/s (measured 0.4 % of the peak)
    (True, 0.01),
    # the simulation build: its plant's output ports are sampled (the accelerometer reads
    # the last step's acceleration, one tick late), and the modes and the supervisor are in
    # the loop (the command's mode field is the balance code, not -1); measured 5.4 % of the
    # peak, in the first 15 ms (the wheels' non-minimum-phase dip), 1 to 2 % after
    (False, 0.10),
])
def test_small_speed_step_linear_vs_nonlinear(analysis, linear_build, bound):
    config = _config()
    t, stepped = _nonlinear_speed(config, STEP_MPS, linear_build=linear_build)
    _, still = _nonlinear_speed(config, 0.0, linear_build=linear_build)
    nonlinear = stepped - still  # the response, the settling's own drift taken out
    t_lin, y = analysis.step_response("command.speed", 2.0, STEP_MPS)
    linear = np.interp(t, t_lin, y["speed"])
    peak = np.abs(linear).max()
    assert peak > 1.2 * STEP_MPS  # the overshoot of the position loop
    assert np.abs(nonlinear - linear).max() <= bound * peak
    assert nonlinear[-1] == pytest.approx(linear[-1], abs=0.03 * STEP_MPS)


def test_margins_at_the_balance_torque_are_the_reports(analysis):
    with pytest.raises(SignalError, match="a command is an input, not a loop"):
        analysis.margins(at="command.speed")
    m = analysis.margins()
    assert set(m["channels"]) == {"tau_H", "tau_w"}
    assert all(c["eigenvalue_check"] for c in m["channels"].values())
    from diablo_drake.analysis.margins import diagram_margins

    again = diagram_margins(analysis.built, analysis.linearization)
    assert again["channels"]["tau_H"]["gain_margin"] == m["channels"]["tau_H"]["gain_margin"]


@pytest.mark.slow
def test_3d_margins_with_the_attitude_filter_out_match_the_2d_design():
    """With a gyro-only attitude (the estimator's accelerometer pull off) the 3D loop broken
    at the balance torque has the 2D design's margins: phase within 2 deg, gain interval
    ends and delay margins within 10 % (measured: 0.0 deg, 4.5 %, 3.7 %). With the filter
    in, the hip's delay margin drops to 3.9 ms (2D 5.1): docs/analysis.md."""
    from diablo_drake.analysis.margins import design_margins

    config = dd.load_config("balance",
                            overrides={"estimator": {"attitude_time_constant_s": 1e9}})
    m3 = dd.DiabloSimulation(config).linearize().margins()
    m2 = design_margins(0.20).as_dict()
    for name in ("tau_H", "tau_w"):
        c3, c2 = m3["channels"][name], m2["channels"][name]
        assert c3["phase_margin_deg"] == pytest.approx(c2["phase_margin_deg"], abs=2.0)
        assert c3["gain_margin"][1] == pytest.approx(c2["gain_margin"][1], rel=0.10)
        assert c3["gain_margin"][0] == pytest.approx(c2["gain_margin"][0], rel=0.10)
        assert c3["delay_margin_s"] == pytest.approx(c2["delay_margin_s"], rel=0.10)


@pytest.mark.slow
def test_margins_at_the_actuators(analysis):
    m = analysis.margins("torque_command")
    assert len(m["channels"]) == 6
    for name, c in m["channels"].items():
        assert c["eigenvalue_check"], name
        assert c["gain_margin"][0] < 1.0 < c["gain_margin"][1]
