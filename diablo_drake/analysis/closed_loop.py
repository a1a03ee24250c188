"""Closed-loop linearisation of the whole DIABLO diagram about standing balance.

Every periodic event of the diagram (plant 1 ms, estimator and controllers 1 ms) shares one
period, so one call of ``EvalUniquePeriodicDiscreteUpdate`` is the closed loop's one-tick
map ``x_{k+1} = f(x_k)`` over the concatenation of every discrete state group (plant,
estimator filter and held estimate, each controller's held output and memory, named as the
systems declare them: :mod:`~diablo_drake.analysis.linearization`). Drake's
``Linearize`` refuses several discrete groups, so we AutoDiff through that map instead:
``Phi = d f / d x`` at the balancing fixed point.

The pieces, re-exported here (this module is the closed loop's API):

* the fixed point: settled in simulation, polished by Newton steps
  (:mod:`~diablo_drake.analysis.fixed_point`);
* the neutral modes (|lambda| = 1), from structural symmetries completed over the
  controllers' state, never from |lambda| alone (:mod:`~diablo_drake.analysis.neutral`);
* the other modes, labelled by participation, and the verdict that names any mode with
  |lambda| >= 1 (:mod:`~diablo_drake.analysis.modal`);
* the input-output model: named inputs and outputs, B, C, D, deflation, Drake and
  python-control forms (:mod:`~diablo_drake.analysis.io_model`);
* the report of ``analyze --model 3d`` (:func:`report_dict` here, the text
  :func:`~diablo_drake.analysis.report.format_3d`).
"""

from __future__ import annotations

import dataclasses as dc
import time

import numpy as np

from diablo_drake.analysis.design_compare import RELATIVE_TOLERANCE as RELATIVE_TOLERANCE
from diablo_drake.analysis.design_compare import SLOW_MODE_MAGNITUDE as SLOW_MODE_MAGNITUDE
from diablo_drake.analysis.design_compare import compare_with_design
from diablo_drake.analysis.fixed_point import DRIFT_RESIDUAL as DRIFT_RESIDUAL
from diablo_drake.analysis.fixed_point import OperatingPoint, _copy_state_by_name, operating_point
from diablo_drake.analysis.fixed_point import standing_config as standing_config
from diablo_drake.analysis.io_model import (
    LinearModel,
    SignalError,
    io_jacobians,
    parse_inputs,
    parse_outputs,
)
from diablo_drake.analysis.linearization import ClosedLoopError as ClosedLoopError
from diablo_drake.analysis.linearization import ClosedLoopLinearization, linearize_closed_loop
from diablo_drake.analysis.linearization import Coordinates as Coordinates
from diablo_drake.analysis.linearization import get_state as get_state
from diablo_drake.analysis.linearization import held_groups as held_groups
from diablo_drake.analysis.linearization import physical_coordinates as physical_coordinates
from diablo_drake.analysis.linearization import set_state as set_state
from diablo_drake.analysis.linearization import state_layout as state_layout
from diablo_drake.analysis.linearization import step as step
from diablo_drake.analysis.margins import delayed_design_loop as delayed_design_loop
from diablo_drake.analysis.modal import COMPONENT_COUNT as COMPONENT_COUNT
from diablo_drake.analysis.modal import STABILITY_MARGIN as STABILITY_MARGIN
from diablo_drake.analysis.modal import ModalAnalysis, Mode, modal_analysis
from diablo_drake.analysis.neutral import NEUTRAL_TOL as NEUTRAL_TOL
from diablo_drake.analysis.neutral import NeutralMode as NeutralMode
from diablo_drake.analysis.neutral import RejectedCandidate as RejectedCandidate
from diablo_drake.analysis.neutral import neutral_analysis as neutral_analysis
from diablo_drake.analysis.neutral import neutral_directions as neutral_directions
from diablo_drake.analysis.report import format_3d

# --------------------------------------------------------------------------------------------
# `diablo-drake analyze --model 3d` and ClosedLoopAnalysis.report()
# --------------------------------------------------------------------------------------------
DOMINANT_COUNT = 16
#: The same loop with the attitude filter's accelerometer pull taken out (gyro only):
#: isolates what the filter does to the slow modes.
GYRO_ONLY = {"estimator": {"attitude_time_constant_s": 1e9}}


def _fixed_point_report(op: OperatingPoint, lin: ClosedLoopLinearization,
                        neutral: list[NeutralMode]) -> dict:
    r = lin.residual
    N = np.column_stack([m.vector for m in neutral])
    Q, _ = np.linalg.qr(N)
    along = Q @ (Q.T @ r)
    return {"max_abs": float(np.abs(r).max()), "norm": float(np.linalg.norm(r)),
            "neutral_part_norm": float(np.linalg.norm(along)),
            "other_part_norm": float(np.linalg.norm(r - along)),
            "largest_state": op.max_residual_state,
            "after_settling_max_abs": op.residual_after_settling,
            "newton_history_max_abs": op.residual_history,
            "settle_s": op.settle_s}


def builtin_balance_law(built) -> str | None:
    """None when the diagram's balance controller is the built-in two-output law (what the
    design comparison and the margins at the balance torque assume); else why not."""
    from diablo_drake.control.balance import BalanceLaw
    from diablo_drake.control.design import INPUT_NAMES

    system = built.systems.get("balance")
    law = getattr(system, "law", None)
    if law is None:
        return "this diagram has no controller named balance"
    if not isinstance(law, BalanceLaw) or list(law.output_fields) != list(INPUT_NAMES):
        return f"this diagram's balance law is {type(law).__name__}"
    return None


def _mode_dict(m: Mode) -> dict:
    return dict(m.as_dict(), components=m.components)


def report_dict(analysis: ClosedLoopAnalysis, *, params=None, progress=None,
                gyro_point=None) -> dict:
    """The sections of ``analyze --model 3d`` that apply to the analysed diagram, JSON-ready
    (:func:`diablo_drake.analysis.report.format_3d` prints them). ``params``: the design's
    parameters (default the config's); ``gyro_point``: a callable giving the gyro-only
    variant's operating point (default: the analysis's config with ``GYRO_ONLY``);
    ``progress`` is told the stages after the modal analysis."""
    from diablo_drake.analysis.controllability import plant_controllability
    from diablo_drake.analysis.margins import design_margins, diagram_margins
    from diablo_drake.control import design
    from diablo_drake.progress import silent_if_none

    p = silent_if_none(progress)
    op, lin, modal = analysis.operating_point, analysis.linearization, analysis.modal
    built = op.built
    leg = float(built.config.initial.leg_length_m)
    params = params or built.config.params
    why = builtin_balance_law(built)
    r = {
        "model": "3d",
        "leg_length_m": leg,
        "dt_s": lin.dt_s,
        "state_dimension": len(lin.x_star),
        "closed_loop_spectral_radius": modal.spectral_radius,
        "closed_loop_stable": modal.stable,
        "closed_loop_dominant_eigenvalues": [m.as_dict() for m in modal.modes[:DOMINANT_COUNT]],
        "closed_loop_eigenvalues": [m.as_dict() for m in modal.modes],
        "neutral_modes": [{"label": m.label, "reason": m.reason, "eigenvalue": [1.0, 0.0],
                           "residual": m.residual} for m in modal.neutral],
        "neutral_invariance_error": modal.invariance_error,
    }
    if why is None:
        result = design.design_balance(leg, params)
        tau = built.config.estimator.attitude_time_constant_s
        r["design_sagittal_modes"] = compare_with_design(modal.modes, result, tau)
        p.stage("gyro-only variant")
        if gyro_point is None:
            op_g = operating_point(config=op.config, settle_s=op.settle_s,
                                   config_overrides=GYRO_ONLY, controllers=op.controllers)
        else:
            op_g = gyro_point()
        lin_g = linearize_closed_loop(op_g.built, op_g.context)
        r["design_sagittal_modes_gyro_only_attitude"] = compare_with_design(
            modal_analysis(op_g.built, lin_g).modes, result, None)
        r["design_tolerance"] = {
            "relative": RELATIVE_TOLERANCE,
            "attitude_filter_bandwidth_rad_s": 1.0 / tau,
            "note": "tolerance = relative * |s| (+ 1/tau with the attitude filter in the "
                    "loop); computed shifts: pipeline delay (delay_shift_rad_s), lumped "
                    "parameters off by 3 % (<= 0.12 rad/s); the gyro-only comparison "
                    "isolates the filter",
        }
    r["fixed_point_residual"] = _fixed_point_report(op, lin, modal.neutral)
    p.stage("controllability")
    r["plant_controllability"] = plant_controllability(built, lin).as_dict()
    if why is None:
        p.stage("margins")
        r["margins"] = diagram_margins(built, lin)
        r["design_margins"] = design_margins(leg, params).as_dict()
    else:
        r["left_out"] = ("the design comparison and the margins at the balance torque: both "
                         "assume the built-in two-output balance law (BalanceLaw, outputs "
                         f"{', '.join(design.INPUT_NAMES)}), and {why}")
    r["rejected_neutral_candidates"] = [
        {"label": c.label, "residual": c.residual, "moved": c.moved, "reason": c.reason}
        for c in modal.rejected]
    r["unaccounted_modes"] = [_mode_dict(m) for m in modal.unaccounted]
    p.finish()
    return r


def analyze_3d(params, leg_length_m: float, progress=None) -> dict:
    """The closed loop of the whole diagram, and the plant's controllability, standing at a
    leg length. JSON-ready. ``progress``: a :class:`diablo_drake.progress.Progress`, told
    each of the six stages (None: silent)."""
    from diablo_drake.control import design
    from diablo_drake.params import DiabloParams
    from diablo_drake.progress import silent_if_none

    t0 = time.perf_counter()
    p = silent_if_none(progress)
    params = params or DiabloParams()
    design.check_leg_length(leg_length_m, params)
    p.expect(6)
    p.stage("settling")
    op = operating_point(params, leg_length_m)
    p.stage("linearisation")
    lin = linearize_closed_loop(op.built, op.context)
    p.stage("modal analysis")
    analysis = ClosedLoopAnalysis(op, lin, modal_analysis(op.built, lin))
    report = report_dict(analysis, params=params, progress=p, gyro_point=lambda: operating_point(
        params, leg_length_m, config_overrides=GYRO_ONLY))
    report["leg_length_m"] = float(leg_length_m)
    report["wall_s"] = time.perf_counter() - t0
    return report


# --------------------------------------------------------------------------------------------
# One call: DiabloSimulation.linearize()
# --------------------------------------------------------------------------------------------
@dc.dataclass
class ClosedLoopAnalysis:
    """The closed loop linearised at its balancing fixed point, with its modes.

    ``Phi`` (also ``A``) and ``state_names`` are the one-period map's Jacobian and its
    states' names; ``modal.neutral`` the named neutral modes (|lambda| = 1, each with its
    reason), ``modal.rejected`` the structural candidates that are not neutral, and
    ``spectral_radius`` the largest |lambda| of every other mode (``modal.unaccounted``:
    those with |lambda| >= 1).

    With inputs and outputs (:meth:`with_io`, ``DiabloSimulation.linearize(inputs=...,
    outputs=...)``) it is an input-output model too: ``B``, ``C``, ``D``, ``input_names``,
    ``output_names``, ``period`` (:mod:`~diablo_drake.analysis.io_model`);
    :meth:`linear_model`, :meth:`to_drake` and :meth:`to_control` give it with the neutral
    modes the outputs do not see deflated (``deflate=False``: the full model), and
    :meth:`dc_gain`, :meth:`step_response`, :meth:`frequency_response` use that one.
    :meth:`margins` breaks the loop at a controller's held output or at the actuators;
    :meth:`report` prints what ``analyze --model 3d`` prints, for this diagram."""

    operating_point: OperatingPoint
    linearization: ClosedLoopLinearization
    modal: ModalAnalysis
    model: LinearModel | None = None  # the full input-output model (with_io)

    @property
    def built(self):
        return self.operating_point.built

    @property
    def Phi(self) -> np.ndarray:
        return self.linearization.Phi

    A = Phi

    @property
    def state_names(self) -> list[str]:
        return self.linearization.state_names

    @property
    def period(self) -> float:
        return self.linearization.dt_s

    @property
    def spectral_radius(self) -> float:
        return self.modal.spectral_radius

    @property
    def stable(self) -> bool:
        return self.modal.stable

    @property
    def neutral_modes(self) -> list:
        return self.modal.neutral

    def linear_model(self, deflate: bool = True) -> LinearModel:
        """The input-output model (no inputs or outputs before :meth:`with_io`), less the
        neutral modes that its outputs do not see unless ``deflate=False``."""
        full = self.model or LinearModel(
            self.Phi, np.zeros((len(self.Phi), 0)), np.zeros((0, len(self.Phi))),
            np.zeros((0, 0)), self.period, list(self.state_names), [], [])
        if not deflate:
            return full
        return full.deflated([m.vector for m in self.neutral_modes],
                             [m.jordan_of for m in self.neutral_modes])

    @property
    def B(self) -> np.ndarray:
        return self.linear_model(deflate=False).B

    @property
    def C(self) -> np.ndarray:
        return self.linear_model(deflate=False).C

    @property
    def D(self) -> np.ndarray:
        return self.linear_model(deflate=False).D

    @property
    def input_names(self) -> list[str]:
        return self.linear_model(deflate=False).input_names

    @property
    def output_names(self) -> list[str]:
        return self.linear_model(deflate=False).output_names

    def to_drake(self, deflate: bool = True):
        """A Drake ``LinearSystem`` (:meth:`linear_model`)."""
        return self.linear_model(deflate).to_drake()

    def to_control(self, deflate: bool = True):
        """A python-control ``StateSpace`` with the names (:meth:`linear_model`)."""
        return self.linear_model(deflate).to_control()

    def dc_gain(self) -> np.ndarray:
        return self.linear_model().dc_gain()

    def step_response(self, input: str, duration_s: float, amplitude: float = 1.0):
        """``(times, {output: response})`` of the deflated model (see
        :meth:`LinearModel.step_response`)."""
        return self.linear_model().step_response(input, duration_s, amplitude)

    def frequency_response(self, w) -> np.ndarray:
        return self.linear_model().frequency_response(w)

    def io_build(self):
        """``(built, context)``: the linearisation build with the exported ``command`` and
        ``torque_injection`` inputs, at this fixed point (the command fixed at the
        operating point's, the injection at zero); built once."""
        if getattr(self, "_io", None) is None:
            self._io = _io_build(self.operating_point)
        return self._io

    def with_io(self, inputs=(), outputs=()) -> ClosedLoopAnalysis:
        """This analysis with the named inputs and outputs
        (:mod:`~diablo_drake.analysis.io_model`); the fixed point and Phi are this one's."""
        names = self.state_names
        ins, outs = parse_inputs(inputs, names), parse_outputs(outputs, names)
        built, context = self.io_build()
        B, C, D = io_jacobians(built, context, self.Phi, names, ins, outs)
        model = LinearModel(self.Phi, B, C, D, self.period, list(names),
                            [s.name for s in ins], [s.name for s in outs])
        out = dc.replace(self, model=model)
        out._io = self._io
        return out

    def margins(self, at: str = "balance.out") -> dict:
        """Loop-at-a-time and disk margins where the loop closes: at a controller's held
        output (``<controller>.out``, default the balance torque) or at the actuators
        (``torque_command``), JSON-ready (:func:`~diablo_drake.analysis.margins.loop_margins`)."""
        from diablo_drake.analysis import margins as mg
        from diablo_drake.signals import ACTUATORS

        if at == "torque_command":
            built, context = self.io_build()
            ins = parse_inputs([f"torque_command.{a}" for a in ACTUATORS.names], self.state_names)
            outs = parse_outputs([f"torque_command.{a}" for a in ACTUATORS.names],
                                 self.state_names)
            B, C, _ = io_jacobians(built, context, self.Phi, self.state_names, ins, outs)
            loop = mg.broken_loop(self.Phi, B, C, [m.vector for m in self.neutral_modes],
                                  self.period)
            return mg.loop_margins(loop, list(ACTUATORS.names),
                                   "3D diagram linearised at standing, broken at the six "
                                   "motors' torque commands (before the motor envelope)")
        if at.endswith(".out") and at in self.linearization.slices:
            return mg.diagram_margins(self.built, self.linearization, at=at)
        held = sorted(k for k in self.linearization.slices if k.endswith(".out"))
        raise SignalError(f"margins: at={at!r}: a loop closes at a controller's held output "
                          f"({', '.join(held)}) or at the actuators (torque_command); a "
                          "command is an input, not a loop")

    def report_dict(self, progress=None) -> dict:
        """The sections of ``analyze --model 3d`` that apply here (:func:`report_dict`)."""
        return report_dict(self, progress=progress)

    def format_report(self) -> str:
        return format_3d(self.report_dict())

    def report(self) -> None:
        """Print what ``analyze --model 3d`` prints, for this diagram: the margins and the
        design comparison only for the built-in balance law (a line says what was left out
        and why). Computes the gyro-only variant, the controllability and the margins."""
        print(self.format_report())

    def __repr__(self) -> str:
        io = ""
        if self.model is not None:
            io = f", inputs {self.input_names}, outputs {self.output_names}"
        return (f"<ClosedLoopAnalysis: {len(self.state_names)} states, "
                f"{len(self.neutral_modes)} neutral modes, spectral radius of the rest "
                f"{self.spectral_radius:.6f} ({self.modal.verdict()}){io}>")


def _io_build(op: OperatingPoint):
    from diablo_drake.diagram import build_diablo_diagram
    from diablo_drake.signals import ACTUATORS

    built = build_diablo_diagram(op.built.config, controllers=op.controllers,
                                 sensors=op.sensors, export_command=True, inject_torque=True)
    context = built.diagram.CreateDefaultContext()
    context.SetTime(op.context.get_time())
    _copy_state_by_name(op.built.diagram, op.context, built.diagram, context)
    if "commands" in op.built.systems:
        source = op.built.systems["commands"]
        command = source.get_output_port().Eval(source.GetMyContextFromRoot(op.context))
    else:
        command = op.built.diagram.GetInputPort("command").Eval(op.context)
    built.diagram.GetInputPort("command").FixValue(context, command)
    built.diagram.GetInputPort("torque_injection").FixValue(context, np.zeros(ACTUATORS.size))
    return built, context


def linearize_config(config, *, settle_s: float = 3.0, controllers: dict | None = None,
                     sensors: dict | None = None, inputs=(), outputs=()
                     ) -> ClosedLoopAnalysis:
    """Settle ``config``'s robot standing at its leg length, polish the fixed point and
    linearise the whole closed loop there (:func:`operating_point`,
    :func:`linearize_closed_loop`, :func:`modal_analysis`); with ``inputs`` or ``outputs``
    named, as an input-output model too (:meth:`ClosedLoopAnalysis.with_io`)."""
    if inputs or outputs:  # refuse a bad name before the settling
        from diablo_drake.analysis.linearization import state_layout
        from diablo_drake.diagram import build_diablo_diagram

        names, _ = state_layout(build_diablo_diagram(config.for_linearization(),
                                                     controllers=controllers,
                                                     sensors=sensors))
        parse_inputs(inputs, names)
        parse_outputs(outputs, names)
    op = operating_point(config=config, settle_s=settle_s, controllers=controllers,
                         sensors=sensors)
    lin = linearize_closed_loop(op.built, op.context)
    analysis = ClosedLoopAnalysis(op, lin, modal_analysis(op.built, lin))
    return analysis.with_io(inputs, outputs) if inputs or outputs else analysis
