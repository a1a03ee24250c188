"""``DiabloEnv`` (``diablo_drake/DiabloBalance-v0``): gymnasium's checker, a standing episode,
seeding, a fall's termination, the action clamp and the optional-extra message."""

import subprocess
import sys
import warnings

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

import diablo_drake.gym as dgym  # noqa: E402  (after the skip: gymnasium is an extra)
from diablo_drake.signals import COMMAND, ESTIMATE  # noqa: E402

# check_env's advice that this env does not follow, on purpose: the action is in the robot's
# units and limits (wrap it in RescaleAction for [-1, 1]); the estimate's x and yaw are
# unbounded.
EXPECTED_WARNINGS = ("symmetric and normalized space", "observation space minimum value is "
                     "-infinity", "observation space maximum value is infinity")


@pytest.fixture(scope="module")
def env():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = dgym.DiabloEnv()
        env.reset(seed=0)  # the first build designs the gain schedules
    return env


def _no_meshcat(monkeypatch):
    """Make starting a Meshcat server, by either of pydrake's ways, fail the test."""
    import pydrake.geometry

    def refuse(*args, **kwargs):
        raise AssertionError("a Meshcat server was started")

    monkeypatch.setattr(pydrake.geometry, "StartMeshcat", refuse)
    monkeypatch.setattr(pydrake.geometry, "Meshcat", refuse)


def test_check_env_passes(monkeypatch):
    from gymnasium.utils.env_checker import check_env

    _no_meshcat(monkeypatch)  # check_env makes, resets and renders the human mode too
    env = gymnasium.make(dgym.ENV_ID)  # with a spec: the human (Meshcat) mode is checked too
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    unexpected = [str(w.message) for w in caught
                  if w.category is not DeprecationWarning
                  and not any(e in str(w.message) for e in EXPECTED_WARNINGS)]
    assert not unexpected, unexpected


def test_human_mode_starts_its_meshcat_at_the_first_step(monkeypatch):
    """Human mode: no server through reset and render; at the first step one Meshcat, drawn
    by the diagram, and the same episode as without a view."""
    import pydrake.geometry

    started = []
    real = pydrake.geometry.StartMeshcat

    def start():
        started.append(real())
        return started[-1]

    monkeypatch.setattr(pydrake.geometry, "StartMeshcat", start)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        human = gymnasium.make(dgym.ENV_ID, render_mode="human", time_step=0.02)
        plain = gymnasium.make(dgym.ENV_ID, time_step=0.02)
    obs_h, _ = human.reset(seed=5)
    obs_p, _ = plain.reset(seed=5)
    assert human.render() is None and not started
    np.testing.assert_array_equal(obs_h, obs_p)
    action = human.unwrapped.neutral_action()
    for _ in range(3):
        obs_h, reward_h = human.step(action)[:2]
        obs_p, reward_p = plain.step(action)[:2]
        np.testing.assert_array_equal(obs_h, obs_p)
        assert reward_h == reward_p
    assert len(started) == 1 and human.unwrapped.meshcat is started[0]
    assert human.unwrapped.built.visualizer is not None
    assert plain.unwrapped.meshcat is None and plain.unwrapped.built.visualizer is None
    human.render()
    human.reset(seed=6)
    human.step(action)
    assert len(started) == 1 and human.unwrapped.built.visualizer is not None


def test_make_by_id_and_with_the_module_prefix():
    env = gymnasium.make(dgym.ENV_ID, time_step=0.02)
    assert isinstance(env.unwrapped, dgym.DiabloEnv)
    assert env.unwrapped.controller_periods_per_step == 20
    obs, info = env.reset(seed=1)
    assert obs.shape == (ESTIMATE.size,) and info["seed"] == 1
    obs, reward, terminated, truncated, _ = env.step(env.unwrapped.neutral_action())
    assert 0.0 <= reward <= 1.0 and not terminated and not truncated
    env2 = gymnasium.make(f"diablo_drake.gym:{dgym.ENV_ID}")
    assert env2.spec.entry_point == "diablo_drake.gym:DiabloEnv"


def test_spaces_are_the_robots_limits(env):
    low, high = env.action_space.low, env.action_space.high
    np.testing.assert_allclose(high[[0, 2, 3]], [2.15, 0.2681, 0.5], atol=0.005)
    np.testing.assert_allclose(low[[0, 2, 3]], [-2.15, 0.06, -0.5], atol=0.005)
    assert high[1] == pytest.approx(8.9, abs=0.05) and low[1] == -high[1]
    assert env.observation_space.shape == (ESTIMATE.size,)


def test_standing_still_keeps_it_up(env):
    obs, _ = env.reset(seed=4)
    action = np.array([0.0, 0.0, 0.20, 0.0])
    rewards = []
    for _ in range(50):  # 0.5 s, before the episode's push (in 2.5 .. 7.5 s)
        obs, reward, terminated, truncated, info = env.step(action)
        assert not terminated and not truncated
        rewards.append(reward)
    assert info["time_s"] == pytest.approx(0.5)
    assert not info["fell"] and not info["safe_mode"]
    assert abs(obs[ESTIMATE["pitch"]]) < 0.1 and abs(obs[ESTIMATE["pendulum"]]) < 0.5
    assert np.mean(rewards) > 0.5  # this draw's robot (noise x2.9, 8 ms delay) sways


def test_the_nominal_robot_standing_still_earns_the_full_reward():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = dgym.DiabloEnv(variations=False, time_step=0.02)
    env.reset(seed=4)
    rewards = [env.step(env.neutral_action())[1] for _ in range(50)]  # 1 s
    assert np.mean(rewards) > 0.95 and min(rewards) > 0.8


def test_reset_seed_is_the_monte_carlo_run(env):
    from diablo_drake.analysis import montecarlo

    first, info = env.reset(seed=7)
    assert info["seed"] == 7 and env.draw == montecarlo.draw(7, env.episode_s)
    assert env.config.robot.head_mass_scale == env.draw.head_mass_scale
    again, _ = env.reset(seed=7)
    np.testing.assert_array_equal(first, again)
    other, _ = env.reset(seed=8)
    assert not np.array_equal(first, other)
    # no seed: the next one from env.np_random, so a seeded sequence repeats
    env.reset(seed=7)
    a = env.reset()[0], env.seed_value
    env.reset(seed=7)
    b = env.reset()[0], env.seed_value
    np.testing.assert_array_equal(a[0], b[0])
    assert a[1] == b[1] != 7


def test_a_fall_terminates_the_episode():
    from diablo_drake.config import load_config

    shove = load_config("balance", {"pushes": [{"t": 0.2, "duration_s": 0.2,
                                                 "force_n": [250.0, 0.0, 0.0]}]})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = dgym.DiabloEnv(shove, variations=False, time_step=0.02)
    env.reset(seed=0)
    for _ in range(100):
        _, reward, terminated, truncated, info = env.step(env.neutral_action())
        if terminated or truncated:
            break
    assert terminated and not truncated
    assert info["fell"] and "1.2 rad" in info["fall_reason"] and reward == 0.0
    assert info["time_s"] < 1.5


def test_truncates_at_the_episode_length():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = dgym.DiabloEnv(episode_s=0.05, time_step=0.01, variations=False)
    env.reset(seed=0)
    ends = [env.step(env.neutral_action())[3] for _ in range(5)]
    assert ends == [False] * 4 + [True]


def test_action_is_clamped_into_the_command_layout():
    from pydrake.systems.framework import BasicVector  # noqa: F401  (pydrake first)

    low, high = np.array([-2.0, -8.0, 0.06, -0.5]), np.array([2.0, 8.0, 0.2681, 0.5])
    system = dgym.ActionToCommand(low, high)
    context = system.CreateDefaultContext()
    system.get_input_port().FixValue(context, [5.0, -20.0, 0.30, 0.1])
    out = system.get_output_port().Eval(context)
    assert out.shape == (COMMAND.size,)
    assert [out[COMMAND[k]] for k in ("speed", "yaw_rate", "leg_length", "pitch")] == \
        [2.0, -8.0, 0.2681, 0.1]
    assert out[COMMAND["mode_request"]] == -1.0 and out[COMMAND["roll"]] == 0.0


def test_bad_arguments_are_errors(env):
    with pytest.raises(ValueError, match="time_step"):
        dgym.DiabloEnv(time_step=0.0015)
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=2**32)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step([np.nan, 0.0, 0.2, 0.0])
    with pytest.raises(ValueError, match=r"^DiabloEnv: episode_s=-1\.0: allowed range"):
        dgym.DiabloEnv(episode_s=-1.0)


def test_without_gymnasium_the_error_names_the_extra():
    code = ("import sys; sys.modules['gymnasium'] = None\n"
            "import diablo_drake, diablo_drake.simulation, diablo_drake.cli\n"
            "try:\n    import diablo_drake.gym\nexcept ImportError as e:\n    print(e)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert "pip install 'diablo-drake[gym]'" in out.stdout
