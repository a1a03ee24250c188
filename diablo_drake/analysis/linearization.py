"""The whole diagram's discrete state as one named vector, its one-tick Jacobian, and the
physical coordinates and neutral directions the modal analysis reads it in.

Shared by :mod:`~diablo_drake.analysis.closed_loop` (operating point, modes, the report),
:mod:`~diablo_drake.analysis.neutral` (the neutral directions),
:mod:`~diablo_drake.analysis.controllability` and :mod:`~diablo_drake.analysis.margins`;
it imports none of them.

The state's names come from the systems that hold it, not from a table kept here: the
MultibodyPlant's from ``GetStateNames()``, every other system's from the ``state_groups``
it publishes (:class:`diablo_drake.systems.StateGroup`). A leaf system anywhere in the
diagram (subdiagrams included) that holds discrete state and declares none is an error
that names it. A group is keyed ``<system>.<label>`` with the system's name less a
``_controller`` suffix (``balance_controller`` -> ``balance.out``, ``balance.mem``), the
plant's by its name alone (``plant``). The declarations also say what each entry is (the
group a mode label names, its mirror parity, left/right pairs, references of an estimate
signal): :func:`physical_coordinates` and :mod:`~diablo_drake.analysis.neutral` read them.
What is left here is about the plant: its coordinates and where they sit in the state.
"""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np

from diablo_drake.systems import SidePair, StateGroup, declared_state_groups


class ClosedLoopError(ValueError):
    """The closed loop cannot be linearised as asked; the message says why."""


# --------------------------------------------------------------------------------------------
# The diagram's discrete state as one vector
# --------------------------------------------------------------------------------------------
@dc.dataclass(frozen=True)
class HeldGroup:
    """One discrete-state group of the diagram, named."""

    key: str  # "plant", "estimator.filter", "balance.mem"
    system: object  # the leaf system holding it
    index: int  # its group index in the system
    fields: tuple[str, ...]
    declaration: StateGroup | None  # None: the plant's (named by GetStateNames)


def system_key(system) -> str:
    """A held system's name in the state layout: its name less a ``_controller`` suffix."""
    return system.get_name().removesuffix("_controller")


def leaf_systems(diagram) -> list:
    """Every leaf system of a diagram, subdiagrams included (depth first)."""
    from pydrake.systems.framework import Diagram

    out = []
    for system in diagram.GetSystems():
        out += leaf_systems(system) if isinstance(system, Diagram) else [system]
    return out


def _plant_fields(plant) -> tuple[str, ...]:
    names = plant.GetStateNames(add_model_instance_prefix=False)
    if len(set(names)) != len(names):  # several model instances share joint names
        names = plant.GetStateNames()
    return tuple(names)


def held_groups(diagram) -> list[HeldGroup]:
    """Every discrete-state group of the diagram's leaf systems, by name (see the module
    docstring); a system holding discrete state with no declaration is an error."""
    from pydrake.multibody.plant import MultibodyPlant

    groups, keys = [], set()
    for system in leaf_systems(diagram):
        count = system.num_discrete_state_groups()
        if not count:
            continue
        if isinstance(system, MultibodyPlant):
            if count != 1:
                raise ClosedLoopError(f"the plant {system.get_name()!r} holds {count} discrete "
                                      "state groups, not one")
            found = [HeldGroup(system_key(system), system, 0, _plant_fields(system), None)]
        else:
            declared = declared_state_groups(system)
            if declared is None:
                raise ClosedLoopError(
                    f"system {system.get_name()!r} ({type(system).__name__}) holds {count} "
                    "discrete state group(s) but declares no state_groups (a dict from "
                    "group index to diablo_drake.systems.StateGroup)")
            missing = sorted(set(range(count)) - set(declared))
            if missing or len(declared) != count:
                raise ClosedLoopError(
                    f"system {system.get_name()!r}: state_groups declares groups "
                    f"{sorted(declared)}, the system holds groups 0..{count - 1}")
            found = [HeldGroup(f"{system_key(system)}.{g.label}", system, index, g.fields, g)
                     for index, g in sorted(declared.items())]
        for g in found:
            if g.key in keys:
                raise ClosedLoopError(f"two discrete state groups are named {g.key!r} (rename "
                                      "one of the systems or its group label)")
            keys.add(g.key)
        groups += found
    return groups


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
    """Names of the concatenated state's entries and slices of each held group
    (:func:`held_groups`), found by writing markers into a scratch context (no assumption
    on Drake's group order). ``built``: a ``DiabloDiagram`` or any Diagram."""
    diagram = getattr(built, "diagram", built)
    context = diagram.CreateDefaultContext()
    n = len(get_state(context))
    set_state(context, np.arange(n, dtype=float))
    names = [""] * n
    slices = {}
    for g in held_groups(diagram):
        idx = g.system.GetMyContextFromRoot(context).get_discrete_state(g.index) \
            .CopyToVector().astype(int)
        if len(g.fields) != len(idx) or np.any(np.diff(idx) != 1):
            raise ClosedLoopError(f"{g.key}: {len(idx)} entries held, {len(g.fields)} fields "
                                  "declared")
        if not len(idx):
            continue
        slices[g.key] = slice(int(idx[0]), int(idx[-1]) + 1)
        for i, field in zip(idx, g.fields, strict=True):
            names[i] = f"{g.key}.{field}"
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
# Physical coordinates and mirror parity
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


def _plant_key(built) -> str:
    return system_key(built.plant)


def physical_coordinates(built, lin: ClosedLoopLinearization) -> Coordinates:
    """The named coordinates (see the module docstring) as one invertible T: the plant's
    from its kinematics, every other group's from its declaration (an entry, or a
    left/right pair's mean and difference; an undeclared entry is its own coordinate)."""
    plant = built.plant
    n = len(lin.x_star)
    T = np.zeros((n, n))
    names, groups, parity = [""] * n, [""] * n, np.zeros(n)
    sp = lin.slices[_plant_key(built)]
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

    for held in held_groups(built.diagram):
        if held.declaration is None:  # the plant: above
            continue
        key, decl = held.key, held.declaration

        def idx(field, key=key):
            return lin.index(f"{key}.{field}")

        for field in decl.fields:  # undeclared entries: their own coordinate
            set_row(idx(field), f"{key}.{field}", key, 0, [(idx(field), 1.0)])
        for what, c in decl.coordinates.items():
            if isinstance(c, SidePair):
                left, right = what
                il, ir = idx(left), idx(right)
                base = left.removesuffix("_left") if left.endswith("_left") \
                    else f"{left}/{right}"
                set_row(il, f"{key}.{base} mean", c.group, 1, [(il, 0.5), (ir, 0.5)])
                set_row(ir, f"{key}.{base} difference", c.difference_group or c.group, -1,
                        [(il, -1.0), (ir, 1.0)])
            else:
                set_row(idx(what), f"{key}.{what}", c.group, c.parity, [(idx(what), 1.0)])
    missing = [lin.state_names[i] for i in range(n) if not names[i]]
    if missing:
        raise ClosedLoopError(f"no physical coordinate for {missing}")
    if np.linalg.cond(T) > 1e10:
        raise ClosedLoopError("the physical coordinates are not independent")
    return Coordinates(T, names, groups, parity)
