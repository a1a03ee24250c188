"""The highest vertical jump the M1502D torque-speed envelope allows DIABLO (docs/jump.md).

A 1D bound, before any controller: the two knee motors push the **sprung** mass (what the
legs lift: head, battery, rollers, the hip-motor links with the knee motors on them, thighs
and couplers) straight up through the parallelograms while the **unsprung** mass (wheels with
their motors, shins) stays on the ground. The rods stay vertical, so the hip motors do no
work (the leg Jacobian's hip column has no leg-length row) and the hip height is the leg
length L = 2 l cos(sigma / 2), l the parallelogram's link length, sigma the knee angle.

Thrust, from rest in the crouch L_c to the takeoff length L_t, per leg
``F = tau / r(L)`` with the lever ``r(L) = |dL/dsigma| = l |sin(sigma / 2)|``; the knee turns at
``omega = Ldot / r(L)`` and gives at most the envelope's driving torque
``tau(omega)``, Table II's curve (``hardware.motor.TorqueEnvelope``: stall torque up to the
corner speed, then the line through the rated point to no-load)::

    m_s Lddot = 2 tau(omega) / r(L) - m_s g

At L_t the legs stop (their end stop, or the controller locks them) and pick the unsprung
mass up, inelastically: ``v_0 = m_s v_t / m``. The CoM then rises ``h = v_0^2 / (2 g)``; the
wheels, which left the ground with the legs locked, clear it by h. Retracting the legs in
flight from L_t to the shortest length L_min lifts the wheels relative to the CoM by
``(L_t - L_min) m_s / m`` (the CoM itself follows its parabola) once fully retracted; the
envelope limits how much of that is done by the apex (:func:`integrate_retraction`). The
takeoff length is optimised inside the reachable range; the crouch is the deepest one (see
:func:`jump_limit`). The same with stall torque at every speed bounds what the envelope
costs.

Left out (each makes the real jump lower, so the figure is an upper bound): the knee rotors'
and links' rotational inertia, the thighs' and couplers' slower motion (counted as sprung, at
full hip speed: that overstates the thrust's load but also spares them the pick-up), tyre
compliance, the bus voltage sagging under the stall current of two motors.
"""

from __future__ import annotations

import dataclasses as dc
import functools
import math
from collections.abc import Callable

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar

from diablo_drake.hardware.motor import TorqueEnvelope
from diablo_drake.params import DiabloParams

N_LEGS = 2  # both knees push together

#: The integrator's tolerances: the velocities are O(1 m/s), the stroke O(0.1 m); 1e-10
#: relative keeps the energy balance exact to ~1e-8 J, far below anything reported.
_RTOL, _ATOL = 1e-10, 1e-12
#: Samples of the dense thrust solution searched for the best takeoff length before the
#: bounded refinement between the best one's neighbours: 2000 points over the ~0.3 s thrust
#: are 0.15 ms apart. The retracted objective integrates the retraction at each point
#: (~ms each), and is smooth in the takeoff time, so 60 points bracket its maximum.
_SAMPLES_LOCKED, _SAMPLES_RETRACTED = 2000, 60


# --------------------------------------------------------------------------------------------
# Masses, from the plant
# --------------------------------------------------------------------------------------------
#: Body names (per side where prefixed) of each part; every massive body of the model must be
#: in exactly one.
_SPRUNG = ("head", "battery", "front_left_roller", "front_right_roller", "rear_left_roller",
           "rear_right_roller", "left_hip_link", "right_hip_link", "left_thigh", "right_thigh",
           "left_coupler", "right_coupler")
_UNSPRUNG = ("left_shin", "right_shin", "left_wheel", "right_wheel")


@dc.dataclass(frozen=True)
class MassSplit:
    sprung_kg: float
    unsprung_kg: float
    sprung_bodies: dict
    unsprung_bodies: dict

    @property
    def total_kg(self) -> float:
        return self.sprung_kg + self.unsprung_kg


@functools.lru_cache(maxsize=1)
def mass_split() -> MassSplit:
    """Sprung and unsprung masses, read from the plant built from ``models/diablo.urdf``."""
    from diablo_drake.model import robot

    _, plant, _, handles = robot.build_plant(terrain=None)
    context = plant.CreateDefaultContext()
    masses = {}
    for index in plant.GetBodyIndices(handles.model_instance):
        body = plant.get_body(index)
        m = float(body.get_mass(context))
        if m > 0.0:
            masses[body.name()] = m
    unknown = set(masses) - set(_SPRUNG) - set(_UNSPRUNG)
    if unknown:  # a body added to the model file must be assigned a side of the split
        raise RuntimeError(f"jump_limit: bodies {sorted(unknown)} are neither sprung nor not")
    sprung = {n: masses[n] for n in _SPRUNG}
    unsprung = {n: masses[n] for n in _UNSPRUNG}
    split = MassSplit(sum(sprung.values()), sum(unsprung.values()), sprung, unsprung)
    total = float(plant.CalcTotalMass(context, [handles.model_instance]))
    assert math.isclose(split.total_kg, total, rel_tol=1e-12), (split.total_kg, total)
    return split


# --------------------------------------------------------------------------------------------
# The thrust
# --------------------------------------------------------------------------------------------
def parallelogram_lever(link_length_m: float) -> Callable[[float], float]:
    """r(L) = |dL/dsigma| = l |sin(sigma/2)| = l sqrt(1 - (L / 2l)^2) (kinematics.leg_jacobian)."""
    two_l = 2.0 * link_length_m
    return lambda L: link_length_m * math.sqrt(max(0.0, 1.0 - (L / two_l) ** 2))


def envelope_torque(envelope: TorqueEnvelope) -> Callable[[float], float]:
    """The most a knee can drive at speed omega: the motor model's own envelope."""
    return envelope.driving_limit


@dc.dataclass
class Thrust:
    """One thrust from rest at ``crouch_leg_m``; ``sol`` maps t -> [L, Ldot, knee work]."""

    crouch_leg_m: float
    end_leg_m: float
    duration_s: float
    sol: object
    stalled: bool  # the legs stopped extending (speed back to 0) before end_leg_m


def integrate_thrust(m_sprung: float, crouch_leg_m: float, end_leg_m: float, *,
                     torque: Callable[[float], float], lever: Callable[[float], float],
                     gravity: float, n_legs: int = N_LEGS) -> Thrust:
    """Integrate ``m_s Lddot = n tau(omega) / r(L) - m_s g`` from rest; also the knees' work.

    Stops at ``end_leg_m`` or when Ldot returns to zero (the envelope can no longer carry the
    weight). The third state integrates ``n tau omega`` independently of the first two, so the
    energy balance checks the integration.
    """

    def rhs(_t, y):
        L, v, _ = y
        # The solver's trial points may step past the straight leg (r = 0), beyond the
        # takeoff event that ends the thrust first; keep them finite.
        r = max(lever(L), 1e-9)
        omega = v / r
        tau = torque(omega)
        return [v, n_legs * tau / (m_sprung * r) - gravity, n_legs * tau * omega]

    def reached(_t, y):
        return y[0] - end_leg_m

    def stopped(t, y):
        return y[1] if t > 0.0 else 1.0

    reached.terminal = stopped.terminal = True
    stopped.direction = -1.0
    # Starting from rest requires a net upward force; otherwise there is no thrust at all.
    if n_legs * torque(0.0) / lever(crouch_leg_m) <= m_sprung * gravity:
        raise ValueError(f"crouch_leg_m={crouch_leg_m}: the knees cannot lift the sprung mass "
                         f"({m_sprung:.2f} kg) from this crouch")
    t_max = 10.0  # s; any real thrust is ~0.1 s, this only guards the integrator
    sol = solve_ivp(rhs, (0.0, t_max), [crouch_leg_m, 0.0, 0.0], method="DOP853",
                    rtol=_RTOL, atol=_ATOL, events=(reached, stopped), dense_output=True)
    if sol.status == 0:
        raise RuntimeError("integrate_thrust: no takeoff within 10 s")
    stalled = sol.t_events[1].size > 0
    return Thrust(crouch_leg_m, float(sol.y[0, -1]), float(sol.t[-1]), sol.sol, stalled)


# --------------------------------------------------------------------------------------------
# Flight and clearance
# --------------------------------------------------------------------------------------------
@dc.dataclass
class JumpCase:
    """One jump: thrust from ``crouch_leg_m`` to ``takeoff_leg_m``, then the ballistic flight."""

    crouch_leg_m: float
    takeoff_leg_m: float
    thrust_time_s: float
    takeoff_speed_mps: float  # sprung mass (hip), end of thrust, before the pick-up
    liftoff_speed_mps: float  # whole robot's CoM after picking up the unsprung mass
    knee_speed_radps: float  # at takeoff
    knee_torque_nm: float  # at takeoff, each knee (envelope's driving limit)
    leg_force_n: float  # at takeoff, each leg
    knee_work_j: float  # both knees, whole thrust
    pickup_loss_j: float  # kinetic energy lost in the inelastic pick-up
    apex_rise_m: float  # CoM rise = wheel clearance with the legs locked
    retract_by_apex_m: float  # legs shortened by the apex (envelope-limited retraction)
    retract_gain_m: float  # wheels' extra lift at the apex from that retraction
    clearance_locked_m: float
    clearance_retracted_m: float
    time_to_apex_s: float
    retract_time_s: float  # to retract all the way to the shortest leg
    retract_gain_unlimited_m: float  # (L_t - L_min) m_s / m: if retraction were instant
    clearance_flight_max_m: float  # retracting: highest wheel clearance over the flight
    clearance_flight_max_time_s: float  # after takeoff


@dc.dataclass
class Retraction:
    """The legs pulled in during flight, from rest relative to the body at ``from_leg_m``."""

    by_apex_m: float  # leg shortening achieved by the apex
    full_time_s: float  # time to reach the shortest leg (inf if not within the flight)
    sol: object = None  # t -> [L, Ldot] up to full_time_s (with full_stroke only)


def integrate_retraction(mu: float, from_leg_m: float, leg_min_m: float, apex_time_s: float, *,
                         torque: Callable[[float], float], lever: Callable[[float], float],
                         n_legs: int = N_LEGS, full_stroke: bool = False) -> Retraction:
    """In flight the leg length obeys ``mu Lddot = -n tau / r(L)`` (no gravity: it acts on the
    CoM), ``mu = m_s m_u / m`` the reduced mass; the knees retract as hard as the envelope
    lets them (driving quadrant: speed and torque of one sign)."""
    if from_leg_m <= leg_min_m:
        return Retraction(0.0, 0.0)

    def rhs(_t, y):
        L, v = y
        r = lever(L)
        return [v, -n_legs * torque(-v / r) / (mu * r)]

    def bottom(_t, y):
        return y[0] - leg_min_m

    bottom.terminal = True
    # To the landing (2 t_apex) when timing the full stroke, else only to the apex.
    horizon = 2.0 * apex_time_s if full_stroke else apex_time_s
    sol = solve_ivp(rhs, (0.0, horizon), [from_leg_m, 0.0], method="DOP853", rtol=1e-8,
                    atol=1e-11, events=bottom, dense_output=full_stroke)
    full = float(sol.t_events[0][0]) if sol.t_events[0].size else math.inf
    L_apex = leg_min_m if apex_time_s >= full else float(sol.y[0, -1]) if not full_stroke \
        else float(sol.sol(apex_time_s)[0])
    return Retraction(from_leg_m - L_apex, full, sol.sol)


def _case(thrust: Thrust, takeoff_leg_m: float, t: float, masses: MassSplit, *,
          torque, lever, gravity, leg_min) -> JumpCase:
    L, v, work = (float(x) for x in thrust.sol(t))
    m_s, m_u, m = masses.sprung_kg, masses.unsprung_kg, masses.total_kg
    r = lever(L)
    omega = v / r
    tau = torque(omega)
    v0 = m_s * v / m  # momentum of the sprung mass shared with the unsprung one
    rise = v0**2 / (2.0 * gravity)
    t_apex = v0 / gravity
    retract = integrate_retraction(m_s * m_u / m, takeoff_leg_m, leg_min, t_apex,
                                   torque=torque, lever=lever, full_stroke=True)
    gain = retract.by_apex_m * m_s / m
    # The wheels keep rising relative to the CoM after the apex while the retraction goes on:
    # the flight's highest wheel clearance, on a 1 ms-or-finer grid up to the landing.
    ts = np.linspace(0.0, 2.0 * t_apex, max(200, int(2.0 * t_apex / 1e-3)))
    pulled = np.array([takeoff_leg_m - (leg_min if t >= retract.full_time_s
                                        else float(retract.sol(t)[0])) for t in ts])
    flight = v0 * ts - 0.5 * gravity * ts**2 + pulled * m_s / m
    k = int(np.argmax(flight))
    return JumpCase(
        crouch_leg_m=thrust.crouch_leg_m, takeoff_leg_m=takeoff_leg_m, thrust_time_s=t,
        takeoff_speed_mps=v, liftoff_speed_mps=v0, knee_speed_radps=omega,
        knee_torque_nm=tau, leg_force_n=tau / r, knee_work_j=work,
        pickup_loss_j=0.5 * m_s * v**2 - 0.5 * m * v0**2,
        apex_rise_m=rise, retract_by_apex_m=retract.by_apex_m, retract_gain_m=gain,
        clearance_locked_m=rise, clearance_retracted_m=rise + gain,
        time_to_apex_s=t_apex, retract_time_s=retract.full_time_s,
        retract_gain_unlimited_m=(takeoff_leg_m - leg_min) * m_s / m,
        clearance_flight_max_m=float(flight[k]), clearance_flight_max_time_s=float(ts[k]),
    )


def _best_takeoff(thrust: Thrust, objective, samples: int, leg_max: float,
                  takeoff_leg_m: float | None) -> tuple[float, float]:
    """(takeoff length, time reaching it) maximising ``objective(L, v)`` along the thrust:
    the best of ``samples`` points, refined between its neighbours."""
    sol = thrust.sol
    if takeoff_leg_m is not None:
        if thrust.stalled and takeoff_leg_m > thrust.end_leg_m + 1e-12:
            raise ValueError(f"takeoff_leg_m={takeoff_leg_m}: the thrust from "
                             f"{thrust.crouch_leg_m} m stalls at {thrust.end_leg_m:.4f} m")
        ts = np.linspace(0.0, thrust.duration_s, _SAMPLES_LOCKED)
        Ls = sol(ts)[0]
        i = int(np.searchsorted(Ls, takeoff_leg_m))
        lo, hi = ts[max(i - 1, 0)], ts[min(i, _SAMPLES_LOCKED - 1)]
        if hi <= lo:
            return takeoff_leg_m, float(hi)
        from scipy.optimize import brentq

        return takeoff_leg_m, float(brentq(lambda t: sol(t)[0] - takeoff_leg_m, lo, hi,
                                           xtol=1e-14))
    ts = np.linspace(0.0, thrust.duration_s, samples)
    Ls, vs, _ = sol(ts)
    scores = [objective(L, v) for L, v in zip(Ls, vs, strict=True)]
    i = int(np.argmax(scores))
    lo, hi = ts[max(i - 1, 0)], ts[min(i + 1, samples - 1)]
    res = minimize_scalar(lambda t: -objective(*sol(t)[:2]), bounds=(lo, hi), method="bounded",
                          options={"xatol": 1e-9})
    t = float(res.x) if -res.fun >= scores[i] else float(ts[i])
    return min(float(sol(t)[0]), leg_max), t


# --------------------------------------------------------------------------------------------
# The limit
# --------------------------------------------------------------------------------------------
@dc.dataclass
class JumpLimit:
    sprung_kg: float
    unsprung_kg: float
    total_kg: float
    sprung_bodies: dict
    unsprung_bodies: dict
    stall_torque_nm: float
    no_load_speed_radps: float
    link_length_m: float
    leg_min_m: float
    leg_max_m: float
    gravity: float
    locked: JumpCase  # best wheel clearance, legs held at takeoff length in flight
    retracted: JumpCase  # best wheel clearance, legs retracted to leg_min_m in flight
    stall_locked: JumpCase  # the same two with stall torque at every speed: upper bounds
    stall_retracted: JumpCase

    @property
    def envelope_cost(self) -> dict:
        """Fraction of the stall-torque bound's clearance the speed drop takes away."""
        return {
            "locked": 1.0 - self.locked.clearance_locked_m / self.stall_locked.clearance_locked_m,
            "retracted": 1.0 - self.retracted.clearance_retracted_m
            / self.stall_retracted.clearance_retracted_m,
        }

    def as_dict(self) -> dict:
        """Plain JSON types; a retraction that never completes (inf) becomes None."""
        out = dc.asdict(self)
        out["envelope_cost"] = self.envelope_cost
        for key in ("locked", "retracted", "stall_locked", "stall_retracted"):
            out[key] = {k: None if isinstance(v, float) and not math.isfinite(v) else v
                        for k, v in out[key].items()}
        return out


def jump_limit(params: DiabloParams | None = None, *, crouch_leg_m: float | None = None,
               takeoff_leg_m: float | None = None) -> JumpLimit:
    """The best jump within the motors' envelope (and with stall torque everywhere).

    ``takeoff_leg_m`` left ``None`` is optimised over the reachable range
    ``params.balance.leg_length_min_m .. leg_length_max_m`` (the range the balance design
    covers; its top is the knee's straight-most limit), separately for each objective.

    ``crouch_leg_m`` left ``None`` is the deepest crouch, ``leg_length_min_m``, which is
    optimal: the thrust is the first-order ODE ``dv/dL = a(L, v) / v`` in the (L, v) plane,
    Lipschitz for v > 0, so two thrusts' curves never cross; the deeper crouch's curve passes
    the shallower crouch with v > 0 there and stays above it, giving a higher takeoff speed at
    every takeoff length. Both clearances grow with that speed at a fixed takeoff length (the
    apex rise, and the longer flight retracts further). The tests check it numerically.
    """
    params = params or DiabloParams()
    geo, motor, g = params.geometry, params.motor, float(params.gravity)
    leg_min, leg_max = params.balance.leg_length_min_m, params.balance.leg_length_max_m
    for name, value in (("crouch_leg_m", crouch_leg_m), ("takeoff_leg_m", takeoff_leg_m)):
        if value is not None and not leg_min <= value <= leg_max:
            raise ValueError(f"{name}={value} is outside the reachable {leg_min}..{leg_max} m")
    if crouch_leg_m is not None and takeoff_leg_m is not None and takeoff_leg_m <= crouch_leg_m:
        raise ValueError(f"takeoff_leg_m={takeoff_leg_m} must exceed crouch_leg_m={crouch_leg_m}")
    if motor.stall_torque_nm <= 0.0 or motor.no_load_speed_rpm <= 0.0:
        raise ValueError("motor: stall_torque_nm and no_load_speed_rpm must be positive")

    masses = mass_split()
    m_s, m = masses.sprung_kg, masses.total_kg
    lever = parallelogram_lever(geo.thigh_length_m)
    no_load = motor.no_load_speed_radps
    torques = {
        "envelope": envelope_torque(TorqueEnvelope.from_motor(motor)),
        "stall": lambda _omega: motor.stall_torque_nm,
    }
    mu = m_s * masses.unsprung_kg / m

    def rise(v):
        return (m_s * v / m) ** 2 / (2 * g)

    def objective(kind, torque):
        """Wheel clearance at the apex for takeoff at (L, v), legs locked or retracted."""
        if kind == "locked":
            return lambda L, v: rise(v)

        def retracted(L, v):
            pulled = integrate_retraction(mu, L, leg_min, m_s * v / m / g, torque=torque,
                                          lever=lever).by_apex_m
            return rise(v) + pulled * m_s / m

        return retracted

    def best(torque, kind, crouch):
        """(clearance, case) of the best takeoff from ``crouch``."""
        end = leg_max if takeoff_leg_m is None else takeoff_leg_m
        thrust = integrate_thrust(m_s, crouch, end, torque=torque, lever=lever, gravity=g)
        samples = _SAMPLES_LOCKED if kind == "locked" else _SAMPLES_RETRACTED
        L_t, t = _best_takeoff(thrust, objective(kind, torque), samples, leg_max, takeoff_leg_m)
        case = _case(thrust, L_t, t, masses, torque=torque, lever=lever, gravity=g,
                     leg_min=leg_min)
        return getattr(case, f"clearance_{kind}_m"), case

    def optimise(torque, kind) -> JumpCase:
        return best(torque, kind, leg_min if crouch_leg_m is None else crouch_leg_m)[1]

    return JumpLimit(
        sprung_kg=m_s, unsprung_kg=masses.unsprung_kg, total_kg=m,
        sprung_bodies=dict(masses.sprung_bodies), unsprung_bodies=dict(masses.unsprung_bodies),
        stall_torque_nm=motor.stall_torque_nm, no_load_speed_radps=no_load,
        link_length_m=geo.thigh_length_m, leg_min_m=leg_min, leg_max_m=leg_max, gravity=g,
        locked=optimise(torques["envelope"], "locked"),
        retracted=optimise(torques["envelope"], "retracted"),
        stall_locked=optimise(torques["stall"], "locked"),
        stall_retracted=optimise(torques["stall"], "retracted"),
    )


# --------------------------------------------------------------------------------------------
# Report
# --------------------------------------------------------------------------------------------
_ROWS = (
    ("crouch leg length", "crouch_leg_m", "m", 4),
    ("takeoff leg length", "takeoff_leg_m", "m", 4),
    ("thrust time", "thrust_time_s", "s", 4),
    ("takeoff speed (sprung)", "takeoff_speed_mps", "m/s", 3),
    ("liftoff speed (CoM)", "liftoff_speed_mps", "m/s", 3),
    ("knee speed at takeoff", "knee_speed_radps", "rad/s", 2),
    ("knee torque at takeoff", "knee_torque_nm", "N m", 2),
    ("leg force at takeoff", "leg_force_n", "N", 1),
    ("knee work (both)", "knee_work_j", "J", 2),
    ("pick-up loss", "pickup_loss_j", "J", 2),
    ("CoM apex rise", "apex_rise_m", "m", 4),
    ("legs retracted by apex", "retract_by_apex_m", "m", 4),
    ("retraction gain", "retract_gain_m", "m", 4),
    ("gain if instant", "retract_gain_unlimited_m", "m", 4),
    ("wheel clearance, legs locked", "clearance_locked_m", "m", 4),
    ("wheel clearance, retracted", "clearance_retracted_m", "m", 4),
    ("time to apex", "time_to_apex_s", "s", 4),
    ("full retraction time", "retract_time_s", "s", 4),
    ("max clearance in flight, retr.", "clearance_flight_max_m", "m", 4),
    ("  at time after takeoff", "clearance_flight_max_time_s", "s", 4),
)


def format_jump_limit(result: JumpLimit) -> str:
    cases = (("envelope, locked", result.locked), ("envelope, retracted", result.retracted),
             ("stall, locked", result.stall_locked), ("stall, retracted", result.stall_retracted))
    lines = [
        f"masses: sprung {result.sprung_kg:.3f} kg, unsprung {result.unsprung_kg:.3f} kg, "
        f"total {result.total_kg:.3f} kg (from the plant)",
        f"motor: stall {result.stall_torque_nm:g} N m, no-load {result.no_load_speed_radps:.3f} "
        f"rad/s; link l = {result.link_length_m:g} m; legs {result.leg_min_m:g}.."
        f"{result.leg_max_m:g} m",
        "",
        f"{'':32s}" + "".join(f"{name:>21s}" for name, _ in cases),
    ]
    for label, key, unit, digits in _ROWS:
        cells = "".join(f"{getattr(c, key):21.{digits}f}" for _, c in cases)
        lines.append(f"{label + ' (' + unit + ')':32s}{cells}")
    cost = result.envelope_cost
    lines += [
        "",
        f"best wheel clearance: {result.locked.clearance_locked_m:.4f} m legs locked, "
        f"{result.retracted.clearance_retracted_m:.4f} m retracting in flight "
        f"(stall-torque bound {result.stall_locked.clearance_locked_m:.4f} / "
        f"{result.stall_retracted.clearance_retracted_m:.4f} m; the speed drop costs "
        f"{100 * cost['locked']:.0f} % / {100 * cost['retracted']:.0f} %)",
    ]
    return "\n".join(lines)
