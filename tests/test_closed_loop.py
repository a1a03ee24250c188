"""The whole diagram linearised about standing balance, and the 3D plant's controllability.

Independent checks: the AutoDiff Jacobian against central finite differences of the double
diagram's own discrete update; the sagittal modes against ``eig(Ad - Bd K)`` of the 2D
design model; the named uncontrollable modes against the definition (a left eigenvector of
the plant's A that B cannot reach).
"""

import json
import subprocess
import sys

import numpy as np
import pytest

from diablo_drake.analysis import closed_loop as cl
from diablo_drake.analysis.controllability import plant_controllability
from diablo_drake.control import design
from diablo_drake.params import DiabloParams

LEG = 0.20


@pytest.fixture(scope="module")
def standing():
    op = cl.operating_point(DiabloParams(), LEG)
    lin = cl.linearize_closed_loop(op.built, op.context)
    return op, lin


@pytest.fixture(scope="module")
def modal(standing):
    op, lin = standing
    return cl.modal_analysis(op.built, lin)


def test_fixed_point_is_a_fixed_point(standing):
    op, lin = standing
    assert np.abs(lin.residual).max() < 1e-9, op.max_residual_state
    # a fixed point of the balancing robot: standing still, upright, at the commanded length
    x = lin.x_star[lin.slices["plant"]]
    nq = op.built.plant.num_positions()
    assert np.abs(x[nq:]).max() < 1e-6


def test_jacobian_matches_finite_differences(standing):
    op, lin = standing
    context = op.built.diagram.CreateDefaultContext()
    context.SetTime(lin.time_s)
    rng = np.random.default_rng(3)
    h = 1e-6
    for _ in range(4):
        d = rng.standard_normal(len(lin.x_star))
        d /= np.linalg.norm(d)
        cl.set_state(context, lin.x_star + h * d)
        f_plus = cl.step(op.built, context)
        cl.set_state(context, lin.x_star - h * d)
        f_minus = cl.step(op.built, context)
        fd = (f_plus - f_minus) / (2 * h)
        np.testing.assert_allclose(lin.Phi @ d, fd, atol=2e-5 * max(1.0, np.abs(fd).max()))


def test_neutral_directions_are_invariant(modal):
    # 16: the quaternion norm, base x and y, heading, the estimator's yaw with the yaw
    # reference, two wheel angles with the x offset, x_d with that offset, four rollers'
    # angles and rates. (19 until the memoryless height, roll and split laws stopped holding
    # a one-entry dummy memory group: their three "unused memory slot" modes went with it.)
    assert len(modal.neutral) == 16, [m.label for m in modal.neutral]
    assert modal.invariance_error < 1e-9
    for mode in modal.neutral:
        assert mode.residual < cl.NEUTRAL_TOL, mode.label
    np.testing.assert_allclose(np.abs(modal.neutral_eigenvalues), 1.0, atol=1e-6)


def test_base_position_reasons_are_each_axis_own(modal):
    from diablo_drake.signals import ESTIMATE

    reasons = {m.label: m.reason for m in modal.neutral if m.label.startswith("base position")}
    assert set(reasons) == {"base position x", "base position y"}
    assert "x" in ESTIMATE.names and "y" not in ESTIMATE.names  # what the reasons say
    assert "estimate's x" in reasons["base position x"]
    assert "estimate has no y" in reasons["base position y"]
    assert "x enters" not in reasons["base position y"]


def test_closed_loop_is_stable(modal, standing):
    _, lin = standing
    assert modal.spectral_radius < 1.0 - cl.STABILITY_MARGIN
    # deflation accounted for every state: neutral + others = the whole state
    assert len(modal.modes) + len(modal.neutral) == len(lin.x_star)
    # and the full spectrum agrees with the deflated one (the neutral part sits at 1)
    full = np.sort(np.abs(np.linalg.eigvals(lin.Phi)))
    assert np.sum(full > 1.0 + 1e-6) == 0


def test_design_loop_with_pipeline_delay_matches_design():
    """Two ticks of delay at 1 kHz (estimate held, torque held) move the slow design modes by
    under 1 %: the pipeline alone cannot explain a larger 3D-vs-design gap."""
    result = design.design_balance(LEG, DiabloParams())
    dt = result.dt_s
    delayed = np.log(np.linalg.eigvals(cl.delayed_design_loop(result)).astype(complex)) / dt
    for z in np.linalg.eigvals(result.Ad - result.Bd @ result.K):
        if abs(z) > cl.SLOW_MODE_MAGNITUDE:
            s = np.log(complex(z)) / dt
            assert np.min(np.abs(delayed - s)) / abs(s) < 0.01


@pytest.mark.parametrize("gyro_only", [False, True])
def test_sagittal_modes_match_the_design_model(gyro_only):
    """The slow sagittal modes of the whole 3D diagram lie within the documented tolerance of
    eig(Ad - Bd K); with the attitude filter taken out the tolerance is the relative part only.
    """
    params = DiabloParams()
    overrides = {"estimator": {"attitude_time_constant_s": 1e9}} if gyro_only else None
    op = cl.operating_point(params, LEG, config_overrides=overrides)
    lin = cl.linearize_closed_loop(op.built, op.context)
    modes = cl.modal_analysis(op.built, lin).modes
    result = design.design_balance(LEG, params)
    tau = None if gyro_only else op.built.config.estimator.attitude_time_constant_s
    matches = cl.compare_with_design(modes, result, tau)
    assert len(matches) >= 5
    for m in matches:
        assert m["within_tolerance"], m
    # the two integrator modes are the design's to 1 %
    slowest = sorted(matches, key=lambda m: abs(complex(*m["design_rad_s"])))[:2]
    for m in slowest:
        assert m["relative_error"] < 0.01


def test_plant_uncontrollable_modes_are_input_blind(standing):
    op, lin = standing
    c = plant_controllability(op.built, lin)
    assert c.equilibrium_residual < 1e-9
    labels = {u["label"] for u in c.uncontrollable}
    assert c.rank == c.reduced_dimension - len(c.uncontrollable)
    # the free rollers: 4 angles and 4 rates, nothing else
    assert len(c.uncontrollable) == 8
    assert all(u["group"] == "rollers" for u in c.uncontrollable), labels
    # definition on the full plant: a roller's absolute spin about its axle (joint rate plus
    # the head's angular velocity along the axle) is a left eigenvector of A (eigenvalue 1)
    # with a zero input row.
    plant, h = op.built.plant, op.built.robot
    nq = plant.num_positions()
    context = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(context, lin.x_star[lin.slices["plant"]])
    head = h.base_joint.child_body()
    axle_W = plant.EvalBodyPoseInWorld(context, head).rotation().matrix() @ [0.0, 1.0, 0.0]
    w0 = nq + h.base_joint.velocity_start()
    for joint in ("front_left_roller", "rear_right_roller"):
        e = np.zeros(c.A.shape[0])
        e[nq + h.joints[joint].velocity_start()] = 1.0
        e[w0:w0 + 3] = axle_W
        np.testing.assert_allclose(e @ c.A, e, atol=1e-9)
        assert np.abs(e @ c.B).max() < 1e-12
    # and the actuated directions are reachable: every PBH margin outside the rollers' 1
    for row in c.pbh:
        z = complex(*row["eigenvalue"])
        if abs(z - 1.0) > 1e-6:
            assert row["uncontrollable_count"] == 0, row


def test_cli_analyze_3d_json():
    done = subprocess.run([sys.executable, "-m", "diablo_drake", "analyze", "--model", "3d",
                           "--json"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)  # progress (tests/test_progress.py) went to stderr
    assert "analyze --model 3d: 6/6 stages, done" in done.stderr
    for key in ("closed_loop_spectral_radius", "closed_loop_stable",
                "closed_loop_dominant_eigenvalues", "neutral_modes", "design_sagittal_modes",
                "plant_controllability", "leg_length_m"):
        assert key in report
    assert report["closed_loop_stable"] is True
    assert report["plant_controllability"]["rank"] < report["plant_controllability"][
        "reduced_dimension"]
    # the built-in balance law: every section, nothing left out (ClosedLoopAnalysis.report
    # formats the same dict for any diagram)
    text = cl.format_3d(report)
    for section in ("Neutral modes", "Design slow modes vs the 3D loop", "Plant "
                    "controllability", "Margins at the balance torque"):
        assert section in text
    assert "Left out" not in text and report["unaccounted_modes"] == []


def test_linearize_refuses_the_simulation_build():
    from diablo_drake.diagram import build_diablo_diagram

    built = build_diablo_diagram(cl.standing_config(leg_length_m=LEG))
    with pytest.raises(cl.ClosedLoopError, match="linearization"):
        cl.linearize_closed_loop(built, built.diagram.CreateDefaultContext())


def test_diagram_loop_broken_at_the_balance_torque(standing, modal):
    """Closing the broken 3D loop gives back the closed loop's spectrum (the neutral modes
    deflated), and each channel's gain interval is confirmed by eigenvalues."""
    from diablo_drake.analysis.margins import (
        channel_loop,
        diagram_loop,
        gain_interval_by_eigenvalues,
        siso_margins,
    )

    op, lin = standing
    loop = diagram_loop(op.built, lin)
    closed = np.sort(np.abs(np.linalg.eigvals(loop.closed())))[::-1]
    expected = np.sort([m.magnitude for m in modal.modes])[::-1]
    # held entries that carry no derivative are eigenvalues at 0, several of them: a
    # double one moves by about sqrt(machine epsilon) (1e-8) under rounding
    np.testing.assert_allclose(closed, expected, atol=1e-8)
    for i in range(2):
        m = siso_margins(channel_loop(loop, i))
        assert m.gain_margin[0] < 1.0 < m.gain_margin[1]
        assert all(gain_interval_by_eigenvalues(loop, i, *m.gain_margin))
        assert m.phase_margin_deg > 30.0  # a well-damped loop, as the 2D design's
