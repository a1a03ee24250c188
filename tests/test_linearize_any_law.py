"""The closed-loop linearisation of a diagram with a law of the user's own: the neutral modes
come from the structure, not from declarations; a mode with |lambda| >= 1 is named.

The laws are written with the registration API (``ControllerSpec`` /
``default_controllers()`` / ``controllers=``), as ``examples/custom_controller.py`` does.
Independent checks: the full Phi's own eigenvalues (numpy) against the reported spectrum and
the named unstable mode; the definition of a neutral vector (Phi n = n) on every accepted one.
"""

from __future__ import annotations

import dataclasses as dc
from typing import ClassVar

import numpy as np
import pytest

import diablo_drake as dd
from diablo_drake.analysis import closed_loop as cl
from diablo_drake.control import design
from diablo_drake.params import DiabloParams
from diablo_drake.signals import COMMAND, ESTIMATE
from diablo_drake.systems import as_array, clamp

E, C = ESTIMATE.i, COMMAND.i


@dc.dataclass(frozen=True)
class MemorylessLQR:
    """u = u_trim + K (X_d - X) with no memory: no integrals, no position reference. With
    ``x_gain`` 0 it never reads the estimated x; otherwise it feeds ``x_gain`` times the
    design's position gain back against x = 0 (no reference)."""

    K: np.ndarray
    theta_trim: float
    tau_H_trim: float
    dt_s: float
    x_gain: float = 0.0
    output_name: ClassVar[str] = "torque"
    output_size: ClassVar[int] = 2
    memory_size: ClassVar[int] = 0
    output_fields: ClassVar[tuple] = ("tau_H", "tau_w")
    memory_fields: ClassVar[tuple] = ()

    def step(self, e, c, memory):
        error = [c[C["pitch"]] - e[E["pitch"]], self.theta_trim - e[E["pendulum"]], 0.0,
                 -e[E["pitch_rate"]], -e[E["pendulum_rate"]], c[C["speed"]] - e[E["speed"]]]
        u = [self.tau_H_trim, 0.0]
        for i in range(2):
            for j in (0, 1, 3, 4, 5):
                u[i] = u[i] + self.K[i, j] * error[j]
            if self.x_gain:
                u[i] = u[i] - self.x_gain * self.K[i, 2] * e[E["x"]]
        return as_array([clamp(ui, -34.0, 34.0) for ui in u]), []


def _specs(x_gain: float):
    def make(config):
        result = design.design_balance(0.20, DiabloParams(motor=config.robot.motor,
                                                          balance=config.controllers.balance))
        return MemorylessLQR(result.K, float(result.trim.q[1]), float(result.trim.u[0]),
                             result.dt_s, x_gain)

    specs = dd.default_controllers()
    specs["balance"] = dd.ControllerSpec(make, mixer_input="balance_torque")
    return specs


def _analysis(x_gain: float):
    sim = dd.DiabloSimulation(dd.load_config("balance"), controllers=_specs(x_gain))
    return sim.linearize()


@pytest.fixture(scope="module")
def memoryless():
    return _analysis(0.0)


def _check_neutral_vectors(analysis):
    Phi, n = analysis.Phi, len(analysis.state_names)
    for m in analysis.neutral_modes:
        r = (Phi - np.eye(n)) @ m.vector
        if m.jordan_of is not None:
            p = analysis.neutral_modes[m.jordan_of].vector
            r = r - p * (p @ r) / (p @ p)
        assert np.linalg.norm(r) <= cl.NEUTRAL_TOL * np.linalg.norm(m.vector), m.label


def test_memoryless_law_is_stable_with_no_declaration(memoryless):
    a = memoryless
    assert a.stable, a.modal.verdict()
    assert "(stable)" in repr(a)
    labels = [m.label for m in a.neutral_modes]
    # the law reads no x: the estimator's x offset is neutral as it stands, nothing completed
    x_offset = a.neutral_modes[labels.index("the estimator's x offset")]
    assert x_offset.completion == {}
    assert "balance.mem" not in " ".join(a.state_names)  # the law holds no memory
    # the built-in yaw law still declares its reference, and the completion finds it
    yaw = a.neutral_modes[labels.index("estimator yaw with the yaw reference")]
    assert set(yaw.completion) == {"yaw.mem.yaw_d"}
    np.testing.assert_allclose(yaw.completion["yaw.mem.yaw_d"], 1.0, atol=1e-9)
    _check_neutral_vectors(a)
    # independent: every eigenvalue of the full Phi outside the unit circle's 1e-6 band is
    # none; the ones on it are as many as the neutral modes
    lam = np.abs(np.linalg.eigvals(a.Phi))
    assert np.sum(lam > 1.0 + 1e-6) == 0
    assert np.sum(lam > 1.0 - 1e-7) == len(a.neutral_modes)


def test_x_feedback_against_no_reference_is_a_real_mode():
    """A law that holds x at 0 by the design's own position gain: the estimator's x offset
    is rejected (the balance reads it), and the loop is judged on that mode too."""
    a = _analysis(1.0)
    labels = [m.label for m in a.neutral_modes]
    assert not any("x offset" in label and "wheel" not in label for label in labels)
    rejected = {c.label: c for c in a.modal.rejected}
    assert "the estimator's x offset" in rejected
    assert "balance_controller" in rejected["the estimator's x offset"].reason
    assert rejected["the estimator's x offset"].residual > cl.NEUTRAL_TOL
    # by the definition: the shift of the estimated x moves the balance's held torque
    names = a.state_names
    shift = np.zeros(len(names))
    shift[names.index("estimator.estimate.x")], shift[names.index("estimator.filter.x0")] = 1, -1
    moved = (a.Phi - np.eye(len(names))) @ shift
    assert np.abs(moved[[names.index("balance.out.tau_H"), names.index("balance.out.tau_w")]]
                  ).max() > 1.0
    assert a.stable, a.modal.verdict()
    _check_neutral_vectors(a)


def test_unstable_loop_names_the_mode():
    """Positive position feedback, small enough to survive the 3 s settle: one real mode
    with |lambda| just above 1, named in the verdict with its largest state components."""
    a = _analysis(-0.05)
    assert not a.stable
    bad = a.modal.unaccounted
    assert len(bad) == 1
    # independent: the largest |lambda| of the full Phi (numpy) is that mode's
    lam = np.linalg.eigvals(a.Phi)
    top = lam[np.argmax(np.abs(lam))]
    assert abs(top - bad[0].eigenvalue) < 1e-9
    assert 1.0 < abs(top) < 1.001
    verdict = a.modal.verdict()
    assert verdict.startswith("NOT stable: 1 mode(s) with |lambda| >= 1 not accounted for")
    assert bad[0].label in verdict and "largest states" in verdict
    assert verdict in repr(a)
    # the mode is the position's: the estimated x is among its largest state entries
    assert "estimator.estimate.x" in bad[0].components


def test_report_of_a_custom_law_says_what_it_leaves_out(memoryless):
    """The sections of analyze --model 3d that apply; the design comparison and the margins
    at the balance torque assume the built-in two-output law, and a line says so."""
    r = memoryless.report_dict()
    assert "margins" not in r and "design_sagittal_modes" not in r
    assert "MemorylessLQR" in r["left_out"] and "built-in two-output balance law" in r["left_out"]
    text = cl.format_3d(r)
    for section in ("DIABLO 3D closed loop", "Neutral modes (|lambda| = 1, 16;",
                    "Every other mode: spectral radius", "Dominant modes:",
                    "Plant controllability:", "Left out: the design comparison"):
        assert section in text, section
    assert "Margins at the balance torque" not in text and "Design slow modes" not in text
    assert r["unaccounted_modes"] == [] and r["closed_loop_stable"] is True
    # a neutral mode's repr is one short line, its data in attributes
    mode = memoryless.neutral_modes[0]
    assert "\n" not in repr(mode) and len(repr(mode)) < 200
    assert mode.vector.shape == (len(memoryless.state_names),)


def test_controllability_repr_is_short():
    from diablo_drake.analysis.controllability import plant_controllability

    op = cl.operating_point(leg_length_m=0.20, settle_s=1.0)
    lin = cl.linearize_closed_loop(op.built, op.context)
    c = plant_controllability(op.built, lin)
    text = repr(c)
    assert "\n" not in text and len(text) < 300
    assert f"rank {c.rank}" in text and "8 uncontrollable (rollers)" in text
    assert c.A.shape == (41, 41) and c.as_dict()["rank"] == c.rank


@dc.dataclass(frozen=True)
class ReferenceLQR(MemorylessLQR):
    """MemorylessLQR with the design's position gain against its own reference x_d, which
    integrates the speed command, and no ``coordinates`` declaration at all."""

    memory_size: ClassVar[int] = 1
    memory_fields: ClassVar[tuple] = ("x_d",)

    def step(self, e, c, memory):
        (x_d,) = memory
        u, _ = MemorylessLQR.step(self, e, c, [])
        u = [u[i] + self.K[i, 2] * (x_d - e[E["x"]]) for i in range(2)]
        return as_array(u), [x_d + self.dt_s * c[C["speed"]]]


def test_an_undeclared_reference_is_found_by_the_completion():
    def make(config):
        result = design.design_balance(0.20, DiabloParams(motor=config.robot.motor,
                                                          balance=config.controllers.balance))
        return ReferenceLQR(result.K, float(result.trim.q[1]), float(result.trim.u[0]),
                            result.dt_s)

    specs = dd.default_controllers()
    specs["balance"] = dd.ControllerSpec(make, mixer_input="balance_torque")
    a = dd.DiabloSimulation(dd.load_config("balance"), controllers=specs).linearize()
    assert a.stable, a.modal.verdict()
    modes = {m.label: m for m in a.neutral_modes}
    mode = modes["balance.mem.x_d with the estimator's x offset"]
    assert set(mode.completion) == {"balance.mem.x_d"}
    np.testing.assert_allclose(mode.completion["balance.mem.x_d"], 1.0, atol=1e-6)
    assert "balance_controller only against its reference" in mode.reason
    _check_neutral_vectors(a)
