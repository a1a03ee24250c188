"""The closed loop's neutral directions: exact symmetries and free states (|lambda| = 1).

A mode is neutral only for a structural reason, never for |lambda| close to 1 alone. The
candidates are symmetries of the plant and the estimator, whatever the controllers are:

* the floating base's quaternion norm (the quaternion is normalised where it is used);
* the robot's position x, y and its heading on flat ground (nothing senses them);
* the estimator's yaw offset (its yaw integrates the gyro) with the held estimate's yaw;
* each wheel's angle, with the estimator's x offset ``x0`` following it (the wheel is a
  sphere to the ground, and the estimator's x = R (pitch + hip + wheel) - x0 then does not
  change);
* the estimator's x offset: its held estimate's x with ``x0`` (the estimated x is the
  odometry's, less x0);
* the four free rollers' angles and rates (a Jordan block: the rate's image is the rate
  plus dt times the angle).

A controller's held state may have to follow a symmetry: a law that reads the estimated x
only against its own reference x_d keeps its output when both shift. So each candidate c is
completed over the controllers' held state (every held group but the plant's and the
estimator's) by least squares, ``m = argmin |(Phi - I)(c + E m)|``, and accepted as neutral
when ``n = c + E m`` satisfies ``|(Phi - I) n| <= NEUTRAL_TOL |n|`` (a Jordan vector after
its partner's share is removed). A candidate that is neutral as it stands is not completed.

What this gives: a law that never reads x leaves the estimator's x offset neutral with
nothing declared; a law that feeds the estimated x back against no reference rejects it, and
that mode is judged with the rest of the spectrum (:class:`RejectedCandidate` says what
moved it). ``Coordinate.reference_of`` declarations are hints and labels: a candidate is
first tried with its declared references shifted along (coefficient 1, exact where the
declaration is right), then by least squares; the completion's entries are named by their
coordinate groups ("x reference"), and the declared references of a rejected candidate are
named with the rejection.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np

from diablo_drake.analysis.linearization import (
    ClosedLoopError,
    ClosedLoopLinearization,
    _plant_indices,
    _plant_key,
    held_groups,
)
from diablo_drake.systems import Coordinate

#: A neutral direction n must satisfy |(Phi - I) n| <= NEUTRAL_TOL |n| (rollers' rates:
#: after removing their angles' share, which is dt exactly).
NEUTRAL_TOL = 1e-6
#: An entry of a completion (or of a moved direction) is named when it is at least this share
#: of the vector's largest entry.
NAMED_SHARE = 1e-6
#: The estimator (the system named so) and the entries of its held state that a shift of its
#: estimate of a signal moves.
ESTIMATOR = "estimator"
ESTIMATOR_SHIFTS = {
    "yaw": {"filter.yaw": 1.0, "estimate.yaw": 1.0},
    "x": {"estimate.x": 1.0, "filter.x0": -1.0},
}


@dc.dataclass
class NeutralMode:
    """One neutral direction: ``vector`` over the whole state (``Phi n = n``, or a Jordan
    vector of ``jordan_of``), what it is (``label``) and why Phi keeps it (``reason``).
    ``completion``: the controllers' held entries the least squares set (state name ->
    coefficient), empty for a candidate that was neutral as it stood."""

    label: str
    reason: str
    vector: np.ndarray
    jordan_of: int | None = None  # index of the mode this one is a generalised vector of
    residual: float = 0.0  # |(Phi - I) n| / |n|, after removing the Jordan partner's share
    completion: dict = dc.field(default_factory=dict)

    def __repr__(self) -> str:
        extra = f", completed over {sorted(self.completion)}" if self.completion else ""
        return (f"<NeutralMode {self.label!r}: |(Phi-I)n|/|n| = {self.residual:.1e}, "
                f"{int(np.count_nonzero(self.vector))} of {len(self.vector)} entries{extra}>")


@dc.dataclass
class RejectedCandidate:
    """A structural candidate that Phi does not keep, even completed: ``moved`` holds the
    largest entries of ``(Phi - I) n`` (state name -> share of |n|), ``reason`` says who
    reads it."""

    label: str
    residual: float
    moved: dict
    reason: str

    def __repr__(self) -> str:
        return f"<RejectedCandidate {self.label!r}: |(Phi-I)n|/|n| = {self.residual:.1e}>"


@dc.dataclass
class NeutralAnalysis:
    neutral: list[NeutralMode]
    rejected: list[RejectedCandidate]


@dc.dataclass
class _Candidate:
    label: str
    reason: str
    vector: np.ndarray
    jordan_of: int | None = None  # index in the candidate list
    signal: str | None = None  # an estimator offset: its label and reason follow the completion


def _references(built) -> dict[str, list[str]]:
    """The entries that declare themselves a reference of an estimate signal, by signal."""
    refs: dict[str, list[str]] = {}
    for held in held_groups(built.diagram):
        for field, c in (held.declaration.coordinates.items() if held.declaration else ()):
            if isinstance(c, Coordinate) and c.reference_of is not None:
                refs.setdefault(c.reference_of, []).append(f"{held.key}.{field}")
    unknown = sorted(set(refs) - set(ESTIMATOR_SHIFTS))
    if unknown:
        raise ClosedLoopError(
            f"{[r for s in unknown for r in refs[s]]} declare a reference of the estimate's "
            f"{unknown}: the estimator's shift of that signal is not known "
            "(analysis/neutral.py: ESTIMATOR_SHIFTS)")
    return refs


def _controller_entries(built, lin) -> tuple[np.ndarray, dict[int, tuple[str, str]]]:
    """Indices of the controllers' held state (all but the plant's and the estimator's) and,
    for each, (its coordinate group, the system holding it)."""
    free, info = [], {}
    for held in held_groups(built.diagram):
        if held.declaration is None or held.system.get_name() == ESTIMATOR:
            continue
        for field in held.fields:
            i = lin.index(f"{held.key}.{field}")
            c = held.declaration.coordinates.get(field)
            group = c.group if isinstance(c, Coordinate) else f"{held.key}.{field}"
            free.append(i)
            info[i] = (group, held.system.get_name())
    return np.array(free, dtype=int), info


def _candidates(built, lin) -> list[_Candidate]:
    h = built.robot
    n = len(lin.x_star)
    o = lin.slices[_plant_key(built)].start
    nq, pos, vel = _plant_indices(built)
    q = lin.x_star[lin.slices[_plant_key(built)]][pos["quat"]]
    has_estimator = any(g.system.get_name() == ESTIMATOR for g in held_groups(built.diagram))
    out: list[_Candidate] = []

    def vec(terms):
        v = np.zeros(n)
        for i, c in terms:
            v[i] += c
        return v

    def quat_index(k):
        return o + pos["quat"][k]

    # A heading sensor's boot reference heading0 (the reading less the gyro's yaw at start):
    # the correction pulls the yaw to reading - heading0, so the estimator's yaw offset
    # shifts heading0 the other way, and turning the robot shifts it with the reading.
    reference = f"{ESTIMATOR}.filter.heading0"
    sensed = reference in lin.state_names

    def estimator_shift(signal):
        if has_estimator:
            terms = [(lin.index(f"{ESTIMATOR}.{entry}"), c)
                     for entry, c in ESTIMATOR_SHIFTS[signal].items()]
            if signal == "yaw" and sensed:
                terms.append((lin.index(reference), -1.0))
            out.append(_Candidate("", "", vec(terms), signal=signal))

    out.append(_Candidate("quaternion norm", "the floating base's quaternion is normalised "
                          "where it is used", vec([(quat_index(k), q[k]) for k in range(4)])))
    unsensed = {"x": "the estimate's x is the wheels' odometry: it enters only through the "
                     "wheel encoders",
                "y": "the estimate has no y: no sensor measures the sideways position"}
    for k, axis in enumerate("xy"):
        out.append(_Candidate(
            f"base position {axis}", "flat ground: the robot's position is a symmetry, and "
            f"nothing senses it ({unsensed[axis]})", vec([(o + pos["p"][k], 1.0)])))
    # Heading: rotate the whole robot about the vertical through its base:
    # dq = 0.5 [0, 0, 0, 1] (x) q, and the base's velocities (world axes) turn with it,
    # d a = e_z x a (zero at rest; while the robot drifts, the turned velocity moves its
    # position sideways: a Jordan vector of the position's).
    w, x, y, z = q
    dq = 0.5 * np.array([-z, -y, x, w])
    v_star = lin.x_star[lin.slices[_plant_key(built)]][nq:]
    turn = []
    for key in ("w", "v"):
        ax, ay = (v_star[vel[key][0]], v_star[vel[key][1]])
        turn += [(o + nq + vel[key][0], -ay), (o + nq + vel[key][1], ax)]
    # A heading sensor (docs/sensors.md: a SensorSpec that breaks "heading") makes the
    # heading observable, but not absolute: the boot reference turns with the robot.
    reason = ("gravity and flat ground are invariant about z, and the IMU senses only the "
              "yaw rate" if not sensed else "gravity and flat ground are invariant about z; "
              "the heading sensor's boot reference (estimator.filter.heading0) turns with it")
    out.append(_Candidate(
        "heading (world yaw)", reason,
        vec([(quat_index(k), dq[k]) for k in range(4)] + turn
            + ([(lin.index(reference), 1.0)] if sensed else []))))
    estimator_shift("yaw")
    if has_estimator:
        R = built.config.estimator.rolling_radius(h.geometry)  # the estimator's odometry radius
        for side in ("left", "right"):
            out.append(_Candidate(
                f"{side} wheel angle with the estimator's x offset", "the wheel is a sphere to "
                "the ground; the estimator's x = R (pitch + hip + wheel) - x0 does not change "
                "when x0 follows the wheel",
                vec([(o + pos[f"{side}_wheel"], 1.0),
                     (lin.index(f"{ESTIMATOR}.filter.x0"), 0.5 * R)])))
    estimator_shift("x")
    for roller in ("front_left", "front_right", "rear_left", "rear_right"):
        angle = len(out)
        out.append(_Candidate(f"{roller} roller angle",
                              "a free (undamped) roller clear of the ground",
                              vec([(o + pos[f"{roller}_roller"], 1.0)])))
        out.append(_Candidate(
            f"{roller} roller rate", "the roller spins freely (Jordan block with its angle)",
            vec([(o + nq + vel[f"{roller}_roller"], 1.0)]), jordan_of=angle))
    return out


def _top(v: np.ndarray, names: list[str], scale: float, count: int = 3) -> dict:
    order = np.argsort(-np.abs(v))[:count]
    return {names[i]: float(v[i] / scale) for i in order
            if abs(v[i]) > NAMED_SHARE * max(scale, 1e-300)}


def neutral_analysis(built, lin: ClosedLoopLinearization) -> NeutralAnalysis:
    """Every structural candidate (see the module docstring), completed and judged."""
    n = len(lin.x_star)
    D = lin.Phi - np.eye(n)
    free, info = _controller_entries(built, lin)
    references = _references(built)
    accepted: list[NeutralMode] = []
    rejected: list[RejectedCandidate] = []
    where: dict[int, int] = {}  # candidate index -> accepted index
    for k, cand in enumerate(_candidates(built, lin)):
        partner = None
        if cand.jordan_of is not None and cand.jordan_of in where:
            partner = accepted[where[cand.jordan_of]].vector

        def strip(r, partner=partner):  # remove the Jordan partner's share
            if partner is None:
                return r
            return r - np.outer(partner, partner @ r) / (partner @ partner) if r.ndim == 2 \
                else r - partner * (partner @ r) / (partner @ partner)

        v = cand.vector.copy()
        r = strip(D @ v)
        first = r.copy()  # what the candidate moves as it stands
        completion = {}
        hinted = references.get(cand.signal or "", [])
        if hinted and np.linalg.norm(r) > NEUTRAL_TOL * np.linalg.norm(v):
            # the declared references first: each shifts with the estimate, coefficient 1
            trial = v.copy()
            trial[[lin.index(name) for name in hinted]] += 1.0
            r_trial = strip(D @ trial)
            if np.linalg.norm(r_trial) <= NEUTRAL_TOL * np.linalg.norm(trial):
                v, r, completion = trial, r_trial, {name: 1.0 for name in hinted}
        if np.linalg.norm(r) > NEUTRAL_TOL * np.linalg.norm(v) and len(free):
            m = np.linalg.lstsq(strip(D[:, free]), -r, rcond=None)[0]
            v[free] += m
            r = strip(D @ v)
            scale = np.abs(v).max()
            completion = {lin.state_names[i]: float(c) for i, c in zip(free, m, strict=True)
                          if abs(c) > NAMED_SHARE * scale}
        residual = float(np.linalg.norm(r) / np.linalg.norm(v))
        label, reason = cand.label, cand.reason
        if cand.signal is not None:
            label, reason = _offset_words(cand.signal, completion, lin, info)
        jordan_of = None if cand.jordan_of is None else where.get(cand.jordan_of)
        if residual > NEUTRAL_TOL and accepted:
            # A generalised vector: Phi n = n + (a combination of accepted ones), as the
            # heading is of the position while the robot drifts. The span stays invariant.
            N = np.column_stack([a.vector for a in accepted])
            coef = np.linalg.lstsq(N, r, rcond=None)[0]
            rest = float(np.linalg.norm(r - N @ coef) / np.linalg.norm(v))
            if rest <= NEUTRAL_TOL:
                residual, jordan_of = rest, int(np.argmax(np.abs(coef)))
                reason += (f" (a generalised vector: Phi adds a share of "
                           f"{accepted[jordan_of].label}, as while the robot drifts at a "
                           "steady speed)")
        if residual <= NEUTRAL_TOL:
            where[k] = len(accepted)
            accepted.append(NeutralMode(label, reason, v, jordan_of, residual, completion))
            continue
        if cand.signal is not None:  # named as it stands: the completion did not make it
            label = _offset_words(cand.signal, {}, lin, info)[0]
        moved = _top(r, lin.state_names, np.linalg.norm(v))
        held = np.zeros(n)
        held[free] = first[free]  # the controllers' held state it moves as it stands
        readers = sorted({info[lin.index(s)][1]
                          for s in _top(held, lin.state_names, np.abs(held).max(), len(free))})
        why = (f"Phi moves it (|(Phi-I)n|/|n| = {residual:.1e} after completion over the "
               f"controllers' state), most in {', '.join(moved)}"
               + (f"; read by {', '.join(readers)}" if readers else ""))
        declared = references.get(cand.signal or "", [])
        if declared:
            why += (f"; {', '.join(declared)} declare reference_of={cand.signal!r}, and "
                    "shifting them with it does not cancel that")
        rejected.append(RejectedCandidate(label, residual, moved, why))
    return NeutralAnalysis(accepted, rejected)


def _offset_words(signal: str, completion: dict, lin, info) -> tuple[str, str]:
    """Label and reason of an estimator-offset candidate from what its completion set."""
    groups, readers = [], set()
    for name in completion:
        group, system = info[lin.index(name)]
        if group not in groups:
            groups.append(group)
        readers.add(system)
    if not groups:
        label = "estimator yaw offset" if signal == "yaw" else "the estimator's x offset"
        return label, (f"nothing the controllers hold or output depends on an offset of the "
                       f"estimated {signal}: Phi maps the shift to itself")
    what = " and the ".join(groups)
    label = f"estimator yaw with the {what}" if signal == "yaw" else \
        f"{what} with the estimator's x offset"
    return label, (f"the estimated {signal} enters {', '.join(sorted(readers))} only against "
                   f"its reference: a common offset of the estimator's {signal} and the {what} "
                   "is invisible")


def neutral_directions(built, lin: ClosedLoopLinearization) -> list[NeutralMode]:
    """The closed loop's neutral directions (:func:`neutral_analysis`'s accepted ones)."""
    return neutral_analysis(built, lin).neutral
