"""Linearised controllability of the 3D plant alone (plant + scene graph, unsampled ports).

At the closed loop's fixed point (its plant state and its motor torques as the input, so the
point is an equilibrium of the plant to round-off), ``FirstOrderTaylorApproximation`` of the
discrete plant gives (A, B) on the full 41-state vector. Reduction to the robot's own
dynamics, in three steps:

1. the quaternion's norm is not a coordinate: map dq = N(q) dnu (``MapVelocityToQDot``), so
   the state is [dnu_q (20), dv (20)];
2. named coordinates (those of :mod:`diablo_drake.analysis.linearization`: roll, pitch, yaw,
   x, y, z, rollers, mean pendulum, split, leg lengths, wheel travel, loop-closure errors);
3. SAP enforces the two ball constraints and the contact compliantly: a direction that
   violates them relaxes within a step or two (|lambda| = 0.5 for the loops' position
   errors, below 3e-3 for their rates, 0.61 for the wheels' slip), while the robot's own
   motions have |lambda| > 0.95 at 1 ms (the fastest, the tyre/leg bounce, 0.954). The
   A-invariant subspace of |lambda| > ``REDUCTION_THRESHOLD`` (0.8, in the gap) is the
   reduced state; its input matrix comes with the spectral (not orthogonal) projection
   (Sylvester decoupling of the ordered Schur form).

Controllability of the reduced pair: the controllable subspace by orthogonalised Krylov
iteration on column-normalised B (rank tolerance ``RANK_TOL`` relative to |B|, so the
answer does not depend on units), and the PBH test per eigenvalue, sigma_min[A - lambda I,
B] / |[A, B]|. The uncontrollable part is named by the physical coordinates that span its
left (input-blind) subspace.
"""

from __future__ import annotations

import dataclasses as dc
import time

import numpy as np

from diablo_drake.analysis.linearization import _nu_transform, set_state

REDUCTION_THRESHOLD = 0.8
RANK_TOL = 1e-8
PBH_TOL = 1e-8

_REASONS = {
    "y": "differential-drive base: at zero speed no input makes a lateral force (the "
         "wheels' friction only resists sliding sideways)",
    "rollers": "free-spinning rollers clear of the ground: no actuator, no contact, no "
               "joint damping",
    "x": "position along the ground",
    "yaw": "heading",
}


@dc.dataclass
class PlantControllability:
    A: np.ndarray  # full (41 x 41)
    B: np.ndarray  # full (41 x 6)
    equilibrium_residual: float  # max |f(x0, u0) - x0|
    reduced_eigenvalues: np.ndarray
    removed_eigenvalues: np.ndarray
    rank: int
    pbh: list[dict]  # per eigenvalue (cluster): margin and deficiency
    uncontrollable: list[dict]  # {label, reason, eigenvalue}
    krylov_gap: tuple[float, float]  # smallest accepted / largest rejected relative norm
    weakly_controllable: list[dict]  # controllable only through SAP's regularised slip
    wall_s: float

    @property
    def reduced_dimension(self) -> int:
        return len(self.reduced_eigenvalues)

    def __repr__(self) -> str:
        groups = sorted({u["group"] for u in self.uncontrollable})
        return (f"<PlantControllability: {self.A.shape[0]} states, reduced to "
                f"{self.reduced_dimension}, rank {self.rank}; {len(self.uncontrollable)} "
                f"uncontrollable ({', '.join(groups) or 'none'}), "
                f"{len(self.weakly_controllable)} weakly controllable; full data in .A, .B, "
                ".pbh, .uncontrollable, .weakly_controllable, .as_dict()>")

    def as_dict(self) -> dict:
        return {
            "full_dimension": int(self.A.shape[0]),
            "reduction_threshold": REDUCTION_THRESHOLD,
            "reduced_dimension": self.reduced_dimension,
            "rank": int(self.rank),
            "equilibrium_residual": self.equilibrium_residual,
            "removed_eigenvalue_magnitudes": sorted(
                float(abs(z)) for z in self.removed_eigenvalues),
            "krylov_rank_gap": list(self.krylov_gap),
            "pbh": self.pbh,
            "uncontrollable_modes": self.uncontrollable,
            "weakly_controllable": self.weakly_controllable,
        }


def _plant_taylor(built, lin):
    """(A, B, residual) of the plant alone at the closed loop's plant state and torques."""
    from pydrake.systems.primitives import FirstOrderTaylorApproximation

    from diablo_drake.model import robot

    source_context = built.plant.GetMyContextFromRoot(lin_context(built, lin))
    u0 = built.plant.get_actuation_input_port().Eval(source_context)
    builder, plant, _, _ = robot.build_plant(linearization=True,
                                             geometry=built.config.params.geometry,
                                             terrain=built.config.terrain)
    builder.ExportInput(plant.get_actuation_input_port(), "actuation")
    builder.ExportOutput(plant.get_state_output_port(), "state")
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    x0 = lin.x_star[lin.slices["plant"]]
    plant.SetPositionsAndVelocities(plant.GetMyMutableContextFromRoot(context), x0)
    diagram.get_input_port(0).FixValue(context, u0)
    affine = FirstOrderTaylorApproximation(diagram, context, diagram.get_input_port(0).get_index(),
                                           diagram.get_output_port(0).get_index())
    A, B = affine.A(), affine.B()
    residual = float(np.abs(affine.f0() + A @ x0 + B @ u0 - x0).max())
    return plant, A, B, residual, x0


def lin_context(built, lin):
    """A context of ``built``'s diagram holding the linearisation's state."""
    context = built.diagram.CreateDefaultContext()
    context.SetTime(lin.time_s)
    set_state(context, lin.x_star)
    return context


def _named_plant_coordinates(built, plant, x0):
    """z = T dx_reduced on [dnu_q, dv], and E, P mapping the 41-vector to it and back."""
    nq, nv = plant.num_positions(), plant.num_velocities()
    context = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(context, x0)
    Nplus = np.column_stack([plant.MapQDotToVelocity(context, e) for e in np.eye(nq)])
    N = np.column_stack([plant.MapVelocityToQDot(context, e) for e in np.eye(nv)])
    E = np.zeros((nq + nv, 2 * nv))
    P = np.zeros((2 * nv, nq + nv))
    E[:nq, :nv], E[nq:, nv:] = N, np.eye(nv)
    P[:nv, :nq], P[nv:, nq:] = Nplus, np.eye(nv)
    handles = built.robot
    knee = float(np.mean([x0[handles.joints[f"{s}_knee"].position_start()]
                          for s in ("left", "right")]))
    head = plant.GetBodyByName(handles.head.name())  # this plant is not the diagram's
    R_WB = plant.EvalBodyPoseInWorld(context, head).rotation().matrix()
    Tnu, names, groups, _ = _nu_transform(built, knee, R_WB)
    T = np.zeros((2 * nv, 2 * nv))
    T[:nv, :nv], T[nv:, nv:] = Tnu, Tnu
    names = names + [f"{n} rate" for n in names]
    return T @ P, E @ np.linalg.inv(T), names, groups + groups


def _krylov(A, B, tol):
    """Orthonormal basis of the controllable subspace; the rank decision's gap."""
    n = A.shape[0]
    Bn = B / np.linalg.norm(B, axis=0, keepdims=True)
    basis = np.zeros((n, 0))
    accepted, rejected = [], [0.0]
    block = Bn
    for _ in range(n):
        new = []
        for v in block.T:
            for _ in range(2):  # re-orthogonalise
                v = v - basis @ (basis.T @ v)
            r = np.linalg.norm(v)
            if r > tol:
                accepted.append(r)
                v = v / r
                basis = np.column_stack([basis, v])
                new.append(v)
            else:
                rejected.append(r)
        if not new:
            break
        block = A @ np.column_stack(new)
        block = block / np.maximum(np.linalg.norm(block, axis=0, keepdims=True), 1e-300)
    return basis, (float(min(accepted)) if accepted else 0.0, float(max(rejected)))


def _clusters(values, tol=1e-6):
    out = []
    for z in values:
        for c in out:
            if abs(z - c[0]) < tol * max(1.0, abs(z)):
                c.append(z)
                break
        else:
            out.append([z])
    return out


def plant_controllability(built, lin) -> PlantControllability:
    """See the module docstring. ``built``/``lin`` as from
    :func:`diablo_drake.analysis.closed_loop.linearize_closed_loop`."""
    import scipy.linalg

    t0 = time.perf_counter()
    plant, A, B, residual, x0 = _plant_taylor(built, lin)
    to_z, from_z, names, groups = _named_plant_coordinates(built, plant, x0)
    Az, Bz = to_z @ A @ from_z, to_z @ B
    Tz, Zz, sdim = scipy.linalg.schur(Az, output="real",
                                      sort=lambda re, im: np.hypot(re, im) > REDUCTION_THRESHOLD)
    T11, T12, T22 = Tz[:sdim, :sdim], Tz[:sdim, sdim:], Tz[sdim:, sdim:]
    Z1, Z2 = Zz[:, :sdim], Zz[:, sdim:]
    X = scipy.linalg.solve_sylvester(T11, -T22, -T12)  # w1' = w1 + X w2 decouples
    Ar, Br = T11, Z1.T @ Bz + X @ (Z2.T @ Bz)
    reduced_ev = np.linalg.eigvals(Ar)
    removed_ev = np.linalg.eigvals(T22)

    scale = np.linalg.norm(np.hstack([Ar, Br]), 2)
    pbh = []
    for cluster in _clusters(reduced_ev):
        z = cluster[0]
        M = np.hstack([Ar - z * np.eye(sdim), Br / np.linalg.norm(Br, axis=0)])
        sv = np.linalg.svd(M, compute_uv=False)
        deficiency = int(np.sum(sv / scale < PBH_TOL))
        pbh.append({"eigenvalue": [float(z.real), float(z.imag)],
                    "multiplicity": len(cluster), "pbh_margin": float(sv[-1] / scale),
                    "uncontrollable_count": deficiency})

    C, gap = _krylov(Ar, Br, RANK_TOL)
    rank = C.shape[1]
    uncontrollable = []
    if rank < sdim:
        Qfull, _ = np.linalg.qr(np.column_stack([C, np.eye(sdim)]))
        Qu = Qfull[:, rank:sdim]  # left (input-blind) subspace: functionals l' w1'
        # a functional l' w1' on the reduced state is (Z1 l + Z2 X' l)' z on named coords
        W, _ = np.linalg.qr((Z1 + Z2 @ X.T) @ Qu)
        uncontrollable = _name_subspace(W, Az, names, groups)
    weak = _weak_directions(Ar, Br, Z1 + Z2 @ X.T, names, len(uncontrollable))
    return PlantControllability(A, B, residual, reduced_ev, removed_ev, rank, pbh,
                                uncontrollable, gap, weak, time.perf_counter() - t0)


#: A named coordinate is itself uncontrollable when the input-blind subspace holds it to
#: this (|P_W e_i| > 1 - NAMED_TOL); the rest of the subspace is reported as combinations.
NAMED_TOL = 1e-6


def _name_subspace(W, Az, names, groups) -> list[dict]:
    """The input-blind subspace W (orthonormal columns, functionals on the named
    coordinates) as named coordinates where it contains them exactly, and the remainder as
    combinations. The eigenvalue of each is its Rayleigh quotient l' Az l on the full named
    model (a left eigenvector's, exact for the rollers' spins and angles' Jordan pair)."""
    proj = np.linalg.norm(W, axis=1)  # |P_W e_i| per named coordinate
    inside = [i for i in np.argsort(-proj) if proj[i] > 1.0 - NAMED_TOL][:W.shape[1]]
    out = []
    for i in inside:
        z = complex(Az[i, i])
        out.append({"label": names[i], "group": groups[i], "functional": {names[i]: 1.0},
                    "reason": _REASONS.get(groups[i], "no actuator reaches it in the "
                                                      "linearisation"),
                    "eigenvalue": [float(z.real), float(z.imag)]})
    E = np.eye(W.shape[0])[:, inside]
    rest = W - E @ (E.T @ W)  # the subspace with the named coordinates taken out
    U, sv, _ = np.linalg.svd(rest, full_matrices=False)
    for d in U[:, sv > 1e-6].T:
        top = np.argsort(-np.abs(d))[:3]
        label = " + ".join(names[j] for j in top if abs(d[j]) > 0.1)
        z = complex(d @ Az @ d)
        out.append({"label": label, "group": groups[top[0]],
                    "functional": {names[j]: float(d[j]) for j in top if abs(d[j]) > 0.1},
                    "reason": _REASONS.get(groups[top[0]], "a combination no actuator "
                                                           "reaches in the linearisation"),
                    "eigenvalue": [float(z.real), float(z.imag)]})
    return out


def _weak_directions(Ar, Br, to_named, names, skip, horizon=300, threshold=1e-9):
    """Directions of the controllable part that inputs reach only faintly: eigenvectors of
    the finite-horizon (0.3 s) Gramian of column-normalised B below ``threshold`` of its
    largest eigenvalue, after the ``skip`` exactly uncontrollable ones. At 0.20 m they are
    the no-slip constraints' directions, 1e-15..1e-10 (lateral position with heading, the
    differential drive's nonholonomy; the base's x against the wheels' travel), reached
    only through SAP's regularised friction; the next is 1e-8 (leg length with z)."""
    n = Ar.shape[0]
    Bn = Br / np.linalg.norm(Br, axis=0)
    G, Ak = np.zeros((n, n)), np.eye(n)
    for _ in range(horizon):
        G += Ak @ Bn @ Bn.T @ Ak.T
        Ak = Ar @ Ak
    w, V = np.linalg.eigh(G)
    out = []
    for i in range(skip, n):
        rel = w[i] / w[-1]
        if rel >= threshold:
            break
        d = to_named @ V[:, i]
        d = d / np.linalg.norm(d)
        top = np.argsort(-np.abs(d))[:3]
        out.append({"relative_gramian": float(rel),
                    "functional": {names[j]: float(d[j]) for j in top if abs(d[j]) > 0.1}})
    return out
