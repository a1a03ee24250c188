"""Inputs that cannot hurt (issue 13): alias bombs, deep nesting, breakpoint times that
overflow, outputs checked before the work, bugs that are not bad input, files that do not
decode, and loads that stay linear."""

import json
import re
import time
import tracemalloc

import pytest
from helpers import error_lines, run_cli

from diablo_drake import cli
from diablo_drake.cli import main
from diablo_drake.cli import scenarios as scenarios_command
from diablo_drake.config import load_config, parse_set
from diablo_drake.params import load_params
from diablo_drake.yaml_io import MAX_QUOTE, ConfigError, short

# The "billion laughs": 9 levels of 9 aliases each, 9**9 "lol"s under one key.
LAUGHS = "".join(
    [f"_l0: &l0 [{','.join(['lol'] * 9)}]\n"]
    + [f"_l{k}: &l{k} [{','.join([f'*l{k - 1}'] * 9)}]\n" for k in range(1, 9)]
    + [f"name: [{','.join(['*l8'] * 9)}]\n", "# a scenario of 9**9 names\n"])


def _file(tmp_path, text, name="in.yaml"):
    path = tmp_path / name
    path.write_bytes(text.encode() if isinstance(text, str) else text)
    return path


def _one_line_exit_2(out, *named):
    lines = error_lines(out.stderr)
    assert out.returncode == 2, out.stderr[-2000:]
    assert len(lines) == 1 and "Traceback" not in out.stderr, out.stderr[-2000:]
    assert len(lines[0]) < 400, lines[0][:400]
    for text in named:
        assert text in lines[0], lines[0]
    return lines[0]


# --------------------------------------------------------------------------------------------
# Billion laughs
# --------------------------------------------------------------------------------------------
def test_the_alias_bomb_is_one_line_and_small(tmp_path):
    """Refused before it expands: a bounded peak of memory (its time is a benchmark's)."""
    assert 450 <= len(LAUGHS) <= 545  # the was 494 bytes
    path = _file(tmp_path, LAUGHS)
    tracemalloc.start()
    with pytest.raises(ConfigError, match="aliases .* expand to more than") as err:
        load_config(path)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert peak < 50e6, peak
    assert str(path) in str(err.value) and "\n" not in str(err.value)


def test_the_alias_bomb_exits_2_on_simulate_and_analyze_params(tmp_path, capsys):
    path = _file(tmp_path, LAUGHS)
    _one_line_exit_2(run_cli("simulate", str(path), timeout=60), str(path), "aliases")
    legacy = _file(tmp_path, LAUGHS.replace("name:", "balance:"), "params.yaml")
    for params in (path, legacy):  # config fields, and the first wave's DiabloParams form
        assert main(["analyze", "--params", str(params)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "aliases" in err and str(params) in err
    with pytest.raises(ConfigError, match="aliases"):
        load_params(legacy)  # the file Drake's loader would read next


def test_a_few_aliases_still_load(tmp_path):
    text = "_push: &p {t: 1.0, duration_s: 0.1, force_n: [20.0, 0.0, 0.0]}\n" \
           "pushes: [*p, *p]\n"
    with pytest.raises(ConfigError, match="unknown key '_push'"):  # no private keys
        load_config(_file(tmp_path, text))
    ok = "pushes: [&p {t: 1.0, duration_s: 0.1, force_n: [20.0, 0.0, 0.0]}, *p]\n"
    assert len(load_config(_file(tmp_path, ok)).pushes) == 2


def test_messages_quote_at_most_80_characters(tmp_path):
    assert short("x" * 10**6) == short("x" * 10**7) and len(short("x" * 10**6)) == MAX_QUOTE
    assert short(1.5) == "1.5" and short([1.0, float("inf")]) == "[1.0, inf]"
    path = _file(tmp_path, f"duration_s: {'9' * 5000}x\ncommands: [{'[' * 40}{']' * 40}]\n")
    with pytest.raises(ConfigError, match="duration_s=") as err:
        load_config(path)
    assert len(str(err.value)) < 300
    with pytest.raises(ConfigError, match=r"duration_s=\['x', 'x'") as err:
        load_config({"duration_s": ["x"] * 10**6})
    assert len(str(err.value)) < 300


def test_files_beyond_1_mb_are_refused(tmp_path):
    path = _file(tmp_path, "# " + "x" * 1_000_001 + "\nname: big\n")
    with pytest.raises(ConfigError, match="larger than 1000 kB"):
        load_config(path)


# --------------------------------------------------------------------------------------------
# Deep nesting
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("text", [
    "name: " + "[" * 1000 + "]" * 1000 + "\n",  # flow
    "".join(" " * i + f"k{i}:\n" for i in range(1000)) + " " * 1000 + "x\n",  # block
    "name: " + "[" * 200 + "]" * 200 + "\n",
])
def test_deep_nesting_is_one_line(tmp_path, text):
    path = _file(tmp_path, text)
    with pytest.raises(ConfigError, match="nest") as err:
        load_config(path)
    assert "\n" not in str(err.value)
    with pytest.raises(ConfigError, match="nested deeper"):
        parse_set(["name=" + "[" * 500 + "]" * 500])


def test_deep_nesting_exits_2_without_a_traceback(tmp_path):
    text = "".join(" " * i + f"k{i}:\n" for i in range(1000)) + " " * 1000 + "x\n"
    _one_line_exit_2(run_cli("simulate", str(_file(tmp_path, text)), timeout=60), "nested")


# --------------------------------------------------------------------------------------------
# Breakpoint times
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("text, match", [
    ("commands: [{t: 0.0}, {t: 1.0e+300, speed_mps: 1.0}]\n",
     r"commands\[1\].t=1e\+300: allowed range \[0, 3600\]"),
    ("commands: [{t: 0.0}, {t: 1.0e-200, speed_mps: 1.0}]\n",
     r"commands\[1\].t=1e-200: breakpoints must be at least 1 ms apart"),
    ("commands: [{t: 0.0}, {t: 1.0}, {t: 1.0005}]\n", r"commands\[2\].t=1.0005: .*1 ms"),
])
def test_breakpoint_times_are_bounded_and_spaced(tmp_path, text, match):
    with pytest.raises(ConfigError, match=match):
        load_config(_file(tmp_path, text))


def test_breakpoint_times_exit_2_on_simulate(tmp_path):
    path = _file(tmp_path, "commands: [{t: 0.0}, {t: 1.0e+300, speed_mps: 1.0}]\n")
    _one_line_exit_2(run_cli("simulate", str(path), timeout=60), "commands[1].t=1e+300")


def test_breakpoints_1_ms_apart_load_and_evaluate(tmp_path):
    points = ", ".join(f"{{t: {k * 0.001:.3f}, speed_mps: {k * 0.01:.2f}}}" for k in range(40))
    config = load_config(_file(tmp_path, f"commands: [{points}]\n"))
    profile = config.command_profile()
    assert len(profile.times) == 40
    assert profile.evaluate(0.0395)[0] == pytest.approx(0.385, abs=0.01)


# --------------------------------------------------------------------------------------------
# Outputs checked before the work
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("flag, path, named", [
    ("--log", "{tmp}", "is a folder"),
    ("--log", "/proc/x", "cannot be written"),
    ("--html", "/proc/x.html", "cannot be written"),
    ("--plot", "{tmp}/figure.bogus", "unknown figure format .bogus"),
    ("--log", "{scenario}", "is the input"),
])
def test_bad_outputs_fail_before_the_run(tmp_path, flag, path, named):
    scenario = _file(tmp_path, "duration_s: 600.0\n", "long.yaml")  # minutes if it ran
    before = scenario.read_text()
    path = path.format(tmp=tmp_path, scenario=scenario)
    start = time.perf_counter()
    out = run_cli("simulate", str(scenario), "--json", flag, path, timeout=120)
    assert time.perf_counter() - start < 60
    _one_line_exit_2(out, flag, named)
    assert out.stdout == "" and scenario.read_text() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["long.yaml"]


def test_json_is_printed_when_the_plot_fails_late(tmp_path, capsys, monkeypatch):
    from diablo_drake.scenarios import plot

    def fail(result, path):
        raise OSError(28, "No space left on device", str(path))

    monkeypatch.setattr(plot, "plot_result", fail)
    png = tmp_path / "f.png"
    assert main(["simulate", "balance", "--duration", "0.05", "--json", "--quiet",
                 "--plot", str(png)]) == 2
    out = capsys.readouterr()
    report = json.loads(out.out)
    assert report["fell"] is False and "No space left" in report["error"]
    assert "No space left on device" in out.err


# --------------------------------------------------------------------------------------------
# Bugs are not bad input
# --------------------------------------------------------------------------------------------
def test_a_plain_value_error_inside_is_a_bug_not_bad_input(monkeypatch):
    def bug(args):
        raise ValueError("an internal invariant broke")

    monkeypatch.setattr(scenarios_command, "run", bug)
    monkeypatch.setattr(cli, "build_parser", _parser_with(bug))
    with pytest.raises(ValueError, match="internal invariant"):  # a traceback, exit code 1
        main(["scenarios"])


def test_config_errors_are_bad_input(monkeypatch, capsys):
    def bad(args):
        raise ConfigError("x.y=3: allowed range [0, 1]")

    monkeypatch.setattr(cli, "build_parser", _parser_with(bad))
    assert main(["scenarios"]) == 2
    assert capsys.readouterr().err == "diablo-drake scenarios: error: x.y=3: allowed range " \
                                      "[0, 1]\n"


def test_a_bug_exits_1_with_its_traceback(tmp_path):
    script = ("import sys; from diablo_drake import cli\n"
              "def bug(args): raise ValueError('deep inside')\n"
              "p = cli.build_parser(); p._subparsers._group_actions[0].choices['scenarios']"
              ".set_defaults(func=bug)\n"
              "cli.build_parser = lambda: p\n"
              "sys.exit(cli.main(['scenarios']))\n")
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 1 and "Traceback" in out.stderr and "deep inside" in out.stderr


def _parser_with(func):
    parser = cli.build_parser()
    parser._subparsers._group_actions[0].choices["scenarios"].set_defaults(func=func)
    return lambda: parser


# --------------------------------------------------------------------------------------------
# Files that do not decode; slow loads
# --------------------------------------------------------------------------------------------
def test_a_non_utf8_file_is_named(tmp_path, capsys):
    path = _file(tmp_path, b"name: caf\xe9\n", "latin1.yaml")
    with pytest.raises(ConfigError, match=r"latin1.yaml: not UTF-8 text \(byte 0xe9"):
        load_config(path)
    assert main(["analyze", "--params", str(path)]) == 2
    assert "latin1.yaml: not UTF-8" in capsys.readouterr().err
    with pytest.raises(ConfigError, match="latin1.yaml: not UTF-8"):
        load_params(path)


def test_20000_breakpoints_load(tmp_path):
    """A long command list loads whole and in order (its speed is a benchmark's, not a
    test's: the machines are shared)."""
    lines = ["duration_s: 30.0", "commands:"]
    lines += [f"  - {{t: {k * 0.001:.3f}, speed_mps: {0.5 if k % 2 else 0.0}}}"
              for k in range(20000)]
    path = _file(tmp_path, "\n".join(lines) + "\n")
    config = load_config(path)
    assert len(config.commands) == 20000 and config.commands[3].speed_mps == 0.5
    assert config.commands[-1].t == pytest.approx(19.999)


@pytest.mark.parametrize("argv, needle", [
    (["reproduce", "--out", "/proc/diablo_no_such/x", "--quiet"], "--out=/proc/diablo_no_such/x"),
    (["montecarlo", "balance", "--n", "2", "--out", "{tmp}", "--quiet"], "is a folder"),
])
def test_campaign_outputs_are_checked_before_the_runs(tmp_path, argv, needle):
    """The issue's reproducers: reproduce --out /proc/x ran all 15 scenarios before failing,
    montecarlo --out FOLDER ran its campaign before a confusing rename error."""
    import subprocess
    import sys
    import time

    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "diablo_drake", *argv], capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 2
    lines = [line for line in done.stderr.splitlines() if "WARNING:drake" not in line]
    assert len(lines) == 1 and needle in lines[0], done.stderr
    assert time.perf_counter() - t0 < 15  # no simulation ran


# --------------------------------------------------------------------------------------------
# Mode, step-reflex, motor and lean-planning numbers (review: validated like the others)
# --------------------------------------------------------------------------------------------
BAD_NUMBERS = [
    ("supervisor: {check_period_s: 0.0005}",
     r"supervisor.check_period_s=0.0005: allowed range \[0.001, 0.1\]"),
    ("supervisor: {check_period_s: 0.5}", r"supervisor.check_period_s=0.5: allowed range"),
    ("modes: {freefall_fraction: 0.0}", r"modes.freefall_fraction=0.0: allowed range \(0, 1\)"),
    ("modes: {freefall_fraction: 1.0}", r"modes.freefall_fraction=1.0: allowed range \(0, 1\)"),
    ("modes: {lifted_fraction: 0.2}",
     r"modes.lifted_fraction=0.2: allowed \(freefall_fraction=0.25, 10\]"),
    ("modes: {freefall_fraction: 0.9}",  # the default lifted_fraction 0.8 is then below it
     r"modes.lifted_fraction=0.8: allowed \(freefall_fraction=0.9, 10\]"),
    ("modes: {lifted_fraction: 11.0}", r"modes.lifted_fraction=11.0: allowed"),
    ("modes: {step_reflex: {min_speed_mps: 0.0}}",
     r"modes.step_reflex.min_speed_mps=0.0: allowed range \(0, 10\]"),
    ("modes: {step_reflex: {min_speed_mps: 11.0}}", r"modes.step_reflex.min_speed_mps=11.0"),
    ("modes: {step_reflex: {speed_loss_fraction: 1.0}}",
     r"modes.step_reflex.speed_loss_fraction=1.0: allowed range \(0, 1\)"),
    ("modes: {step_reflex: {speed_loss_fraction: 0.0}}",
     r"modes.step_reflex.speed_loss_fraction=0.0"),
    ("modes: {step_reflex: {min_pitch_rate_radps: -0.1}}",
     r"modes.step_reflex.min_pitch_rate_radps=-0.1: allowed range \[0, 100\]"),
    ("modes: {step_reflex: {onset_s: 2.0}}",
     r"modes.step_reflex.onset_s=2.0: allowed range \[0, 1\]"),
    ("modes: {step_reflex: {confirm_s: -0.001}}", r"modes.step_reflex.confirm_s=-0.001"),
    ("modes: {step_reflex: {crouch_leg_m: 0.03}}",
     r"modes.step_reflex.crouch_leg_m=0.03: allowed \[controllers.balance.leg_length_min_m=0.06, "
     r"leg_length_max_m=0.2681\]"),
    ("modes: {step_reflex: {crouch_leg_m: 0.3}}", r"modes.step_reflex.crouch_leg_m=0.3"),
    ("modes: {step_reflex: {crouch_s: 0.0}}",
     r"modes.step_reflex.crouch_s=0.0: allowed range \(0, 10\]"),
    ("controllers: {lean_planning: {wheel_torque_reserve_nm: 17.0}}",
     r"controllers.lean_planning.wheel_torque_reserve_nm=17.0: allowed \[0, "
     r"robot.motor.stall_torque_nm=17\)"),
    ("{controllers: {lean_planning: {wheel_torque_reserve_nm: 12.0}},"
     " robot: {motor: {stall_torque_nm: 10.0, rated_torque_nm: 5.0}}}",
     r"wheel_torque_reserve_nm=12.0: allowed \[0, robot.motor.stall_torque_nm=10\)"),
    ("robot: {motor: {stall_torque_nm: 5.0}}",
     r"robot.motor.rated_torque_nm=9.6: allowed \(0, stall_torque_nm=5\]"),
    ("robot: {motor: {no_load_speed_rpm: 100.0}}",
     r"robot.motor.rated_speed_rpm=115.0: allowed \(0, no_load_speed_rpm=100\)"),
    ("robot: {motor: {rated_current_a: 16.0}}",
     r"robot.motor.rated_current_a=16.0: allowed \(0, stall_current_a=15.5\]"),
    ("robot: {motor: {current_limit_a: 40.0}}",
     r"robot.motor.current_limit_a=40.0: allowed \(0, 2 x stall_current_a=31\]"),
    ("robot: {motor: {stall_current_a: 0.0}}",
     r"robot.motor.stall_current_a=0.0: allowed range \(0, 10000\]"),
    ("robot: {motor: {rated_voltage_v: -24.0}}", r"robot.motor.rated_voltage_v=-24.0"),
    ("robot: {motor: {mass_kg: 0.0}}", r"robot.motor.mass_kg=0.0: allowed range \(0, 10000\]"),
    ("robot: {motor: {encoder_counts_per_rev: 0}}",
     r"robot.motor.encoder_counts_per_rev=0: allowed \[1, 16777216\]"),
    # the estimator's Euler corrections step dt / tau: at most 1 (control's 1 ms period)
    ("estimator: {attitude_time_constant_s: 0.0005}",
     r"estimator.attitude_time_constant_s=0.0005: allowed \[controllers.balance.dt_s=0.001,"),
    ("estimator: {heading_time_constant_s: 1.0e-6}",
     r"estimator.heading_time_constant_s=1e-06: allowed \[controllers.balance.dt_s=0.001,"),
    ("estimator: {gyro_bias_time_constant_s: 0.0002}",
     r"estimator.gyro_bias_time_constant_s=0.0002: 0 \(off\) or at least one controller"),
    # the mode at t = 0 fits the pose
    ("modes: {initial_mode: jump}",
     r"modes.initial_mode='jump': with initial.pose='standing' allowed \['balance', 'sit_down'\]"),
    ("modes: {initial_mode: recovery}\ninitial: {pose: trim}",
     r"modes.initial_mode='recovery': with initial.pose='trim'"),
    ("modes: {initial_mode: stand_up}\ninitial: {pose: crawl}",
     r"modes.initial_mode='stand_up': with initial.pose='crawl' allowed \['balance', 'crawl'\]"),
]


@pytest.mark.parametrize("text, match", BAD_NUMBERS)
def test_mode_reflex_and_motor_numbers_are_validated(tmp_path, text, match):
    with pytest.raises(ConfigError, match=match) as err:
        load_config(_file(tmp_path, text + "\n"))
    assert "\n" not in str(err.value) and str(err.value).startswith(str(tmp_path))


@pytest.mark.parametrize("text, named", [
    ("modes: {step_reflex: {min_speed_mps: 0.0}}", "modes.step_reflex.min_speed_mps=0.0"),
    ("modes: {lifted_fraction: 0.2}", "modes.lifted_fraction=0.2"),
    ("robot: {motor: {current_limit_a: 40.0}}", "robot.motor.current_limit_a=40.0"),
])
def test_mode_and_motor_numbers_exit_2_on_simulate(tmp_path, capsys, text, named):
    path = _file(tmp_path, text + "\n")
    assert main(["simulate", str(path), "--duration", "0.01", "--quiet"]) == 2
    lines = [line for line in error_lines(capsys.readouterr().err) if "warning:" not in line]
    assert len(lines) == 1 and named in lines[0] and str(path) in lines[0], lines


@pytest.mark.parametrize("text", [
    "modes: {freefall_fraction: 0.5, lifted_fraction: 0.6}",
    "modes: {step_reflex: {min_speed_mps: 10.0, onset_s: 0.0, confirm_s: 1.0, crouch_s: 10.0,"
    " crouch_leg_m: 0.06, min_pitch_rate_radps: 0.0}}",
    "robot: {motor: {current_limit_a: 31.0, rated_current_a: 15.5}}",  # overcurrent: allowed
    "controllers: {lean_planning: {wheel_torque_reserve_nm: 16.9}}",
])
def test_numbers_at_their_bounds_load(tmp_path, text):
    load_config(_file(tmp_path, text + "\n"))


# --------------------------------------------------------------------------------------------
# Drake's plant config, held in the tree
# --------------------------------------------------------------------------------------------
def test_the_plant_config_is_drakes_own_and_reaches_the_plant():
    from pydrake.multibody.plant import MultibodyPlantConfig

    from diablo_drake.simulation import DiabloSimulation

    config = load_config("balance", {"plant": {"discrete_contact_approximation": "sap",
                                               "sap_near_rigid_threshold": 0.5}})
    assert isinstance(config.plant, MultibodyPlantConfig)
    plant = DiabloSimulation(config).plant
    assert plant.get_discrete_contact_approximation().name == "kSap"
    assert plant.get_sap_near_rigid_threshold() == 0.5
    assert plant.time_step() == config.dt_s  # the build's, from the controller period


@pytest.mark.parametrize("plant, message", [
    ("{time_step: 0.002}", "plant.time_step: set by the build: the plant steps at the "
                           "controller period (set controllers.balance.dt_s)"),
    ("{contact_model: hydroelastic}", "plant.contact_model: set by the build: point contact"),
    ("{discrete_contact_approximation: tamsi}",
     "plant.discrete_contact_approximation='tamsi': allowed ['lagged', 'similar', 'sap']"),
    ("{sap_near_rigid_threshold: -1.0}",
     "plant.sap_near_rigid_threshold=-1.0: allowed range [0, 100]"),
])
def test_the_plant_config_refuses_what_the_build_sets(tmp_path, plant, message):
    with pytest.raises(ConfigError) as err:
        load_config(_file(tmp_path, f"plant: {plant}\n"))
    assert message in str(err.value) and "\n" not in str(err.value)


def test_a_config_with_drakes_plant_config_pickles():
    """Campaigns send configs to their workers by pickle (pydrake's struct does not pickle
    by itself)."""
    import pickle

    config = load_config("balance", {"plant": {"discrete_contact_approximation": "sap"}})
    copy = pickle.loads(pickle.dumps(config))
    assert copy.plant.discrete_contact_approximation == "sap"
    assert copy.plant.time_step == config.plant.time_step


# --------------------------------------------------------------------------------------------
# One YAML dialect: YAML 1.2's core schema, strict
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("text, named", [
    ("seed: !!int abc\n", "seed='abc': !!int: not an integer (line 1)"),
    ("initial: {leg_length_m: !!float abc}\n",
     "initial.leg_length_m='abc': !!float: not a number (line 1)"),
    ("sensors:\n  noise: !!bool maybe\n", "sensors.noise='maybe': !!bool: not true or false "
                                          "(line 2)"),
    ("name: !!timestamp x\n", "name='x': the tag !!timestamp is not in this dialect"),
    ("name: !!binary aGk=\n", "name='aGk=': the tag !!binary"),
    ("commands: [{t: 0.0}, {t: !!python/name:os.system x}]\n",
     "commands[1].t='x': the tag !!python/name:os.system"),
    (f"seed: {'9' * 4301}\n", "an integer beyond +-9223372036854775807 (64 bits)"),
    ("seed: 9223372036854775808\n", "seed='9223372036854775808': an integer beyond"),
    ("seed: !!int 017\n", "seed='017': !!int: a leading zero is octal in YAML 1.1"),
    ("payload_kg: 1\npayload_kg: 2\n", "payload_kg: given twice in one mapping (first at "
                                       "line 1) (line 2)"),
    ("robot:\n  motor: {mass_kg: 2.0, mass_kg: 3.0}\n", "robot.motor.mass_kg: given twice"),
    ("pushes: &p [*p]\n", "an alias (*name) inside the collection it names"),
])
def test_what_the_dialect_refuses_is_one_line_naming_the_field(tmp_path, text, named):
    path = _file(tmp_path, text)
    with pytest.raises(ConfigError) as err:
        load_config(path)
    assert str(err.value).startswith(f"{path}: ") and named in str(err.value), err.value
    assert "\n" not in str(err.value) and len(str(err.value)) < 400


def test_a_constructor_error_exits_2_on_simulate_and_params(tmp_path, capsys):
    path = _file(tmp_path, "name: ok\nseed: !!int abc\n")
    _one_line_exit_2(run_cli("simulate", str(path), timeout=60), str(path), "seed='abc'")
    assert main(["analyze", "--params", str(path)]) == 2
    assert "seed='abc': !!int: not an integer" in capsys.readouterr().err
    assert main(["simulate", "balance", "--set", "seed=!!int abc", "--quiet"]) == 2
    assert "--set 'seed=!!int abc': the value is not valid YAML" in capsys.readouterr().err


def test_numbers_are_yaml_1_2(tmp_path):
    """Read against Python's own readings of the same literals: 1e-3 is float('1e-3'); 0o17
    and 0x1F are int(.., 8) and int(.., 16); YAML 1.1's sexagesimal 1:00 and octal 017 are
    not numbers (a number field says so), and as a name they stay the text written."""
    config = load_config(_file(tmp_path, "payload_kg: 1e-3\nseed: 0o17\n"
                                         "duration_s: 2.5E+0\n"))
    assert config.payload_kg == float("1e-3") and config.seed == int("17", 8)
    assert config.duration_s == 2.5
    assert load_config({"seed": parse_set(["seed=0x1F"])["seed"]}).seed == int("1F", 16)
    for text in ("1:00", "017", "1_000"):
        with pytest.raises(ConfigError, match=rf"payload_kg='{text}': expected a number \(a "
                                              r"number in YAML 1.1 only"):
            load_config(_file(tmp_path, f"payload_kg: {text}\n"))
        assert load_config(_file(tmp_path, f"name: {text}\n")).name == text
    with pytest.raises(ConfigError, match="seed='017': expected an integer"):
        load_config(_file(tmp_path, "seed: 017\n"))
    # YAML 1.1's other readings are text too: yes/on are not booleans, a date is a name
    with pytest.raises(ConfigError, match="sensors.noise='yes': expected true or false"):
        load_config(_file(tmp_path, "sensors: {noise: yes}\n"))
    assert load_config(_file(tmp_path, "name: 2001-13-01\n")).name == "2001-13-01"


def test_the_builtins_read_the_same_in_both_dialects():
    """Every built-in scenario holds only what YAML 1.1 (PyYAML's safe_load) and the 1.2
    dialect read alike, to the type: they load as they always did."""
    import yaml

    from diablo_drake.config import builtin_dir, list_scenarios
    from diablo_drake.yaml_io import load_yaml_text

    def typed(data):
        if isinstance(data, dict):
            return {k: typed(v) for k, v in data.items()}
        if isinstance(data, list):
            return [typed(v) for v in data]
        return (type(data).__name__, data)

    for name in list_scenarios():
        text = (builtin_dir() / f"{name}.yaml").read_text()
        assert typed(load_yaml_text(text, name)) == typed(yaml.safe_load(text)), name
        load_config(name, warn=False)


# --------------------------------------------------------------------------------------------
# Every accepted value runs: the numbers the modes, the motor and the design read
# --------------------------------------------------------------------------------------------
LEG_RANGE = (r"allowed \[controllers.balance.leg_length_min_m=0.06, "
             r"controllers.balance.leg_length_max_m=0.2681\]")
PHASE_RANGE = r"allowed \[controllers.balance.dt_s=0.001, 3600\]"


@pytest.mark.parametrize("text, match", [
    *[(f"modes: {{{name}: {value}}}", rf"modes.{name}={re.escape(value)}: {PHASE_RANGE}")
      for name in ("sit_down_s", "crouch_s", "landing_s", "stand_up_s", "recovery_s",
                   "max_thrust_s", "max_flight_s", "flight_retract_s", "airborne_s",
                   "touchdown_s")
      for value in ("0.0", "1e+300")],
    *[(f"modes: {{{name}: -1.0}}", rf"modes.{name}=-1.0: {LEG_RANGE}")
      for name in ("standing_leg_m", "crouch_leg_m", "takeoff_leg_m", "flight_leg_m",
                   "landing_leg_m")],
    ("modes: {crawl_leg_m: -1.0}", r"modes.crawl_leg_m=-1.0: allowed range \[0.0375, 0.2681\]"),
    ("modes: {force_filter_s: -0.001}", r"modes.force_filter_s=-0.001: allowed range \(0, 10\]"),
    ("modes: {force_filter_s: 0.0}", r"modes.force_filter_s=0.0: allowed range \(0, 10\]"),
    ("modes: {flight_kp: -1.0e+300}", r"modes.flight_kp=-1e\+300: allowed range \[0, 10000\]"),
    ("modes: {joint_kd: -1.0}", r"modes.joint_kd=-1.0: allowed range \[0, 1000\]"),
    ("modes: {airborne_fraction: 0.0}", r"modes.airborne_fraction=0.0: allowed range \(0, 1\]"),
    ("modes: {recovery_max_tilt_rad: 2.0}", r"modes.recovery_max_tilt_rad=2.0"),
    ("modes: {crawl_pendulum_rad: 3.0}", r"modes.crawl_pendulum_rad=3.0: allowed range "
                                         r"\[-1.2, 1.2\]"),
    ("modes: {step_reflex: {crouch_s: 1.0e-300}}",
     r"modes.step_reflex.crouch_s=1e-300: shorter than one controller tick "
     r"\(controllers.balance.dt_s=0.001\)"),
    ("robot: {motor: {rated_voltage_v: 0.0}}",
     r"robot.motor.rated_voltage_v=0.0: allowed range \(0, 10000\]"),
    ("controllers: {balance: {dt_s: 1.0e-9}}",
     r"controllers.balance.dt_s=1e-09: allowed range \[0.0001, 0.01\]"),
    ("controllers: {balance: {Q_diag: [1.0e-9, 1.0e-9, 1.0e-9, 1.0e-9, 1.0e-9, 1.0e-9, 1.0e-9,"
     " 1.0e-9], R_diag: [1.0e+9, 1.0e+9]}}",
     r"controllers.balance: Q_diag=\[1e-09, .*\] with R_diag=\[1e\+09, 1e\+09\] at "
     r"dt_s=0.001 gives no stabilising LQR at leg length 0.2 m"),
    ("terrain: {kind: step, start_x_m: 0.0}",
     r"terrain.start_x_m=0.0: the step \(x from 0 to 0.5 m\) lies under the robot"),
    ("terrain: {kind: slope, start_x_m: -1.0}", r"terrain.start_x_m=-1.0: the slope"),
])
def test_numbers_that_would_fail_in_the_run_are_refused(tmp_path, text, match):
    with pytest.raises(ConfigError, match=match) as err:
        load_config(_file(tmp_path, text + "\n"))
    assert "\n" not in str(err.value) and str(err.value).startswith(str(tmp_path))
    assert len(str(err.value)) < 400


@pytest.mark.parametrize("text, named", [
    ("modes: {force_filter_s: -0.001}", "modes.force_filter_s=-0.001"),  # was a "fall"
    ("controllers: {balance: {Q_diag: [1, 1, 1, 1, 1, 1, 1, 0]}}", "controllers.balance: "),
    ("terrain: {kind: step, start_x_m: 0.1}", "terrain.start_x_m=0.1"),  # fell at 0.0
])
def test_they_exit_2_on_simulate(tmp_path, text, named):
    path = _file(tmp_path, text + "\n")
    out = run_cli("simulate", str(path), "--json", "--duration", "0.05", timeout=120)
    _one_line_exit_2(out, str(path), named)
    assert out.stdout == ""


def test_the_design_rule_accepts_what_scipy_stabilises():
    """The rule (one DARE of Drake's, at 0.2 m) against scipy's own DARE on the same model:
    accepted exactly when scipy's gain makes every closed-loop eigenvalue less than 1 in
    magnitude (scipy raises where no stabilising solution exists)."""
    import numpy as np
    import scipy.linalg

    from diablo_drake.config.tree import design_problem
    from diablo_drake.control import design
    from diablo_drake.model import planar
    from diablo_drake.params import BalanceDesign

    nominal = BalanceDesign()
    A, B, _ = design.balance_state_space(planar.lumped_parameters(0.2))
    Ad, Bd = design.discretize_zoh(A, B, nominal.dt_s)
    Q0, R0 = np.array(nominal.Q_diag), np.array(nominal.R_diag)
    cases = [(Q0, R0), (Q0 / 100, R0 * 100), (Q0 * 100, R0 / 100), (np.r_[0.0, Q0[1:]], R0),
             (np.r_[Q0[:7], 0.0], R0), (np.r_[Q0[:6], 0.0, Q0[7]], R0), (np.zeros(8), R0),
             (np.full(8, 1e-9), np.full(2, 1e9))]
    for Q, R in cases:
        try:
            P = scipy.linalg.solve_discrete_are(Ad, Bd, np.diag(Q), np.diag(R))
            K = np.linalg.solve(np.diag(R) + Bd.T @ P @ Bd, Bd.T @ P @ Ad)
            stabilises = np.abs(np.linalg.eigvals(Ad - Bd @ K)).max() < 1.0
        except (np.linalg.LinAlgError, ValueError):
            stabilises = False
        accepted = design_problem(BalanceDesign(Q_diag=list(Q), R_diag=list(R))) is None
        assert accepted == stabilises, (Q, R)


def test_a_top_level_list_is_refused_even_with_overrides(tmp_path):
    path = _file(tmp_path, "- duration_s: 1.0\n")
    with pytest.raises(ConfigError, match=r"<top level>: expected a mapping with keys"):
        load_config(path, {"duration_s": 0.02})
    _one_line_exit_2(run_cli("simulate", str(path), "--set", "duration_s=0.02", timeout=60),
                     str(path), "<top level>: expected a mapping")


def test_a_config_changed_after_loading_is_checked_again():
    from diablo_drake.diagram import build_diablo_diagram
    from diablo_drake.simulation import DiabloSimulation

    config = load_config("balance")
    config.payload_kg = -50.0
    with pytest.raises(ConfigError, match=r"payload_kg=-50.0: allowed range \[0, 100\]"):
        DiabloSimulation(config)
    config = load_config("balance")
    config.robot.motor.rated_voltage_v = 0.0  # bus_voltage_v's range is 0.25 .. 1.25 x it
    with pytest.raises(ConfigError, match=r"robot.motor.rated_voltage_v=0.0: allowed range"):
        build_diablo_diagram(config)


def test_a_terrain_at_the_robots_bounds_loads():
    from diablo_drake.model.terrain import ROBOT_HALF_LENGTH_M, TerrainConfig

    ahead = load_config({"terrain": {"kind": "step", "start_x_m": ROBOT_HALF_LENGTH_M}})
    behind = load_config({"terrain": {"kind": "step", "start_x_m": -ROBOT_HALF_LENGTH_M - 0.5,
                                      "length_m": 0.5}})
    assert ahead.terrain.start_x_m == pytest.approx(0.371 / 2)  # Table I's length
    assert behind.terrain.length == 0.5
    with pytest.raises(ConfigError, match="TerrainConfig.start_x_m=0.0: the step"):
        TerrainConfig(kind="step", start_x_m=0.0)


# --------------------------------------------------------------------------------------------
# Inputs that would wait for ever
# --------------------------------------------------------------------------------------------
def test_a_fifo_or_a_device_is_not_read(tmp_path, capsys):
    import os

    fifo = tmp_path / "scenario.yaml"
    os.mkfifo(fifo)
    # nobody writes the FIFO: opened the usual way, each of these would wait for ever
    assert main(["simulate", str(fifo), "--quiet"]) == 2
    assert f"{fifo}: is a FIFO, not a regular file" in capsys.readouterr().err
    assert main(["simulate", "balance", "--params", str(fifo), "--quiet"]) == 2
    assert f"{fifo}: is a FIFO, not a regular file" in capsys.readouterr().err
    assert main(["analyze", "--params", "/dev/zero"]) == 2
    assert "/dev/zero: is a character device, not a regular file" in capsys.readouterr().err
    assert main(["simulate", str(tmp_path), "--quiet"]) == 2
    assert "is a folder, not a regular file" in capsys.readouterr().err
