"""The 2D design model against independent computations: a symbolic Lagrangian, Drake's
MultibodyPlant, and Drake's Linearize of our TemplateSystem."""

import numpy as np
import pytest
from pydrake.symbolic import Evaluate, Jacobian, Variable
from pydrake.systems.primitives import Linearize

from diablo_drake.model import planar
from diablo_drake.model.planar_multibody import linearize_planar_multibody

LEG_LENGTHS = [0.06, 0.12, 0.20, 0.2681]


def _lagrangian_residual_terms(p):
    """Symbolic M and h from T and V written out here, independently of planar._bodies."""
    from pydrake.symbolic import cos, sin

    q = np.array([Variable("gamma"), Variable("theta"), Variable("x")])
    v = np.array([Variable("gd"), Variable("td"), Variable("xd")])
    gamma, theta, x = q
    LM = p.L - p.L_w
    # head CoM: hip + R_y(gamma) l (cos phi, sin phi) in (x, z)
    cx, cz = p.l * np.cos(p.phi), p.l * np.sin(p.phi)
    head = np.array([x + p.L * sin(theta) + cx * cos(gamma) + cz * sin(gamma),
                     p.L * cos(theta) - cx * sin(gamma) + cz * cos(gamma)])
    rod = np.array([x + LM * sin(theta), LM * cos(theta)])

    def dot(a, b):  # object-array matmul trips numpy's float warnings; sum by hand
        return sum(ai * bi for ai, bi in zip(a, b, strict=True))

    vel = {k: [dot(row, v) for row in Jacobian(pos, q)] for k, pos in (("head", head),
                                                                      ("rod", rod))}
    T = (0.5 * p.m_wheel * v[2] ** 2 + 0.5 * p.I_wheel * (v[2] / p.R) ** 2
         + 0.5 * p.m_leg * dot(vel["rod"], vel["rod"]) + 0.5 * p.I_leg * v[1] ** 2
         + 0.5 * p.m_head * dot(vel["head"], vel["head"]) + 0.5 * p.I_head * v[0] ** 2)
    V = p.g * (p.m_leg * rod[1] + p.m_head * head[1])
    dT_dv = Jacobian(np.array([T]), v).flatten()
    M = Jacobian(dT_dv, v)
    # d/dt dT/dv = M a + (d dT/dv / dq) v;  h = that v-term - dT/dq + dV/dq
    dT_dq = Jacobian(np.array([T]), q).flatten()
    dV_dq = Jacobian(np.array([V]), q).flatten()
    h = np.array([dot(row, v) - a + b
                  for row, a, b in zip(Jacobian(dT_dv, q), dT_dq, dV_dq, strict=True)])
    return q, v, M, h


@pytest.mark.parametrize("leg_length", [0.08, 0.2681])
def test_eom_matches_symbolic_lagrangian(leg_length):
    p = planar.lumped_parameters(leg_length)
    q, v, M_sym, h_sym = _lagrangian_residual_terms(p)
    rng = np.random.default_rng(1)
    for _ in range(5):
        qv, vv = rng.uniform(-1, 1, 3), rng.uniform(-3, 3, 3)
        env = dict(zip(q, qv, strict=True)) | dict(zip(v, vv, strict=True))
        np.testing.assert_allclose(Evaluate(M_sym, env), planar.mass_matrix(qv, p), atol=1e-12)
        np.testing.assert_allclose(
            Evaluate(h_sym, env).flatten(), planar.bias_vector(qv, vv, p), atol=1e-10
        )


@pytest.mark.parametrize("leg_length", LEG_LENGTHS)
@pytest.mark.parametrize("pitch", [0.0, 1.0])
def test_linearisation_matches_drake_multibody(leg_length, pitch):
    p = planar.lumped_parameters(leg_length)
    A, B, eq = planar.linearize_first_order(p, pitch)
    A_mbp, B_mbp, xdot = linearize_planar_multibody(p, eq.q, eq.u)
    assert np.abs(xdot).max() < 1e-9  # the trim is an equilibrium of Drake's model too
    assert np.abs(A - A_mbp).max() <= 1e-6 * np.abs(A_mbp).max()
    assert np.abs(B - B_mbp).max() <= 1e-6 * np.abs(B_mbp).max()


@pytest.mark.parametrize("leg_length", [0.06, 0.20])
def test_template_system_linearize_matches(leg_length):
    p = planar.lumped_parameters(leg_length)
    system = planar.PlanarDiablo(p)
    assert system.ToAutoDiffXd() is not None and system.ToSymbolic() is not None
    context = system.CreateDefaultContext()
    A, B, eq = planar.linearize_first_order(p)
    context.SetContinuousState(np.concatenate([eq.q, np.zeros(3)]))
    system.get_input_port(0).FixValue(context, eq.u)
    lin = Linearize(system, context)
    A_mbp, B_mbp, _ = linearize_planar_multibody(p, eq.q, eq.u)
    assert np.abs(lin.A() - A_mbp).max() <= 1e-6 * np.abs(A_mbp).max()
    assert np.abs(lin.B() - B_mbp).max() <= 1e-6 * np.abs(B_mbp).max()
    np.testing.assert_allclose(lin.C(), np.eye(6))


def test_nonlinear_simulation_conserves_energy():
    """Unforced, the nonlinear model from a tilt must conserve T + V (integration check)."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    p = planar.lumped_parameters(0.2)
    builder = DiagramBuilder()
    plant = builder.AddSystem(planar.PlanarDiablo(p))
    zero = builder.AddSystem(ConstantVectorSource(np.zeros(2)))
    builder.Connect(zero.get_output_port(), plant.get_input_port(0))
    diagram = builder.Build()
    sim = Simulator(diagram)
    ctx = plant.GetMyContextFromRoot(sim.get_mutable_context())
    x0 = np.array([0.3, 0.2, 0.0, 0.0, 0.5, 0.1])
    ctx.SetContinuousState(x0)

    def energy(x):
        q, v = x[:3], x[3:]
        LM = p.L - p.L_w
        psi = q[0] - p.phi
        z_head = p.L * np.cos(q[1]) - p.l * np.sin(psi)
        V = p.g * (p.m_leg * LM * np.cos(q[1]) + p.m_head * z_head)
        return 0.5 * v @ planar.mass_matrix(q, p) @ v + V

    sim.get_mutable_integrator().set_target_accuracy(1e-9)
    sim.AdvanceTo(0.5)
    x1 = ctx.get_continuous_state_vector().CopyToVector()
    assert abs(energy(x1) - energy(x0)) < 1e-6 * abs(energy(x0))
    assert np.abs(x1 - x0).max() > 0.05  # it did move


def test_trim_puts_com_over_wheel():
    p = planar.lumped_parameters(0.2)
    for pitch in (0.0, 0.5, 1.0):
        eq = planar.trim(p, pitch)
        gamma, theta, _ = eq.q
        x_head = p.L * np.sin(theta) + p.l * np.cos(gamma - p.phi)
        x_leg = (p.L - p.L_w) * np.sin(theta)
        assert abs(p.m_head * x_head + p.m_leg * x_leg) < 1e-12
        np.testing.assert_allclose(planar.bias_vector(eq.q, np.zeros(3), p),
                                   planar.input_matrix(p) @ eq.u, atol=1e-12)


def test_lumped_masses_add_up_to_the_robot():
    p = planar.lumped_parameters(0.2)
    assert p.m_head + p.m_leg + p.m_wheel == pytest.approx(22.90, abs=1e-3)
    assert p.L_w > 0 and p.l > 0 and p.I_leg > 0
