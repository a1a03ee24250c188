"""The gyro's bias, refined while the robot stands still, keeps its heading (issue 13)."""

import numpy as np
import pytest

import diablo_drake as dd


def _bias(sim):
    est = sim.built.systems["estimator"]
    values = est.GetMyContextFromRoot(sim.context).get_discrete_state(
        est.filter_state).CopyToVector()
    return values[7:8]


def test_the_z_bias_is_found_from_the_wheels():
    """A 0.005 rad/s z bias (the gyro's own noise on top): the estimate converges to it in
    a few time constants, where the gyro alone, inside the yaw loop, could not see it."""
    cfg = dd.load_config("balance", {"sensors": {"imu_bias": [0.0, 0.0, 0.005, 0, 0, 0]}},
                         warn=False)
    sim = dd.DiabloSimulation(cfg)
    result = sim.run(8.0)
    assert _bias(sim)[0] == pytest.approx(0.005, abs=0.001)
    yaw = np.unwrap(result.truth["yaw"])
    late = result.times > 6.0  # after convergence: the heading holds
    turned = yaw[late][-1] - yaw[late][0]
    assert abs(turned) < 0.005  # 2 s at the uncorrected 0.005 rad/s would be 0.01 rad


def test_without_refinement_the_heading_drifts():
    cfg = dd.load_config("balance", {"sensors": {"imu_bias": [0.0, 0.0, 0.005, 0, 0, 0]},
                                     "estimator": {"gyro_bias_time_constant_s": 0.0}},
                         warn=False)
    m = dd.DiabloSimulation(cfg).run(8.0).metrics
    # the yaw loop cancels the biased reading: the robot turns at about -0.005 rad/s
    assert m["heading_drift_radpm"] == pytest.approx(-0.3, abs=0.08)


@pytest.mark.slow
def test_balance_keeps_its_heading_for_a_minute():
    m = dd.DiabloSimulation(dd.load_config("balance", {"duration_s": 60.0}, warn=False)
                            ).run().metrics
    assert not m["fell"]
    assert abs(m["heading_drift_radpm"]) < 0.02  # was -0.19 rad/min before the refinement
