"""The closed loop as an input-output model: ``x_{k+1} = A x_k + B u_k``, ``y_k = C x_k + D u_k``.

``A`` is the one-period map's Jacobian ``Phi`` (:mod:`~diablo_drake.analysis.linearization`).
The inputs are named:

* ``command.<field>`` (or the bare field): a continuous ``COMMAND`` field (speed, yaw rate,
  leg length and its rate and acceleration, pitch, roll, split and its rate, the speed's
  acceleration) as the controllers read it during the period. The discrete fields (mode,
  mode request, hold) have no linearisation and are refused (:class:`SignalError`);
* ``torque_command.<actuator>``: a torque added to the controller's command of one motor
  (``ACTUATORS``) before the station's motor envelope, through the build's exported
  ``torque_injection`` input (``build_diablo_diagram(inject_torque=True)``);
* ``<controller>.out.<field>``: a value added to a controller's held output as everything
  that reads it sees it during the period (``B`` is that state's column of ``Phi``).

The outputs are named signals at tick k:

* the true ones, from the plant's state (:func:`truth_signals`, written for any scalar
  type: the metrics' ``TruthEvaluator`` is double only): ``speed`` (the wheels' midpoint
  along the heading), ``x``, ``y``, ``roll``, ``pitch``, ``yaw`` and their rates
  (``roll_rate``, ...), ``pendulum``, ``leg_length``, ``split``, ``head_height`` and the
  per-side ``pendulum_left``, ``leg_length_right``, ...;
* ``estimate.<field>``: the estimator's held estimate (``ESTIMATE``);
* ``torque_command.<actuator>`` (the controller's, before an injection) and
  ``torque.<actuator>`` (applied, after the motor envelope);
* any state by its name (``balance.out.tau_H``, ``plant.left_wheel_joint_q``): the held value
  itself, before an injection at it.

``B``, ``C`` and ``D`` come from AutoDiff through the same discrete update as ``Phi``, seeded
in the state and the inputs; a held-output input's columns are ``Phi``'s own. The neutral
modes (|lambda| = 1: positions, offsets, the command integrated into x_d) make ``I - A``
singular; :meth:`LinearModel.deflated` removes those that the outputs do not see, which is
what a transfer function, a DC gain or a step response needs.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np

from diablo_drake.analysis.linearization import (
    ClosedLoopError,
    _values_vector,
    get_state,
    set_state,
)
from diablo_drake.errors import InputError
from diablo_drake.signals import ACTUATORS, COMMAND, ESTIMATE, SIDES

#: Command fields that switch, hold or select: no derivative.
DISCRETE_COMMANDS = ("mode_request", "mode", "hold")
CONTINUOUS_COMMANDS = tuple(f for f in COMMAND.names if f not in DISCRETE_COMMANDS)
TRUTH_SIGNALS = ("speed", "x", "y", "roll", "pitch", "yaw", "roll_rate", "pitch_rate",
                 "yaw_rate", "pendulum", "leg_length", "split", "head_height",
                 *(f"{name}_{side}" for name in ("pendulum", "leg_length") for side in SIDES))
#: A neutral direction is seen by the outputs when |C n| > DEFLATE_TOL |C| |n|.
DEFLATE_TOL = 1e-9


class SignalError(InputError):
    """An input or output name the input-output linearisation does not have."""


# --------------------------------------------------------------------------------------------
# Names
# --------------------------------------------------------------------------------------------
@dc.dataclass(frozen=True)
class Signal:
    name: str  # as the model names it
    kind: str  # command, torque_command, held / truth, estimate, torque, state
    index: int  # in its vector (COMMAND, ACTUATORS, the state, ...)


def parse_inputs(names, state_names: list[str]) -> list[Signal]:
    out = []
    for name in names or ():
        text = str(name)
        field = text.removeprefix("command.")
        if field in CONTINUOUS_COMMANDS:
            out.append(Signal(f"command.{field}", "command", COMMAND[field]))
        elif field in DISCRETE_COMMANDS:
            raise SignalError(f"linearize: inputs={text!r}: a discrete command field (mode, "
                              "mode request, hold) has no linearisation; allowed: "
                              + ", ".join(f"command.{f}" for f in CONTINUOUS_COMMANDS))
        elif text.startswith("torque_command.") and \
                text.removeprefix("torque_command.") in ACTUATORS.names:
            out.append(Signal(text, "torque_command", ACTUATORS[text.split(".", 1)[1]]))
        elif text in state_names and ".out." in text and not text.startswith("plant."):
            out.append(Signal(text, "held", state_names.index(text)))
        else:
            held = sorted({s.rsplit(".", 1)[0] for s in state_names if ".out." in s})
            raise SignalError(
                f"linearize: inputs={text!r}: allowed command.<field> (continuous: "
                f"{', '.join(CONTINUOUS_COMMANDS)}), torque_command.<actuator> "
                f"({', '.join(ACTUATORS.names)}) or a held output <{'|'.join(held)}>.<field>")
    if len({s.name for s in out}) != len(out):
        raise SignalError(f"linearize: inputs={list(names)}: a name appears twice")
    return out


def parse_outputs(names, state_names: list[str]) -> list[Signal]:
    out = []
    for name in names or ():
        text = str(name)
        field = text.split(".", 1)[1] if "." in text else ""
        if text in TRUTH_SIGNALS:
            out.append(Signal(text, "truth", TRUTH_SIGNALS.index(text)))
        elif text.startswith("estimate.") and field in ESTIMATE.names:
            out.append(Signal(text, "state", state_names.index(f"estimator.estimate.{field}")))
        elif text.split(".")[0] in ("torque", "torque_command") and field in ACTUATORS.names:
            out.append(Signal(text, text.split(".")[0], ACTUATORS[field]))
        elif text in state_names:
            out.append(Signal(text, "state", state_names.index(text)))
        else:
            raise SignalError(
                f"linearize: outputs={text!r}: allowed a true signal ({', '.join(TRUTH_SIGNALS)}"
                f"), estimate.<field> ({', '.join(ESTIMATE.names)}), torque.<actuator>, "
                "torque_command.<actuator> or a state name (ClosedLoopAnalysis.state_names)")
    if len({s.name for s in out}) != len(out):
        raise SignalError(f"linearize: outputs={list(names)}: a name appears twice")
    return out


# --------------------------------------------------------------------------------------------
# True signals from the plant's state, for any scalar type
# --------------------------------------------------------------------------------------------
def truth_signals(plant, context, handles) -> dict:
    """The true signals of ``TRUTH_SIGNALS`` (the metrics' definitions) from a plant context
    of any scalar type (``handles``: the double plant's; bodies are looked up by index)."""
    from pydrake.autodiffutils import AutoDiffXd
    from pydrake.math import RollPitchYaw_

    from diablo_drake.model.robot import hip_position_in_head

    def body(b):
        return plant.get_body(b.index())

    X_WH = plant.EvalBodyPoseInWorld(context, body(handles.head))
    R_WH = X_WH.rotation()
    T = AutoDiffXd if isinstance(X_WH.translation()[0], AutoDiffXd) else float
    rpy = RollPitchYaw_[T](R_WH)
    w_W = plant.EvalBodySpatialVelocityInWorld(context, body(handles.head)).rotational()
    rates = rpy.CalcRpyDtFromAngularVelocityInParent(w_W)
    yaw = rpy.yaw_angle()
    c, s = np.cos(yaw), np.sin(yaw)
    out = {"roll": rpy.roll_angle(), "pitch": rpy.pitch_angle(), "yaw": yaw,
           "roll_rate": rates[0], "pitch_rate": rates[1], "yaw_rate": rates[2],
           "head_height": X_WH.translation()[2]}
    p, v = [], []
    R = R_WH.matrix()
    for side in SIDES:
        wheel = body(handles.leg(side).wheel_link)
        p_W = plant.EvalBodyPoseInWorld(context, wheel).translation()
        p.append(p_W)
        v.append(plant.EvalBodySpatialVelocityInWorld(context, wheel).translational())
        d = p_W - (X_WH.translation() + R @ hip_position_in_head(handles, side))
        forward = c * d[0] + s * d[1]  # the hip-to-wheel vector in the heading frame
        out[f"leg_length_{side}"] = np.sqrt(forward * forward + d[2] * d[2])
        out[f"pendulum_{side}"] = np.arctan2(-forward, -d[2])
    out["x"], out["y"] = 0.5 * (p[0][0] + p[1][0]), 0.5 * (p[0][1] + p[1][1])
    out["speed"] = 0.5 * (v[0][0] + v[1][0]) * c + 0.5 * (v[0][1] + v[1][1]) * s
    out["pendulum"] = 0.5 * (out["pendulum_left"] + out["pendulum_right"])
    out["leg_length"] = 0.5 * (out["leg_length_left"] + out["leg_length_right"])
    out["split"] = out["pendulum_right"] - out["pendulum_left"]
    return out


# --------------------------------------------------------------------------------------------
# The model
# --------------------------------------------------------------------------------------------
def control_name(name: str) -> str:
    """A signal's name as python-control takes it (no dots)."""
    return name.replace(".", "_")


@dc.dataclass
class LinearModel:
    """``x_{k+1} = A x_k + B u_k``, ``y_k = C x_k + D u_k`` at period ``dt_s``, named."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt_s: float
    state_names: list[str]
    input_names: list[str]
    output_names: list[str]

    @property
    def period(self) -> float:
        return self.dt_s

    def __repr__(self) -> str:
        return (f"<LinearModel: {len(self.state_names)} states, inputs {self.input_names}, "
                f"outputs {self.output_names}, period {self.dt_s * 1e3:g} ms>")

    def to_drake(self):
        """A Drake ``LinearSystem`` (discrete, this period)."""
        from pydrake.systems.primitives import LinearSystem

        return LinearSystem(self.A, self.B, self.C, self.D, self.dt_s)

    def to_control(self):
        """A python-control ``StateSpace`` (discrete, this period) with the names, each
        ``.`` written ``_`` (python-control refuses dots in signal names: ``command.speed``
        is ``command_speed`` there; :func:`control_name`). Needs
        ``pip install 'diablo-drake[analysis]'``."""
        try:
            import control
        except ImportError:
            raise ImportError("to_control needs python-control: pip install "
                              "'diablo-drake[analysis]'") from None
        return control.ss(self.A, self.B, self.C, self.D, self.dt_s,
                          inputs=[control_name(s) for s in self.input_names],
                          outputs=[control_name(s) for s in self.output_names],
                          states=[control_name(s) for s in self.state_names], name="diablo")

    def _column(self, name: str) -> int:
        if name not in self.input_names:
            raise SignalError(f"input={name!r}: allowed {self.input_names}")
        return self.input_names.index(name)

    def dc_gain(self) -> np.ndarray:
        """``C (I - A)^-1 B + D`` (outputs x inputs); refused where ``I - A`` is singular
        (a neutral mode the outputs see: deflate first)."""
        M = np.eye(len(self.A)) - self.A
        if np.linalg.cond(M) > 1e12:
            raise ClosedLoopError("dc_gain: I - A is singular (a neutral mode: use the "
                                  "deflated model, or outputs that do not see it)")
        return self.C @ np.linalg.solve(M, self.B) + self.D

    def step_response(self, input: str, duration_s: float, amplitude: float = 1.0):
        """``(times, {output: response})`` to ``amplitude`` on ``input`` from tick 0 on,
        from rest, by iterating the difference equation."""
        j = self._column(input)
        steps = int(round(duration_s / self.dt_s)) + 1
        x = np.zeros(len(self.A))
        u = amplitude * self.B[:, j]
        Y = np.empty((steps, len(self.output_names)))
        for k in range(steps):
            Y[k] = self.C @ x + amplitude * self.D[:, j]
            x = self.A @ x + u
        times = self.dt_s * np.arange(steps)
        return times, {name: Y[:, i] for i, name in enumerate(self.output_names)}

    def frequency_response(self, w) -> np.ndarray:
        """``H(e^{j w dt})`` at the frequencies ``w`` (rad/s): shape (len(w), outputs,
        inputs)."""
        w = np.atleast_1d(np.asarray(w, dtype=float))
        n = len(self.A)
        return np.array([self.C @ np.linalg.solve(np.exp(1j * wk * self.dt_s) * np.eye(n)
                                                  - self.A, self.B) + self.D for wk in w])

    def deflated(self, neutral_vectors: list[np.ndarray], jordan_of: list) -> LinearModel:
        """This model less the neutral directions that no output sees (``|C n|`` below
        ``DEFLATE_TOL``; a Jordan vector only with its partner).

        Oblique, so the states keep names: each removed direction n takes out the state
        entry it weighs most (a pivot, chosen by column-pivoted QR), ``x = P z + N a`` with
        P the kept entries; ``N`` spans an A-invariant subspace that C does not see, so
        ``z_{k+1} = L A P z + L B u``, ``y = C P z + D u`` (L: the rows of [P N]^-1 for z)
        is the input-output model exactly. ``z`` holds the kept entries of x measured
        along that split."""
        import scipy.linalg

        keep = []
        scale = max(np.linalg.norm(self.C), 1e-300)
        for k, v in enumerate(neutral_vectors):
            seen = np.linalg.norm(self.C @ v) > DEFLATE_TOL * scale * np.linalg.norm(v)
            partner = jordan_of[k]
            if not seen and (partner is None or partner in keep):
                keep.append(k)
        if not keep:
            return self
        N = np.column_stack([neutral_vectors[k] for k in keep])
        N = N / np.linalg.norm(N, axis=0)
        _, _, piv = scipy.linalg.qr(N.T, pivoting=True)
        removed = sorted(int(i) for i in piv[:N.shape[1]])
        kept = [i for i in range(len(self.A)) if i not in set(removed)]
        P = np.eye(len(self.A))[:, kept]
        L = np.linalg.inv(np.column_stack([P, N]))[:len(kept)]
        return LinearModel(L @ self.A @ P, L @ self.B, self.C @ P, self.D.copy(), self.dt_s,
                           [self.state_names[i] for i in kept], list(self.input_names),
                           list(self.output_names))


# --------------------------------------------------------------------------------------------
# AutoDiff of the discrete update and the outputs in the state and the inputs
# --------------------------------------------------------------------------------------------
def io_jacobians(built, context, Phi: np.ndarray, state_names: list[str], inputs: list[Signal],
                 outputs: list[Signal]):
    """``(B, C, D)`` at the context (a build with the exported ``command`` and, for actuator
    inputs, ``torque_injection``), the state's own columns of ``Phi`` for held inputs."""
    from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, InitializeAutoDiff

    diagram = built.diagram
    x = get_state(context)
    n = len(x)
    ports = {"command": "command", "torque_command": "torque_injection"}
    for s in inputs:
        if s.kind in ports and not diagram.HasInputPort(ports[s.kind]):
            raise ClosedLoopError(f"input {s.name!r}: the build has no {ports[s.kind]!r} input")
    fixed = {kind: diagram.GetInputPort(port).Eval(context) for kind, port in ports.items()
             if diagram.HasInputPort(port)}
    seeded = [s for s in inputs if s.kind in ports]
    z = InitializeAutoDiff(np.concatenate([x, [fixed[s.kind][s.index] for s in seeded]]))[:, 0]
    total = len(z)
    ad = diagram.ToAutoDiffXd()
    adc = ad.CreateDefaultContext()
    adc.SetTimeStateAndParametersFrom(context)
    set_state(adc, z[:n])
    for kind, value in fixed.items():
        vec = np.array([AutoDiffXd(float(v), np.zeros(total)) for v in value], dtype=object)
        for k, s in enumerate(seeded):
            if s.kind == kind:
                vec[s.index] = z[n + k]
        ad.GetInputPort(ports[kind]).FixValue(adc, vec)
    m = len(inputs)
    B = np.zeros((n, m))
    if seeded:
        G = ExtractGradient(_values_vector(ad.EvalUniquePeriodicDiscreteUpdate(adc)))
        for k, s in enumerate(seeded):
            B[:, inputs.index(s)] = G[:, n + k]
    for j, s in enumerate(inputs):
        if s.kind == "held":
            B[:, j] = Phi[:, s.index]
    rows = _output_rows(built, ad, adc, outputs, total)
    C, D = np.zeros((len(outputs), n)), np.zeros((len(outputs), m))
    for i, (s, grad) in enumerate(zip(outputs, rows, strict=True)):
        C[i] = grad[:n]
        for k, t in enumerate(seeded):
            D[i, inputs.index(t)] = grad[n + k]
        if s.kind != "state":  # a held input reaches what is computed from the held value
            for j, t in enumerate(inputs):
                if t.kind == "held":
                    D[i, j] = C[i, t.index]
    return B, C, D


def _output_rows(built, ad, adc, outputs: list[Signal], total: int) -> list[np.ndarray]:
    from pydrake.autodiffutils import AutoDiffXd

    plant = ad  # the converted plant, by the double one's path below the root
    for name in built.plant.GetSystemPathname().split("::")[2:]:
        plant = plant.GetSubsystemByName(name)
    controller = None
    truth = None
    rows = []
    for s in outputs:
        if s.kind == "state":
            row = np.zeros(total)
            row[s.index] = 1.0
            rows.append(row)
            continue
        if s.kind == "truth":
            if truth is None:
                truth = truth_signals(plant, plant.GetMyContextFromRoot(adc), built.robot)
            value = truth[s.name]
        elif s.kind == "torque":
            value = ad.GetOutputPort("torque").Eval(adc)[s.index]
        else:  # the controller's own command, before an injection
            if controller is None:
                controller = ad.GetSubsystemByName("controller")
            value = controller.GetOutputPort("torque_command").Eval(
                controller.GetMyContextFromRoot(adc))[s.index]
        grad = value.derivatives() if isinstance(value, AutoDiffXd) else np.zeros(0)
        row = np.zeros(total)
        row[:len(grad)] = grad
        rows.append(row)
    return rows


def output_values(built, context, outputs: list[Signal]) -> np.ndarray:
    """The outputs' values (double) at a context of the build."""
    x = get_state(context)
    values = []
    truth = None
    for s in outputs:
        if s.kind == "state":
            values.append(float(x[s.index]))
        elif s.kind == "truth":
            if truth is None:
                truth = truth_signals(built.plant, built.plant.GetMyContextFromRoot(context),
                                      built.robot)
            values.append(float(truth[s.name]))
        elif s.kind == "torque":
            values.append(float(built.diagram.GetOutputPort("torque").Eval(context)[s.index]))
        else:
            port = built.controller.GetOutputPort("torque_command")
            values.append(float(port.Eval(built.controller.GetMyContextFromRoot(context))
                                [s.index]))
    return np.array(values)
