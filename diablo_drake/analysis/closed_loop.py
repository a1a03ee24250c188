"""Closed-loop linearisation of the whole DIABLO diagram about standing balance.

Every periodic event of the diagram (plant 1 ms, estimator and controllers 1 ms) shares one
period, so one call of ``EvalUniquePeriodicDiscreteUpdate`` is the closed loop's one-tick
map ``x_{k+1} = f(x_k)`` over the concatenation of every discrete state group (plant,
estimator filter and held estimate, each controller's held output and memory). Drake's
``Linearize`` refuses several discrete groups, so we AutoDiff through that map instead:
``Phi = d f / d x`` at the balancing fixed point.

The fixed point. The linearisation build (unsampled plant ports, no noise, no loggers) is
the map we differentiate, but we settle the robot in the simulation build with the noise off
(the two builds share the fixed point: they differ only in when the accelerometer reads the
plant's acceleration, which is zero at rest) and then polish the state with a few Newton
steps ``x <- x - (Phi - I)^+ (f(x) - x)`` on the linearisation build. The pseudo-inverse
leaves the neutral directions (below) alone and brings the rest to round-off.

Neutral modes (|lambda| = 1) are identified by an explicit basis, not by guessing from the
spectrum: the unit quaternion's norm, the three controllers' unused memory slots, the
robot's position x, y and heading on flat ground, the estimator's yaw together with the yaw
reference, the wheel angles together with the estimator's x offset, the balance's x_d
together with that offset, and the four free-spinning rollers (angle and rate: a Jordan
block). Their span is Phi-invariant; the rest of the spectrum is that of Phi on the
quotient space, and there every mode must lie strictly inside the unit circle.

Mode labels come from participation factors ``p_i = conj(w_i) v_i / (w^H v)`` (left and
right eigenvectors) in physical coordinates: the plant's quaternion and joint coordinates
mapped to roll, pitch, yaw, x, y, z, mean pendulum, split, leg lengths, wheel travel and
loop-closure errors (left/right sums and differences), the estimator's and controllers'
states grouped by what they hold. ``sagittal`` is the share of a mode on the coordinates
that are symmetric under the robot's left/right mirror.
"""

from __future__ import annotations

import dataclasses as dc
import math
import time

import numpy as np

from diablo_drake.signals import ESTIMATE

#: Eigenvalues of the deflated closed loop must have |lambda| <= 1 - STABILITY_MARGIN.
STABILITY_MARGIN = 1e-9
#: A neutral direction n must satisfy |(Phi - I) n| <= NEUTRAL_TOL |n| (rollers' rates:
#: after removing their angles' share, which is dt exactly).
NEUTRAL_TOL = 1e-6

_CONTROLLERS = ("balance", "height", "roll", "yaw", "split")
_FILTER_FIELDS = ("up_x", "up_y", "up_z", "yaw", "x0", "v_prev", "a_fwd")
_GROUP_FIELDS = {
    ("estimator", 0): _FILTER_FIELDS,
    ("estimator", 1): tuple(ESTIMATE.names),
    ("balance", 0): ("tau_H", "tau_w"),
    ("balance", 1): ("int_pitch", "int_x", "x_d"),
    ("height", 0): ("F_left", "F_right"),
    ("height", 1): ("unused",),
    ("roll", 0): ("dF_left", "dF_right"),
    ("roll", 1): ("unused",),
    ("yaw", 0): ("dtau",),
    ("yaw", 1): ("yaw_d",),
    ("split", 0): ("delta",),
    ("split", 1): ("unused",),
}
_GROUP_KIND = {0: "out", 1: "mem"}


class ClosedLoopError(ValueError):
    """The closed loop cannot be linearised as asked; the message says why."""


# --------------------------------------------------------------------------------------------
# The diagram's discrete state as one vector
# --------------------------------------------------------------------------------------------
def _subsystems(built) -> list[tuple[str, object]]:
    return [("plant", built.plant), ("estimator", built.systems["estimator"])] + [
        (name, built.systems[name]) for name in _CONTROLLERS]


def get_state(context) -> np.ndarray:
    """All discrete state groups of a diagram context, concatenated (diagram order)."""
    values = context.get_discrete_state()
    return np.concatenate([values.get_vector(i).CopyToVector()
                           for i in range(values.num_groups())])


def set_state(context, x) -> None:
    """Inverse of :func:`get_state` (any scalar type the context holds)."""
    values = context.get_mutable_discrete_state()
    k = 0
    for i in range(values.num_groups()):
        n = values.get_vector(i).size()
        values.get_mutable_vector(i).SetFromVector(x[k:k + n])
        k += n
    if k != len(x):
        raise ClosedLoopError(f"state vector has {len(x)} entries, the context {k}")


def _values_vector(values) -> np.ndarray:
    return np.concatenate([values.get_vector(i).CopyToVector()
                           for i in range(values.num_groups())])


def state_layout(built) -> tuple[list[str], dict[str, slice]]:
    """Names of the concatenated state's entries and slices of each subsystem group, found by
    writing markers into a scratch context (no assumption on Drake's group order)."""
    diagram = built.diagram
    context = diagram.CreateDefaultContext()
    n = len(get_state(context))
    set_state(context, np.arange(n, dtype=float))
    names = [""] * n
    slices = {}
    for label, system in _subsystems(built):
        sub = system.GetMyContextFromRoot(context)
        for g in range(sub.num_discrete_state_groups()):
            idx = sub.get_discrete_state(g).CopyToVector().astype(int)
            if label == "plant":
                key, fields = "plant", list(system.GetStateNames())
                fields = [f.removeprefix("diablo_") for f in fields]
            else:
                key = f"{label}.{'filter' if (label, g) == ('estimator', 0) else 'estimate'}" \
                    if label == "estimator" else f"{label}.{_GROUP_KIND[g]}"
                fields = _GROUP_FIELDS[(label, g)]
            if len(fields) != len(idx) or np.any(np.diff(idx) != 1):
                raise ClosedLoopError(f"unexpected discrete state layout of {key}")
            slices[key] = slice(int(idx[0]), int(idx[-1]) + 1)
            for i, field in zip(idx, fields, strict=True):
                names[i] = f"{key}.{field}" if key != "plant" else f"plant.{field}"
    if "" in names:
        raise ClosedLoopError("the diagram holds discrete state outside the known systems: "
                              + ", ".join(str(i) for i, s in enumerate(names) if not s))
    return names, slices


# --------------------------------------------------------------------------------------------
# Linearisation
# --------------------------------------------------------------------------------------------
@dc.dataclass
class ClosedLoopLinearization:
    """Phi = d x_{k+1} / d x_k of the whole diagram at x_star (time time_s)."""

    Phi: np.ndarray
    x_star: np.ndarray
    f_star: np.ndarray  # f(x_star): the fixed point's image
    state_names: list[str]
    slices: dict[str, slice]
    dt_s: float
    time_s: float

    @property
    def residual(self) -> np.ndarray:
        return self.f_star - self.x_star

    def index(self, name: str) -> int:
        return self.state_names.index(name)


def linearize_closed_loop(built, context) -> ClosedLoopLinearization:
    """AutoDiff the diagram's one-period discrete update at the context's state.

    ``built`` must be a linearisation build (``config.for_linearization()``): the
    simulation build's sampled plant ports are abstract state that the vector ``x`` does not
    hold, so its Jacobian would miss that dependence.
    """
    from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff

    if not built.config.linearization:
        raise ClosedLoopError("linearize_closed_loop: built.config.linearization must be True "
                              "(the simulation build's sampled ports are abstract state)")
    if context.num_abstract_states() or context.num_continuous_states():
        raise ClosedLoopError("linearize_closed_loop: the diagram must hold discrete state only")
    diagram = built.diagram
    period = diagram.GetUniquePeriodicDiscreteUpdateAttribute()
    if period is None:
        raise ClosedLoopError("linearize_closed_loop: the periodic events do not share one "
                              "period (EvalUniquePeriodicDiscreteUpdate needs one)")
    x = get_state(context)
    ad = diagram.ToAutoDiffXd()
    ad_context = ad.CreateDefaultContext()
    ad_context.SetTimeStateAndParametersFrom(context)
    set_state(ad_context, InitializeAutoDiff(x)[:, 0])
    out = _values_vector(ad.EvalUniquePeriodicDiscreteUpdate(ad_context))
    Phi = ExtractGradient(out)
    f = ExtractValue(out).ravel()
    names, slices = state_layout(built)
    return ClosedLoopLinearization(Phi, x, f, names, slices, float(period.period_sec()),
                                   float(context.get_time()))


def step(built, context) -> np.ndarray:
    """f(x) in double: the state one period later."""
    return _values_vector(built.diagram.EvalUniquePeriodicDiscreteUpdate(context))


# --------------------------------------------------------------------------------------------
# Operating point
# --------------------------------------------------------------------------------------------
def standing_commands(leg_length_m: float):
    """Constant commands (zero speed and yaw rate, this leg length): a fixed point exists."""
    from diablo_drake.control.commands import COMMAND_FIELDS, CommandProfile

    values = {f: (0.0,) for f in COMMAND_FIELDS}
    values["leg_length_m"] = (float(leg_length_m),)
    return CommandProfile(times=(0.0,), values=values)


def _copy_state_by_system(src_built, src_context, dst_built, dst_context) -> None:
    for (_, a), (_, b) in zip(_subsystems(src_built), _subsystems(dst_built), strict=True):
        ca, cb = a.GetMyContextFromRoot(src_context), b.GetMyMutableContextFromRoot(dst_context)
        for g in range(ca.num_discrete_state_groups()):
            cb.SetDiscreteState(g, ca.get_discrete_state(g).CopyToVector())


@dc.dataclass
class OperatingPoint:
    built: object  # the linearisation build
    context: object  # at the fixed point
    settle_s: float
    residual_after_settling: float
    residual_history: list[float]  # max |f(x) - x| after each Newton step
    max_residual_state: str
    wall_s: float


def standing_config(params=None, leg_length_m: float = 0.2, overrides: dict | None = None):
    """The :class:`~diablo_drake.config.DiabloConfig` of standing balance at a leg length
    (noise off, constant commands), with ``params``' balance design and motors."""
    from diablo_drake.config import load_config, merge

    base = {"name": "standing", "initial": {"leg_length_m": float(leg_length_m),
                                            "pendulum_rad": 0.0, "pitch_rad": 0.0},
            "sensors": {"noise": False}}
    if params is not None:
        base["controllers"] = {"balance": dc.asdict(params.balance)}
        base["robot"] = {"motor": dc.asdict(params.motor)}
    return load_config(merge(base, overrides or {}), warn=False)


def _held_systems(system, prefix=""):
    """(path name, leaf system) of every leaf system in a diagram, recursively."""
    from pydrake.systems.framework import Diagram

    out = []
    for sub in system.GetSystems():
        name = f"{prefix}/{sub.get_name()}"
        if isinstance(sub, Diagram):
            out += _held_systems(sub, name)
        else:
            out.append((name, sub))
    return out


def _copy_state_by_name(src_diagram, src_context, dst_diagram, dst_context) -> None:
    """Every discrete state group of the destination's systems from the source's system of
    the same name (the simulation build holds systems the linearisation build has not)."""
    src = dict(_held_systems(src_diagram))
    for name, b in _held_systems(dst_diagram):
        cb = b.GetMyMutableContextFromRoot(dst_context)
        if not cb.num_discrete_state_groups():
            continue
        if name not in src:
            raise ClosedLoopError(f"operating point: {name} holds state but the simulation "
                                  "build has no system of that name")
        ca = src[name].GetMyContextFromRoot(src_context)
        for g in range(cb.num_discrete_state_groups()):
            cb.SetDiscreteState(g, ca.get_discrete_state(g).CopyToVector())


def operating_point(params=None, leg_length_m: float = 0.2, *, settle_s: float = 3.0,
                    newton_steps: int = 4, config_overrides: dict | None = None,
                    config=None, controllers: dict | None = None) -> OperatingPoint:
    """Standing balance: settle in the simulation build, then polish on the linearisation
    build (``config.for_linearization()``).

    Either ``config`` (a :class:`~diablo_drake.config.DiabloConfig`: its leg length, gains
    and robot, with the noise off and constant standing commands) or ``params`` and
    ``leg_length_m`` (:func:`standing_config`); ``config_overrides`` is a nested dict merged
    over it (``load_config``'s overrides), ``controllers`` the registered controllers.
    """
    from pydrake.systems.analysis import Simulator

    from diablo_drake.control.design import check_leg_length
    from diablo_drake.diagram import build_diablo_diagram

    t0 = time.perf_counter()
    if config is None:
        config = standing_config(params, leg_length_m, config_overrides)
    else:
        config = config.replace(dict(config_overrides or {}, sensors={"noise": False},
                                     commands=[], split_wave={"amplitude_rad": 0.0},
                                     pushes=[], faults=[],
                                     initial={"pendulum_rad": 0.0, "pose": "standing"}))
        leg_length_m = config.initial.leg_length_m
    check_leg_length(config.initial.leg_length_m, config.params)
    if not (np.isfinite(settle_s) and settle_s > 0):
        raise ClosedLoopError(f"settle_s={settle_s}: must be > 0")
    sim_built = build_diablo_diagram(config, controllers=controllers)
    simulator = Simulator(sim_built.diagram)
    sim_context = simulator.get_mutable_context()
    simulator.Initialize()
    simulator.AdvanceTo(settle_s)

    lin_built = build_diablo_diagram(config.for_linearization(), controllers=controllers)
    context = lin_built.diagram.CreateDefaultContext()
    context.SetTime(sim_context.get_time())
    _copy_state_by_name(sim_built.diagram, sim_context, lin_built.diagram, context)
    lin = linearize_closed_loop(lin_built, context)
    first = float(np.abs(lin.residual).max())
    history = []
    for _ in range(newton_steps):
        if np.abs(lin.residual).max() < 1e-13:
            break
        A = lin.Phi - np.eye(len(lin.x_star))
        dx = np.linalg.lstsq(A, -lin.residual, rcond=1e-10)[0]
        x_new = lin.x_star + dx
        set_state(context, x_new)
        trial = linearize_closed_loop(lin_built, context)
        if np.abs(trial.residual).max() >= np.abs(lin.residual).max():
            set_state(context, lin.x_star)  # no progress: keep the better point
            break
        lin = trial
        history.append(float(np.abs(lin.residual).max()))
    worst = lin.state_names[int(np.argmax(np.abs(lin.residual)))]
    return OperatingPoint(lin_built, context, settle_s, first, history, worst,
                          time.perf_counter() - t0)


# --------------------------------------------------------------------------------------------
# Physical coordinates, mirror parity and neutral directions
# --------------------------------------------------------------------------------------------
@dc.dataclass
class Coordinates:
    """z = T dx: named coordinates of a state perturbation, each with a group (what a mode
    label says) and its parity under the left/right mirror (+1, -1; 0: neither)."""

    T: np.ndarray
    names: list[str]
    groups: list[str]
    parity: np.ndarray


def _plant_indices(built):
    plant, h = built.plant, built.robot
    nq = plant.num_positions()
    base = h.base_joint
    pos = {"quat": list(range(base.position_start(), base.position_start() + 4))}
    vel = {"w": list(range(base.velocity_start(), base.velocity_start() + 3)),
           "v": list(range(base.velocity_start() + 3, base.velocity_start() + 6))}
    pos["p"] = list(range(base.position_start() + 4, base.position_start() + 7))
    for name, joint in h.joints.items():
        pos[name] = joint.position_start()
        vel[name] = joint.velocity_start()
    return nq, pos, vel


def _nu_transform(built, knee: float, R_WB: np.ndarray | None = None):
    """20 x 20 map of velocity-level coordinates (floating base w, v; joints) to named ones.

    The base's angular and linear velocities are in world axes; the named roll, pitch, yaw,
    x, y, z are along the head's axes ``R_WB`` (at a heading other than zero, world x and y
    are not forward and left)."""
    plant, g = built.plant, built.robot.geometry
    _, _, vel = _plant_indices(built)
    nv = plant.num_velocities()
    R_head = np.eye(3) if R_WB is None else np.asarray(R_WB)
    rows, names, groups, parity = [], [], [], []

    def row(name, group, par, terms):
        r = np.zeros(nv)
        for idx, c in terms:
            r[idx] += c
        rows.append(r)
        names.append(name)
        groups.append(group)
        parity.append(par)

    w, v = vel["w"], vel["v"]

    def along(indices, axis, c=1.0):  # the component along the head's axis of a world vector
        return [(i, c * R_head[k, axis]) for k, i in enumerate(indices)]

    pitch_rate = along(w, 1)
    row("roll", "roll", -1, along(w, 0))
    row("pitch", "pitch", 1, pitch_rate)
    row("yaw", "yaw", -1, along(w, 2))
    row("x", "x", 1, along(v, 0))
    row("y", "y", -1, along(v, 1))
    row("z", "z (tyre bounce)", 1, along(v, 2))
    for end in ("front", "rear"):
        left, right = vel[f"{end}_left_roller"], vel[f"{end}_right_roller"]
        # absolute spin about the axle (the head's y): what a free roller keeps
        row(f"{end} rollers mean", "rollers", 1, [(left, 0.5), (right, 0.5)] + pitch_rate)
        row(f"{end} rollers difference", "rollers", -1, [(left, -0.5), (right, 0.5)])

    def legs(joint, c_sum, c_diff):
        left, right = vel[f"left_{joint}"], vel[f"right_{joint}"]
        return [(left, c_sum), (right, c_sum)], [(left, -c_diff), (right, c_diff)]

    hip_s, hip_d = legs("hip", 0.5, 1.0)
    knee_s, knee_d = legs("knee", 0.5, 1.0)
    row("mean pendulum", "mean pendulum", 1,
        pitch_rate + hip_s + [(i, 0.5 * c) for i, c in knee_s])
    row("split", "split", -1, hip_d + [(i, 0.5 * c) for i, c in knee_d])
    dL = -g.thigh_length_m * math.sin(0.5 * knee)  # d(leg length) / d(knee)
    row("mean leg length", "leg length", 1, [(i, dL * c) for i, c in knee_s])
    row("leg length difference", "leg length difference", -1, [(i, dL * c) for i, c in knee_d])
    R = g.wheel_radius_m
    wheel_s, wheel_d = legs("wheel", 0.5, 1.0)
    row("wheel travel", "x", 1,
        along(w, 1, R) + [(i, R * c) for i, c in hip_s + wheel_s])
    row("wheel travel difference", "yaw", -1, [(i, R * c) for i, c in hip_d + wheel_d])
    for joint, sign in (("knee_passive", 1.0), ("coupler", -1.0)):
        js, jd = legs(joint, 0.5, 0.5)
        ks, kd = legs("knee", 0.5, 0.5)
        row(f"loop {joint} mean", "loop closure", 1, js + [(i, sign * c) for i, c in ks])
        row(f"loop {joint} difference", "loop closure", -1,
            jd + [(i, sign * c) for i, c in kd])
    T = np.array(rows)
    if T.shape != (nv, nv) or np.linalg.cond(T) > 1e8:
        raise ClosedLoopError("the plant's velocity coordinates do not map to the named ones")
    return T, names, groups, parity


_ESTIMATE_GROUPS = {
    "pitch": "pitch", "pitch_rate": "pitch", "pendulum": "mean pendulum",
    "pendulum_rate": "mean pendulum", "x": "x", "speed": "x", "roll": "roll",
    "roll_rate": "roll", "yaw": "yaw", "yaw_rate": "yaw", "split": "split",
    "split_rate": "split",
}
_ESTIMATE_PAIRS = {"pendulum": "mean pendulum", "pendulum_rate": "mean pendulum",
                   "leg_length": "leg length", "leg_rate": "leg length", "knee": "leg length"}
_PAIR_DIFF_GROUP = {"mean pendulum": "split", "leg length": "leg length difference"}


def physical_coordinates(built, lin: ClosedLoopLinearization) -> Coordinates:
    """The named coordinates (see the module docstring) as one invertible T."""
    plant = built.plant
    n = len(lin.x_star)
    T = np.zeros((n, n))
    names, groups, parity = [""] * n, [""] * n, np.zeros(n)
    sp = lin.slices["plant"]
    nq, pos, _ = _plant_indices(built)
    context = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(context, lin.x_star[sp])
    nv = plant.num_velocities()
    Nplus = np.column_stack([plant.MapQDotToVelocity(context, e) for e in np.eye(nq)])
    knee = float(np.mean([lin.x_star[sp][pos[f"{s}_knee"]] for s in ("left", "right")]))
    R_WB = plant.EvalBodyPoseInWorld(context, built.robot.head).rotation().matrix()
    Tnu, nu_names, nu_groups, nu_par = _nu_transform(built, knee, R_WB)
    q_star = lin.x_star[sp][:nq]
    o = sp.start
    # positions: quaternion norm, then the named coordinates of N+ dq; velocities: named.
    quat = np.zeros(nq)
    quat[pos["quat"]] = q_star[pos["quat"]] / np.linalg.norm(q_star[pos["quat"]])
    T[o, o:o + nq] = quat
    names[o], groups[o] = "quaternion norm", "quaternion norm"
    T[o + 1:o + 1 + nv, o:o + nq] = Tnu @ Nplus
    T[o + nq:o + nq + nv, o + nq:o + nq + nv] = Tnu
    for k in range(nv):
        for off, suffix in ((o + 1 + k, ""), (o + nq + k, " rate")):
            names[off], groups[off], parity[off] = nu_names[k] + suffix, nu_groups[k], nu_par[k]

    def set_row(i, name, group, par, terms):
        for j, c in terms:
            T[i, j] = c
        names[i], groups[i], parity[i] = name, group, par

    def idx(name):
        return lin.index(name)

    f = "estimator.filter."
    for field, group, par in (("up_x", "estimator pitch", 1), ("up_y", "estimator roll", -1),
                              ("up_z", "estimator pitch", 1), ("yaw", "estimator yaw", -1),
                              ("x0", "estimator x offset", 1),
                              ("v_prev", "estimator accel filter", 1),
                              ("a_fwd", "estimator accel filter", 1)):
        set_row(idx(f + field), f + field, group, par, [(idx(f + field), 1.0)])
    e = "estimator.estimate."
    for field, group in _ESTIMATE_GROUPS.items():
        par = -1 if group in ("roll", "yaw", "split") else 1
        set_row(idx(e + field), e + field, group, par, [(idx(e + field), 1.0)])
    for field, group in _ESTIMATE_PAIRS.items():
        left, right = idx(f"{e}{field}_left"), idx(f"{e}{field}_right")
        set_row(left, f"{e}{field} mean", group, 1, [(left, 0.5), (right, 0.5)])
        set_row(right, f"{e}{field} difference", _PAIR_DIFF_GROUP[group], -1,
                [(left, -1.0), (right, 1.0)])
    for name, group, par in (("balance.out.tau_H", "balance torque", 1),
                             ("balance.out.tau_w", "balance torque", 1),
                             ("balance.mem.int_pitch", "pitch integral", 1),
                             ("balance.mem.int_x", "x integral", 1),
                             ("balance.mem.x_d", "x reference", 1),
                             ("yaw.out.dtau", "yaw torque", -1),
                             ("yaw.mem.yaw_d", "yaw reference", -1),
                             ("split.out.delta", "split torque", -1)):
        set_row(idx(name), name, group, par, [(idx(name), 1.0)])
    for ctrl, field in (("height", "F"), ("roll", "dF")):
        left, right = idx(f"{ctrl}.out.{field}_left"), idx(f"{ctrl}.out.{field}_right")
        set_row(left, f"{ctrl}.out mean", f"{ctrl} force", 1, [(left, 0.5), (right, 0.5)])
        set_row(right, f"{ctrl}.out difference", f"{ctrl} force", -1,
                [(left, -1.0), (right, 1.0)])
    for ctrl in ("height", "roll", "split"):
        i = idx(f"{ctrl}.mem.unused")
        set_row(i, f"{ctrl}.mem.unused", "unused memory", 0, [(i, 1.0)])
    missing = [lin.state_names[i] for i in range(n) if not names[i]]
    if missing:
        raise ClosedLoopError(f"no physical coordinate for {missing}")
    if np.linalg.cond(T) > 1e10:
        raise ClosedLoopError("the physical coordinates are not independent")
    return Coordinates(T, names, groups, parity)


@dc.dataclass
class NeutralMode:
    label: str
    reason: str
    vector: np.ndarray
    jordan_of: int | None = None  # index of the mode this one is a generalised vector of
    residual: float = 0.0  # |(Phi - I) n| / |n|, after removing the Jordan partner's share


def neutral_directions(built, lin: ClosedLoopLinearization) -> list[NeutralMode]:
    """The closed loop's exact symmetries and free states (|lambda| = 1), as vectors."""
    h = built.robot
    n = len(lin.x_star)
    sp = lin.slices["plant"]
    nq, pos, vel = _plant_indices(built)
    o = sp.start
    q = lin.x_star[sp][pos["quat"]]
    R = built.config.estimator.rolling_radius(h.geometry)  # the estimator's odometry radius
    modes: list[NeutralMode] = []

    def vec(terms):
        v = np.zeros(n)
        for i, c in terms:
            v[i] += c
        return v

    def quat_index(k):
        return o + pos["quat"][k]

    modes.append(NeutralMode(
        "quaternion norm", "the floating base's quaternion is normalised where it is used",
        vec([(quat_index(k), q[k]) for k in range(4)])))
    for ctrl in ("height", "roll", "split"):
        modes.append(NeutralMode(
            f"{ctrl} controller's unused memory slot",
            "a one-entry memory group declared for a law without memory; nothing reads it",
            vec([(lin.index(f"{ctrl}.mem.unused"), 1.0)])))
    for k, axis in enumerate("xy"):
        modes.append(NeutralMode(
            f"base position {axis}", "flat ground: the robot's position is a symmetry, and "
            "nothing senses it (x enters only through the wheel encoders)",
            vec([(o + pos["p"][k], 1.0)])))
    # Heading: rotate the whole robot about world z: dq = 0.5 [0, 0, 0, 1] (x) q.
    w, x, y, z = q
    dq = 0.5 * np.array([-z, -y, x, w])
    modes.append(NeutralMode(
        "heading (world yaw)", "gravity and flat ground are invariant about z, and the IMU "
        "senses only the yaw rate",
        vec([(quat_index(k), dq[k]) for k in range(4)])))
    modes.append(NeutralMode(
        "estimator yaw with the yaw reference", "the yaw controller acts on yaw_d - yaw: a "
        "common offset of the estimator's yaw and the yaw reference is invisible",
        vec([(lin.index("estimator.filter.yaw"), 1.0),
             (lin.index("estimator.estimate.yaw"), 1.0), (lin.index("yaw.mem.yaw_d"), 1.0)])))
    for side in ("left", "right"):
        modes.append(NeutralMode(
            f"{side} wheel angle with the estimator's x offset", "the wheel is a sphere to the "
            "ground; the estimator's x = R (pitch + hip + wheel) - x0 does not change when "
            "x0 follows the wheel",
            vec([(o + pos[f"{side}_wheel"], 1.0),
                 (lin.index("estimator.filter.x0"), 0.5 * R)])))
    modes.append(NeutralMode(
        "x reference with the estimator's x offset", "x_d - x is all the balance sees of "
        "position: shifting x_d and the estimated x together (through x0) changes nothing",
        vec([(lin.index("balance.mem.x_d"), 1.0), (lin.index("estimator.estimate.x"), 1.0),
             (lin.index("estimator.filter.x0"), -1.0)])))
    for roller in ("front_left", "front_right", "rear_left", "rear_right"):
        angle = len(modes)
        modes.append(NeutralMode(
            f"{roller} roller angle", "a free (undamped) roller clear of the ground",
            vec([(o + pos[f"{roller}_roller"], 1.0)])))
        modes.append(NeutralMode(
            f"{roller} roller rate", "the roller spins freely (Jordan block with its angle)",
            vec([(o + nq + vel[f"{roller}_roller"], 1.0)]), jordan_of=angle))
    I = np.eye(n)
    for m in modes:
        r = (lin.Phi - I) @ m.vector
        if m.jordan_of is not None:
            partner = modes[m.jordan_of].vector
            r = r - partner * (partner @ r) / (partner @ partner)
        m.residual = float(np.linalg.norm(r) / np.linalg.norm(m.vector))
    return modes


# --------------------------------------------------------------------------------------------
# Modes
# --------------------------------------------------------------------------------------------
@dc.dataclass
class Mode:
    eigenvalue: complex
    continuous: complex  # log(lambda) / dt, rad/s
    label: str
    sagittal: float  # share of the mode on mirror-symmetric coordinates
    participation: dict  # group -> share (summing to 1)

    @property
    def magnitude(self) -> float:
        return abs(self.eigenvalue)

    def as_dict(self) -> dict:
        return {"re": float(self.eigenvalue.real), "im": float(self.eigenvalue.imag),
                "magnitude": float(self.magnitude),
                "continuous_rad_s": [float(self.continuous.real), float(self.continuous.imag)],
                "label": self.label, "sagittal_share": float(self.sagittal)}


@dc.dataclass
class ModalAnalysis:
    modes: list[Mode]  # the non-neutral modes, largest |lambda| first
    neutral: list[NeutralMode]
    neutral_eigenvalues: np.ndarray  # Phi on the neutral subspace
    invariance_error: float  # |Q_perp' Phi Q_N| / |Phi|: 0 if the neutral span is invariant

    @property
    def spectral_radius(self) -> float:
        return max(m.magnitude for m in self.modes)


def _continuous(z: complex, dt: float) -> complex:
    return complex(np.log(complex(z)) / dt) if z != 0 else complex(-np.inf)


def _label(shares: dict) -> str:
    ranked = sorted(shares.items(), key=lambda kv: -kv[1])
    top = [name for name, share in ranked[:3] if share >= 0.15] or [ranked[0][0]]
    return " + ".join(top)


def modal_analysis(built, lin: ClosedLoopLinearization) -> ModalAnalysis:
    """Deflate the neutral directions, then label every other mode by participation."""
    import scipy.linalg

    n = len(lin.x_star)
    neutral = neutral_directions(built, lin)
    N = np.column_stack([m.vector for m in neutral])
    Q, _ = np.linalg.qr(np.column_stack([N, np.eye(n)]))
    m = N.shape[1]
    if np.linalg.matrix_rank(N) != m:
        raise ClosedLoopError("the neutral directions are not independent")
    QN, Qp = Q[:, :m], Q[:, m:]
    A11, A12, A21, A22 = QN.T @ lin.Phi @ QN, QN.T @ lin.Phi @ Qp, Qp.T @ lin.Phi @ QN, \
        Qp.T @ lin.Phi @ Qp
    invariance = float(np.linalg.norm(A21) / np.linalg.norm(lin.Phi))
    coords = physical_coordinates(built, lin)
    Tinv_T = np.linalg.inv(coords.T).T
    lam, U, Y = scipy.linalg.eig(A22, left=True, right=True)
    modes = []
    for k, z in enumerate(lam):
        y, u = Y[:, k], U[:, k]
        try:  # right eigenvector of Phi: Qp y + QN c, (A11 - z) c = -A12 y
            c = np.linalg.solve(A11 - z * np.eye(m), -A12 @ y)
        except np.linalg.LinAlgError:
            c = np.zeros(m)
        right = coords.T @ (Qp @ y + QN @ c)
        left = Tinv_T @ (Qp @ u)  # left eigenvectors of Phi are orthogonal to the neutral span
        p = np.abs(np.conj(left) * right)
        p = p / p.sum()
        shares: dict[str, float] = {}
        for g, share in zip(coords.groups, p, strict=True):
            shares[g] = shares.get(g, 0.0) + float(share)
        signed = p[coords.parity != 0]
        sym = float(p[coords.parity > 0].sum() / signed.sum()) if signed.sum() > 0 else 0.5
        modes.append(Mode(complex(z), _continuous(z, lin.dt_s), _label(shares), sym, shares))
    modes.sort(key=lambda mode: (-mode.magnitude, -mode.eigenvalue.imag))
    return ModalAnalysis(modes, neutral, np.linalg.eigvals(A11), invariance)


# --------------------------------------------------------------------------------------------
# The design model, with and without the diagram's pipeline
# --------------------------------------------------------------------------------------------
#: Slow design modes (|lambda| above this) are compared with the 3D loop.
SLOW_MODE_MAGNITUDE = 0.9
#: Relative tolerance on a slow mode (continuous time) when the estimator's attitude filter is
#: taken out of the 3D loop: computed shifts are 0.6 % (pipeline delay, design model) and at
#: most 3 % (each lumped parameter off by 3 %). The 3D robot adds what the rigid design
#: model lacks (compliant legs under the height PD, tyres, two legs): the measured residual
#: is up to 11 % on the position-loop cluster (-2.1 +- 0.9j, -3.8 rad/s; 20 % before the
#: odometry used the tyre's rolling radius). 25 % was set when that residual was 20 %, and
#: kept. See ``analyze_3d``'s ``design_sagittal_modes``.
RELATIVE_TOLERANCE = 0.25


def delayed_design_loop(result) -> np.ndarray:
    """The design closed loop in the diagram's pipeline: the estimate holds the plant's
    state one tick, the controller's held output another (u_k = -K X_{k-2}), and the
    integrals run in the controller by forward Euler on the held estimate.

    State [s (6), estimate (6), integrals (2), held torque (2)].
    """
    Ad6, Bd6, K, dt = result.Ad[:6, :6], result.Bd[:6], result.K, result.dt_s
    A = np.zeros((16, 16))
    A[0:6, 0:6], A[0:6, 14:16] = Ad6, Bd6
    A[6:12, 0:6] = np.eye(6)
    A[12:14, 12:14] = np.eye(2)
    A[12, 6] = A[13, 8] = dt  # int(gamma), int(x) of the held estimate
    A[14:16, 6:12], A[14:16, 12:14] = -K[:, :6], -K[:, 6:]
    return A


def _nearest(s: complex, candidates: list[complex]) -> int:
    return int(np.argmin([abs(s - c) for c in candidates]))


def compare_with_design(modes: list[Mode], result, attitude_time_constant_s: float | None
                        ) -> list[dict]:
    """Each slow design mode, its delayed-design counterpart and the nearest sagittal 3D
    mode (continuous time, rad/s), with the tolerance it is held to: ``RELATIVE_TOLERANCE``
    of |s| plus, when the estimator's attitude filter is in the loop, its bandwidth
    1 / tau (a filter pole that couples to a design pole can pull it at most about that
    far when the two merge, as the -2 rad/s filter pole does with the -2.1 +- 0.9j, -3.8
    position cluster)."""
    dt = result.dt_s
    design_ev = np.linalg.eigvals(result.Ad - result.Bd @ result.K)
    delayed = [_continuous(z, dt) for z in np.linalg.eigvals(delayed_design_loop(result))]
    sag = [m for m in modes if m.sagittal > 0.5]
    filter_bw = 0.0 if attitude_time_constant_s is None else 1.0 / attitude_time_constant_s
    out = []
    for z in sorted(design_ev, key=lambda z: (-abs(z), np.imag(z))):
        if abs(z) <= SLOW_MODE_MAGNITUDE:
            continue
        s = _continuous(z, dt)
        d = delayed[_nearest(s, delayed)]
        m = sag[_nearest(s, [mode.continuous for mode in sag])]
        tol = RELATIVE_TOLERANCE * abs(s) + filter_bw
        out.append({
            "design_rad_s": [s.real, s.imag], "design_magnitude": float(abs(z)),
            "delayed_design_rad_s": [d.real, d.imag], "delay_shift_rad_s": abs(d - s),
            "matched_3d_rad_s": [m.continuous.real, m.continuous.imag],
            "matched_3d_label": m.label, "error_rad_s": abs(m.continuous - s),
            "relative_error": abs(m.continuous - s) / abs(s), "tolerance_rad_s": tol,
            "within_tolerance": bool(abs(m.continuous - s) <= tol),
        })
    return out


# --------------------------------------------------------------------------------------------
# `diablo-drake analyze --model 3d`
# --------------------------------------------------------------------------------------------
DOMINANT_COUNT = 16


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


def analyze_3d(params, leg_length_m: float) -> dict:
    """The closed loop of the whole diagram, and the plant's controllability, standing at a
    leg length. JSON-ready."""
    from diablo_drake.analysis.controllability import plant_controllability
    from diablo_drake.control import design
    from diablo_drake.params import DiabloParams

    t0 = time.perf_counter()
    params = params or DiabloParams()
    design.check_leg_length(leg_length_m, params)
    op = operating_point(params, leg_length_m)
    lin = linearize_closed_loop(op.built, op.context)
    modal = modal_analysis(op.built, lin)
    result = design.design_balance(leg_length_m, params)
    tau = op.built.config.estimator.attitude_time_constant_s
    matches = compare_with_design(modal.modes, result, tau)
    # The same loop with the attitude filter's accelerometer pull taken out (gyro only):
    # isolates what the filter does to the slow modes.
    gyro = {"estimator": {"attitude_time_constant_s": 1e9}}
    op_g = operating_point(params, leg_length_m, config_overrides=gyro)
    lin_g = linearize_closed_loop(op_g.built, op_g.context)
    modal_g = modal_analysis(op_g.built, lin_g)
    matches_g = compare_with_design(modal_g.modes, result, None)
    controllability = plant_controllability(op.built, lin)
    from diablo_drake.analysis.margins import design_margins, diagram_margins

    margins_3d = diagram_margins(op.built, lin)
    margins_2d = design_margins(leg_length_m, params).as_dict()
    return {
        "model": "3d",
        "leg_length_m": float(leg_length_m),
        "dt_s": lin.dt_s,
        "state_dimension": len(lin.x_star),
        "closed_loop_spectral_radius": modal.spectral_radius,
        "closed_loop_stable": bool(modal.spectral_radius < 1.0 - STABILITY_MARGIN),
        "closed_loop_dominant_eigenvalues": [m.as_dict() for m in modal.modes[:DOMINANT_COUNT]],
        "closed_loop_eigenvalues": [m.as_dict() for m in modal.modes],
        "neutral_modes": [{"label": m.label, "reason": m.reason, "eigenvalue": [1.0, 0.0],
                           "residual": m.residual} for m in modal.neutral],
        "neutral_invariance_error": modal.invariance_error,
        "design_sagittal_modes": matches,
        "design_sagittal_modes_gyro_only_attitude": matches_g,
        "design_tolerance": {
            "relative": RELATIVE_TOLERANCE,
            "attitude_filter_bandwidth_rad_s": 1.0 / tau,
            "note": "tolerance = relative * |s| (+ 1/tau with the attitude filter in the "
                    "loop); computed shifts: pipeline delay (delay_shift_rad_s), lumped "
                    "parameters off by 3 % (<= 0.12 rad/s); the gyro-only comparison "
                    "isolates the filter",
        },
        "fixed_point_residual": _fixed_point_report(op, lin, modal.neutral),
        "plant_controllability": controllability.as_dict(),
        "margins": margins_3d,
        "design_margins": margins_2d,
        "wall_s": time.perf_counter() - t0,
    }


def _fmt_s(s) -> str:
    re, im = s
    return f"{re:+9.3f}{im:+9.3f}j" if abs(im) > 1e-9 else f"{re:+9.3f}         "


def format_3d(report: dict) -> str:
    r = report
    fp = r["fixed_point_residual"]
    newton = ", ".join(f"{v:.1e}" for v in fp["newton_history_max_abs"])
    lines = [
        f"DIABLO 3D closed loop (whole diagram, {r['state_dimension']} discrete states) "
        f"standing at leg length {r['leg_length_m']:.3f} m, period {r['dt_s'] * 1e3:g} ms",
        f"Fixed point: |f(x*) - x*| = {fp['max_abs']:.2e} (after {fp['settle_s']:g} s settling "
        f"{fp['after_settling_max_abs']:.2e}, Newton {newton})",
        "",
        f"Neutral modes (|lambda| = 1, {len(r['neutral_modes'])}; invariance error "
        f"{r['neutral_invariance_error']:.1e}):",
    ]
    lines += [f"  {m['label']:<48s} |(Phi-I)n|/|n| = {m['residual']:.1e}"
              for m in r["neutral_modes"]]
    verdict = "stable" if r["closed_loop_stable"] else "NOT STABLE"
    lines += [
        "",
        f"Every other mode: spectral radius {r['closed_loop_spectral_radius']:.6f} ({verdict})",
        "Dominant modes:   |lambda|    s = log(lambda)/dt (rad/s)   sagittal  label",
    ]
    for m in r["closed_loop_dominant_eigenvalues"]:
        lines.append(f"  {m['magnitude']:.6f}  {_fmt_s(m['continuous_rad_s'])}   "
                     f"{m['sagittal_share']:6.2f}    {m['label']}")
    for title, key in (("Design slow modes vs the 3D loop", "design_sagittal_modes"),
                       ("... with the attitude filter taken out (gyro-only pitch)",
                        "design_sagittal_modes_gyro_only_attitude")):
        lines += ["", f"{title} (rad/s):",
                  "  design                 delayed design         3D                     "
                  "error   tol     label"]
        for d in r[key]:
            lines.append(
                f"  {_fmt_s(d['design_rad_s'])}  {_fmt_s(d['delayed_design_rad_s'])}  "
                f"{_fmt_s(d['matched_3d_rad_s'])}  {d['error_rad_s']:6.3f}  "
                f"{d['tolerance_rad_s']:6.3f}  {d['matched_3d_label']}"
                + ("" if d["within_tolerance"] else "  OUT OF TOLERANCE"))
    c = r["plant_controllability"]
    lines += [
        "",
        f"Plant controllability: {c['full_dimension']} states, reduced to "
        f"{c['reduced_dimension']} (|lambda| > {c['reduction_threshold']}; equilibrium "
        f"residual {c['equilibrium_residual']:.1e}); rank {c['rank']} of "
        f"{c['reduced_dimension']} (Krylov gap {c['krylov_rank_gap'][0]:.1e} / "
        f"{c['krylov_rank_gap'][1]:.1e})",
        "Uncontrollable:",
    ]
    lines += [f"  {u['label']:<34s} lambda {u['eigenvalue'][0]:.6f}: {u['reason']}"
              for u in c["uncontrollable_modes"]]
    lines.append("Weakly controllable (only through SAP's regularised friction):")
    for w in c["weakly_controllable"]:
        combo = " ".join(f"{v:+.2f} {k}" for k, v in w["functional"].items())
        lines.append(f"  Gramian {w['relative_gramian']:.1e} of max: {combo}")
    lines += ["", "Margins at the balance torque (loop at a time; 3D diagram vs 2D design):"]
    for name, c3 in r["margins"]["channels"].items():
        c2 = r["design_margins"]["channels"][name]
        lines.append(
            f"  {name:6s} gain x[{c3['gain_margin'][0]:.3f}, {c3['gain_margin'][1]:.3f}] "
            f"(2D x[{c2['gain_margin'][0]:.3f}, {c2['gain_margin'][1]:.3f}])  phase "
            f"{c3['phase_margin_deg']:.1f} deg ({c2['phase_margin_deg']:.1f})  delay "
            f"{c3['delay_margin_s'] * 1e3:.2f} ms ({c2['delay_margin_s'] * 1e3:.2f})"
            + ("" if c3["eigenvalue_check"] else "  EIGENVALUE CHECK FAILED"))
    d3, d2 = r["margins"]["disk_margin"], r["design_margins"]["disk_margin"]
    lines.append(f"  both   disk alpha {d3['alpha']:.3f} (2D {d2['alpha']:.3f})")
    lines.append(f"(analysis {r['wall_s']:.1f} s)")
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------
# One call: DiabloSimulation.linearize()
# --------------------------------------------------------------------------------------------
@dc.dataclass
class ClosedLoopAnalysis:
    """The closed loop linearised at its balancing fixed point, with its modes.

    ``Phi`` and ``state_names`` are the one-period map's Jacobian and its states' names;
    ``modal.neutral`` the named neutral modes (|lambda| = 1, each with its reason) and
    ``spectral_radius`` the largest |lambda| of every other mode."""

    operating_point: OperatingPoint
    linearization: ClosedLoopLinearization
    modal: ModalAnalysis

    @property
    def built(self):
        return self.operating_point.built

    @property
    def Phi(self) -> np.ndarray:
        return self.linearization.Phi

    @property
    def state_names(self) -> list[str]:
        return self.linearization.state_names

    @property
    def spectral_radius(self) -> float:
        return self.modal.spectral_radius

    @property
    def stable(self) -> bool:
        return bool(self.spectral_radius < 1.0 - STABILITY_MARGIN)

    @property
    def neutral_modes(self) -> list:
        return self.modal.neutral

    def __repr__(self) -> str:
        return (f"<ClosedLoopAnalysis: {len(self.state_names)} states, "
                f"{len(self.neutral_modes)} neutral modes, spectral radius of the rest "
                f"{self.spectral_radius:.6f} ({'stable' if self.stable else 'NOT stable'})>")


def linearize_config(config, *, settle_s: float = 3.0, controllers: dict | None = None
                     ) -> ClosedLoopAnalysis:
    """Settle ``config``'s robot standing at its leg length, polish the fixed point and
    linearise the whole closed loop there (:func:`operating_point`,
    :func:`linearize_closed_loop`, :func:`modal_analysis`)."""
    op = operating_point(config=config, settle_s=settle_s, controllers=controllers)
    lin = linearize_closed_loop(op.built, op.context)
    return ClosedLoopAnalysis(op, lin, modal_analysis(op.built, lin))
