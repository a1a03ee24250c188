"""The step reflex (control/step_reflex.py) and small steps (issue 14.3), checked on physical
outcomes: the wheels end beyond the step's far side (truth), nothing fell, and the hop was
taken only where the wheels cannot climb; plus the airborne decision's IMU gate."""

import numpy as np
import pytest
from test_modes import (
    L_LINK,
    M_U,
    WEIGHT,
    _command,
    _estimate,
    _initial,
    _manager_step,
    _standing_torque,
)

from diablo_drake import DiabloSimulation, load_config
from diablo_drake.control.modes import MODE, MODE_STATE, ModeConfig, ModeManager
from diablo_drake.control.step_reflex import StepReflexConfig, edge_detected, speed_loss
from diablo_drake.signals import IMU


def _run(scenario, overrides=None):
    config = load_config(scenario, overrides=overrides or {})
    result = DiabloSimulation(config).run(config.duration_s)
    terrain = config.terrain
    far_side = terrain.start_x_m + terrain.length
    return result, result.columns(), far_side


def test_speed_loss_and_onset():
    cfg = StepReflexConfig()
    assert speed_loss(cfg, 1.0, 0.25) == pytest.approx(0.75)
    assert speed_loss(cfg, -1.0, -0.25) == pytest.approx(0.75)  # driving backwards
    assert speed_loss(cfg, 0.1, 0.0) == 0.0  # not driving: no reflex
    # an impact: the loss within a few ms of being on speed, the head pitching forward
    assert edge_detected(cfg, 0.7, 1.0, 0.3, since_on_speed_s=0.006)
    # the same loss built up over a slow climb, or without the head pitching over
    assert not edge_detected(cfg, 0.7, 1.0, 0.3, since_on_speed_s=0.12)
    assert not edge_detected(cfg, 0.7, 1.0, -0.3, since_on_speed_s=0.006)
    assert not edge_detected(cfg, 0.3, 1.0, 0.3, since_on_speed_s=0.006)


def test_airborne_needs_the_imu_to_agree():
    """Unloaded legs with the accelerometer reading the edge's braking (0.45 g): not
    airborne; the same legs in free fall (0 g) or held up by a hand (1.2 g, the legs
    holding the hanging wheels up): airborne."""
    def airborne_after(accel_g, leg_force_n=0.0):
        manager = ModeManager(ModeConfig(), L_LINK, M_U, WEIGHT)
        state = _initial(manager)
        imu = np.zeros(IMU.size)
        imu[IMU["accel_z"]] = accel_g * 9.81
        for k in range(60):
            state = _manager_step(manager, state, _estimate(), _command(),
                                  _standing_torque(0.2, leg_force_n), imu, t=0.001 * k)
        return state[MODE_STATE["airborne"]] > 0.5

    assert not airborne_after(0.45)
    assert airborne_after(0.0)
    assert airborne_after(1.2, -M_U * 1.2 * 9.81)


@pytest.mark.slow
@pytest.mark.parametrize("start_x_m", [1.2, 1.5, 2.0, 2.6])
def test_obstacle_crossed_by_the_reflex_from_any_start(start_x_m):
    """The 8 cm step at 1 m/s, no jump commanded: the reflex fires at the edge and the robot
    ends on the flat beyond it, balancing."""
    result, cols, far_side = _run("obstacle", {"terrain": {"start_x_m": start_x_m},
                                               "duration_s": 6.0})
    assert all(p.mode is None for p in result.config.commands)  # the operator asks nothing
    assert not result.fell, result.metrics["fell_reason"]
    assert np.any(cols["step_reflex"] > 0.5)
    fired = cols["t"][np.argmax(cols["step_reflex"] > 0.5)]
    # it fired at the edge: the wheels' true position within a wheel radius of it
    x_fire = cols["x_m"][np.argmax(cols["step_reflex"] > 0.5)]
    assert start_x_m - 0.0935 - 0.02 < x_fire < start_x_m, (fired, x_fire)
    assert cols["x_m"][-1] > far_side + 0.3
    assert round(cols["mode"][-1]) == MODE["balance"]


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["step-2cm", "step-3cm"])
@pytest.mark.parametrize("speed", [0.5, 0.8, 1.0])
def test_small_steps_rolled_over_without_a_hop(scenario, speed):
    commands = [{"t": 0.0, "speed_mps": 0.0, "yaw_rate_radps": 0.0, "leg_length_m": 0.20,
                 "pitch_rad": 0.0, "roll_rad": 0.0, "split_rad": 0.0},
                {"t": 0.2, "speed_mps": 0.0}, {"t": 1.7, "speed_mps": speed}]
    # long enough to roll down the far side and 0.3 m on at the slowest speed
    duration = 1.7 + 1.0 + (1.5 + 0.5 + 0.3) / speed
    result, cols, far_side = _run(scenario, {"commands": commands, "duration_s": duration})
    assert not result.fell, result.metrics["fell_reason"]
    assert not np.any(cols["step_reflex"] > 0.5)  # climbed, not hopped
    assert cols["x_m"][-1] > far_side + 0.3
