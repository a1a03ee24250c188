"""A bug is a bug and a fall is a fall: an exception inside the simulation raises unless the
robot had already fallen in the states the run logged, whichever tick it comes at (on or off
the 5 ms log grid, standing or seated); the metrics have no gimbal-lock singularity."""

import math

import numpy as np
import pytest
from pydrake.math import RollPitchYaw

import diablo_drake as dd
from diablo_drake.estimation.complementary import ComplementaryFilter
from diablo_drake.scenarios import metrics as mx


class InjectedBugError(RuntimeError):
    """What the patched estimator law raises."""


def _inject_bug_at(monkeypatch, tick: int) -> None:
    """The estimator's law (it runs every tick, in every mode) raises at its ``tick``-th call
    (the first is the initialisation's)."""
    step = ComplementaryFilter.step
    calls = [0]

    def buggy(self, *args, **kwargs):
        calls[0] += 1
        if calls[0] == tick:
            raise InjectedBugError(f"injected at call {tick}")
        return step(self, *args, **kwargs)

    monkeypatch.setattr(ComplementaryFilter, "step", buggy)


# Ticks on the 5 ms log grid (5, 1000) and off it, at the start and after a second of balance.
@pytest.mark.parametrize("tick", [2, 3, 5, 6, 7, 1000, 1001, 1002, 1003])
def test_a_bug_while_standing_raises(monkeypatch, tick):
    _inject_bug_at(monkeypatch, tick)
    sim = dd.DiabloSimulation("balance")
    with pytest.raises(InjectedBugError):
        sim.run(tick * sim.config.dt_s + 0.02)


@pytest.mark.parametrize("tick", [2, 5, 7, 501])
def test_a_bug_while_seated_raises(monkeypatch, tick):
    """Seated, the rollers touch the ground: that is not a fall, so the bug is not one."""
    _inject_bug_at(monkeypatch, tick)
    sim = dd.DiabloSimulation(dd.load_config("balance", {"initial": {"pose": "crawl"}}))
    with pytest.raises(InjectedBugError):
        sim.run(tick * sim.config.dt_s + 0.02)


def test_a_bug_exits_1_from_the_command_line(monkeypatch, capsys):
    """The CLI reports it as a software error (its traceback, exit 1), never as a fall."""
    import json

    from diablo_drake.cli import main

    _inject_bug_at(monkeypatch, 7)
    assert main(["simulate", "balance", "--duration", "0.05", "--json"]) == 1
    captured = capsys.readouterr()
    assert "InjectedBugError: injected at call 7" in captured.err
    assert "Traceback" in captured.err
    assert json.loads(captured.out)["fell"] is None


def test_the_rates_match_drake_away_from_gimbal_lock_and_stay_finite_at_it():
    w = np.array([0.1, -0.2, 0.3])
    for pitch in (-1.5, -0.3, 0.0, 0.4, 1.5):
        rpy = RollPitchYaw(0.2, pitch, -0.7)
        np.testing.assert_allclose(mx.rpy_rates(rpy, w),
                                   rpy.CalcRpyDtFromAngularVelocityInParent(w))
    for pitch in (math.pi / 2, -math.pi / 2, math.pi / 2 - 1e-3):
        rates = mx.rpy_rates(RollPitchYaw(0.2, pitch, -0.7), w)
        assert np.all(np.isfinite(rates))
        assert rates[2] == pytest.approx(w[2])  # the vertical component: the turn rate


def test_a_fall_onto_the_nose_is_a_fall():
    """A head pitched to 90 deg (where the Euler rates are singular) evaluates, and falls."""
    from diablo_drake.model import robot

    sim = dd.DiabloSimulation("balance")
    plant = sim.plant
    context = plant.CreateDefaultContext()
    robot.standing_state(plant, context, sim.built.robot, pitch_rad=math.pi / 2)
    state = plant.GetPositionsAndVelocities(context)
    truth = mx.TruthEvaluator(plant, sim.built.scene_graph, sim.built.robot,
                              sim.config.terrain).evaluate(np.column_stack([state, state]))
    assert abs(truth["pitch"][0]) == pytest.approx(math.pi / 2, abs=1e-6)
    fell, _, reason = mx.fall_check(np.array([0.0, 0.005]), truth)
    assert fell and "pitch" in reason


# --------------------------------------------------------------------------------------------
# Non-finite commands
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("field", ["speed", "yaw_rate", "leg_length", "pitch", "speed_accel"])
def test_a_nan_on_the_command_port_sends_the_robot_to_safe_mode(field):
    """Fed by any Drake system, a NaN field trips the supervisor (whatever the shaping makes
    of it), and a NaN speed never drives the wheels."""
    from diablo_drake.signals import COMMAND

    sim = dd.DiabloSimulation("balance", export_command=True)
    command = dd.command_vector()
    command[COMMAND[field]] = float("nan")
    sim.diagram.GetInputPort("command").FixValue(sim.context, command)
    result = sim.run(1.0)
    m = result.metrics
    assert m["safe_mode_entered"] and m["safe_mode_reason"] == "operator command not finite"
    assert m["safe_mode_time_s"] <= sim.config.supervisor.check_period + 1e-9
    assert abs(result.truth["x"][-1]) < 0.1  # it sat down where it stood


def test_the_speed_shaper_holds_on_a_non_finite_speed():
    from diablo_drake.control.balance import BalanceSchedule
    from diablo_drake.control.speed_shaper import SpeedShaper, SpeedShaping
    from diablo_drake.signals import COMMAND

    config = dd.load_config("balance")
    shaper = SpeedShaper(SpeedShaping(), BalanceSchedule.from_params(config.params), 0.001)
    command = dd.command_vector(speed_mps=1.0).tolist()
    state = shaper.step(command, [0.5, 0.1])
    command[COMMAND["speed"]] = float("nan")
    assert shaper.step(command, state) == state


@pytest.mark.parametrize("fields, named", [
    ({"speed_mps": float("nan")}, "speed_mps=nan"),
    ({"speed_mps": 1e300}, "speed_mps=1e+300: allowed range [-10, 10]"),
    ({"leg_length_m": -5.0}, "leg_length_m=-5.0: allowed range [0.06, 0.2681]"),
    ({"yaw_rate_radps": float("inf")}, "yaw_rate_radps=inf"),
])
def test_command_vector_checks_fields_as_yaml_commands(fields, named):
    with pytest.raises(ValueError, match=r"^command_vector: ") as err:
        dd.command_vector(**fields)
    assert named in str(err.value)


# --------------------------------------------------------------------------------------------
# Small inputs refused before any work
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("argv, named", [
    (["simulate", "balance", "--duration", "0.01", "--hold", "-1"],
     "--hold=-1.0: allowed range [0, 3600]"),
    (["simulate", "balance", "--duration", "0.01", "--hold", "nan"], "--hold=nan"),
    (["teleop", "balance", "--duration", "nan"], "--duration=nan"),
    # the table's runs must outlast their latest fault (1.5 s); checked before the runs,
    # whose own check would name a temporary file
    (["faults", "--duration", "0.5"], "--duration=0.5: allowed (the latest fault's t=1.5,"),
    (["faults", "--duration", "-1"], "--duration=-1.0"),
])
def test_hold_and_teleop_durations_are_checked(capsys, argv, named):
    from diablo_drake.cli import main

    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and named in err[0], err
    assert "tmp" not in err[0]


def test_the_gym_step_is_bounded():
    pytest.importorskip("gymnasium")
    from diablo_drake.gym import MAX_ENV_STEP_S, DiabloEnv

    with pytest.raises(ValueError, match=r"time_step=1000000.0: allowed up to 1 s"):
        DiabloEnv(time_step=1e6)
    env = DiabloEnv(time_step=MAX_ENV_STEP_S)  # the bound itself is a step
    assert env.controller_periods_per_step * env.base_config.dt_s == pytest.approx(MAX_ENV_STEP_S)


def test_mode_requests_are_found_by_bisection_as_the_scan_found_them():
    """25 000 requests were a linear scan each tick; the bisection gives the scan's answer
    (the scan, written out here, is the oracle) for times on, between and around them."""
    import random

    from diablo_drake.control.commands import CommandProfile

    def scan(requests, t):
        code = -1.0
        for t_k, mode in requests:
            if t >= t_k:
                code = float(mode)
        return code

    rng = random.Random(3)
    for requests in ([], [(0.0, 2)], [(0.5, 1), (0.5004, 3), (2.0, 4)],
                     [(k * 0.001, rng.randrange(7)) for k in range(25000)],
                     [(1.0, 1), (0.5, 2)]):  # out of order: the list's order decides
        profile = CommandProfile(times=(0.0,), values={}, mode_requests=tuple(requests))
        probes = [-1.0, 0.0, 0.5, 0.50039, 0.5004, 1.9999, 2.0, 30.0]
        probes += [t for t, _ in requests[:50]] + [rng.uniform(0, 26) for _ in range(200)]
        for t in probes:
            assert profile.mode_request(t) == scan(requests, t), (requests[:3], t)


def test_a_name_with_control_characters_is_refused():
    with pytest.raises(dd.ConfigError, match=r"name='a\\x1b\[31mred': control characters"):
        dd.load_config({"name": "a\x1b[31mred"})
    assert dd.load_config({"name": "straight, 2 m/s (ü)"}).name == "straight, 2 m/s (ü)"


def test_an_html_that_cannot_be_written_is_one_line_exit_2(capsys):
    import os

    from diablo_drake.cli import main

    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full here")
    assert main(["simulate", "balance", "--duration", "0.01", "--html", "/dev/full",
                 "--quiet"]) == 2
    err = [line for line in capsys.readouterr().err.splitlines() if "warning" not in line]
    assert err == ["diablo-drake simulate: error: No space left on device"], err


def test_ctrl_c_at_any_moment_is_one_line_and_exit_130():
    """SIGINT once the entry point runs, while the CLI, NumPy or Drake is still being
    imported, or during the work: one line, exit 130 (or 0 had the command finished), never
    a traceback. pydrake reports an interrupted import as an ImportError after logging it:
    both are the Ctrl-C. (Before the entry point runs, a Ctrl-C interrupts Python's own
    start-up, which prints its traceback.)"""
    import signal
    import subprocess
    import sys
    import time

    start = ("import sys; import diablo_drake.__main__ as entry; "
             "print('started', file=sys.stderr, flush=True); sys.exit(entry.main())")
    # from 50 ms: the child prints "started" just before entering the entry point
    for delay in (0.05, 0.15, 0.3, 0.45, 0.6, 0.8, 1.0, 1.3, 1.7, 2.5):
        p = subprocess.Popen([sys.executable, "-c", start, "analyze"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        assert p.stderr.readline() == "started\n"
        time.sleep(delay)
        p.send_signal(signal.SIGINT)
        err = p.communicate(timeout=120)[1]
        lines = err.strip().splitlines()
        if p.returncode == 0:
            continue
        assert p.returncode == 130 and len(lines) == 1, (delay, p.returncode, err[-2000:])
        assert lines[0].endswith("interrupted"), (delay, err)
