"""What the M1502D envelope allows DIABLO to carry standing and to turn on the spot:
arithmetic bounds, before any controller or simulation.

**Standing payload** (:func:`standing_statics`, :func:`standing_payload_bound`). Standing
still at leg length L with the head level (pitch 0), a payload whose CoM lies on the head's
z axis (over the hip axis: ``station.add_payload``'s box), each leg holds half the robot.
With the wheel axes fixed (rolling without slip, at rest), the generalized coordinates of
one side are the head pitch gamma, the hip sigma_1 and the knee sigma_2; in (gamma, theta,
L), theta = gamma + sigma_1 + sigma_2 / 2 the rod angle and L = 2 l cos(sigma_2 / 2), the
potential of both sides together (z from the wheel axis, g up) is::

    V / g = (m_h + m_p) L cos(theta) + m_h (z_h cos(gamma) - x_h sin(gamma))
            + m_leg ((L - L_w(L)) cos(theta) - p(L) sin(theta))

with the head's CoM (x_h, z_h) in the head frame from the hip axis, the leg's (a rigid shape
for a given L: the parallelogram ties the shin to the hip motor's arm) L_w along the rod
from the hip and p across it (forward), as
:func:`diablo_drake.model.lumped.lumped_planar_parameters` lumps them from the model file
(mass properties only, no simulation). The wheels' CoMs are on their axes and do not enter.
At rest every actuated generalized force balances gravity, ``tau = dV/dq``:

* the wheels: dV/dx = 0, so no wheel torque, and then the head pitch, which the hips and
  wheels share, gives dV/dgamma|sigma = 0: ``T = dV/dtheta|L = -dV/dgamma|theta,L = g m_h x_h``,
  the hips hold the head's forward CoM (2.7 N m at the maker's 2 cm, whatever the payload,
  which sits on the hip axis) and theta is the lean that puts the CoM over the wheels;
* the leg force ``F = dV/dL|theta = g ((m_h + m_p) cos(theta) + m_leg ((1 - L_w') cos(theta)
  - p' sin(theta)))``;
* per motor, the virtual-model map (``kinematics.leg_jacobian``):
  ``tau_hip = T / 2``, ``tau_knee = l |sin(sigma_2 / 2)| F / 2 + T / 4``.

The knee saturates first: the hips' torque does not grow with the payload at all, the
knees' grows by ``g l |sin(sigma_2/2)| / 2`` per kg (0.48 N m/kg at 0.20 m). Two limits of the
motor (``hardware.motor.TorqueEnvelope``):

* **peak**: the envelope at zero speed, its ceiling (17 N m, the stall torque at the stall
  current). Standing still the knee turns at zero speed, so this is what the envelope allows
  at all; the simulation's motors clamp at it. At 0.20 m: 17.5 kg.
* **continuous**: the rated 9.6 N m, the torque the motor holds indefinitely (its rated bus
  current, a thermal rating). Standing is a held load, so this is the payload the robot can
  *carry*: 2.1 kg at 0.20 m; the paper's 4 kg fits under it from a leg length of about
  0.22 m (the knee's lever shrinks as the leg straightens).

**Yaw rate on the spot** (:func:`yaw_rate_bound`). Turning at psi' with no forward speed,
each wheel rolls on a circle of the half track w (0.24125 m), at ``omega = psi' w / R``. The
envelope's driving torque falls to zero at the no-load speed, so ``psi' <= omega_0 R / w``
(8.93 rad/s at 24 V). Holding a steady turn costs no torque in the model (point contacts,
no rolling resistance; the wheels' gyroscopic roll torques, I_w omega psi', are taken by the
legs), so what limits it is the torque the balance needs on top: the yaw rate at which the
envelope still leaves each wheel a reserve ``tau_r`` of driving torque is
``psi' = R omega(tau_r) / w``, omega(tau_r) the speed where the driving limit equals tau_r.
At 3 rad/s (``yaw-3radps``) the wheels turn at 7.7 rad/s (74 rpm) and keep 13.4 N m each.
"""

from __future__ import annotations

import dataclasses as dc
import functools
import math

from diablo_drake.hardware.motor import TorqueEnvelope
from diablo_drake.model import kinematics
from diablo_drake.params import Geometry, Motor

#: The nominal standing leg length (config.NOMINAL_LEG_LENGTH_M: every standing scenario).
STANDING_LEG_M = 0.20
_GEOMETRY = Geometry()
_DL = 1e-4  # m: central difference of the leg's lumped CoM in L


@dc.dataclass(frozen=True)
class StandingStatics:
    """Static torques per motor (N m) standing still, head level, payload ``payload_kg``."""

    payload_kg: float
    leg_length_m: float
    rod_rad: float  # the lean that puts the CoM over the wheels
    leg_force_n: float  # per leg, along the rod (extending)
    rod_torque_nm: float  # per leg, generalized force on the rod angle
    hip_nm: float
    knee_nm: float


@functools.cache
def _leg(leg_length_m: float) -> dict:
    from diablo_drake.model.lumped import lumped_planar_parameters

    p = lumped_planar_parameters(leg_length_m)
    up = lumped_planar_parameters(leg_length_m + _DL)
    down = lumped_planar_parameters(leg_length_m - _DL)
    p["dL_w"] = (up["L_w"] - down["L_w"]) / (2 * _DL)
    p["dperp"] = (up["leg_com_perp_m"] - down["leg_com_perp_m"]) / (2 * _DL)
    return p


def standing_statics(payload_kg: float, leg_length_m: float = STANDING_LEG_M,
                     geometry: Geometry = _GEOMETRY) -> StandingStatics:
    """The module docstring's statics at ``leg_length_m`` with ``payload_kg`` on the head."""
    p = _leg(float(leg_length_m))
    g, L, m_leg, L_w, perp = p["g"], p["L"], p["m_leg"], p["L_w"], p["leg_com_perp_m"]
    m_up = p["m_head"] + payload_kg
    x_h = p["l"] * math.cos(p["phi"])
    T = g * p["m_head"] * x_h  # both legs
    # dV/dtheta = T:  -m_up L sin(th) - m_leg ((L - L_w) sin(th) + perp cos(th)) = m_h x_h
    # i.e. a sin(th) + b cos(th) = -m_h x_h, solved for the small root
    a, b = m_up * L + m_leg * (L - L_w), m_leg * perp
    theta = math.asin(-p["m_head"] * x_h / math.hypot(a, b)) - math.atan2(b, a)
    F = g * (m_up * math.cos(theta)
             + m_leg * ((1.0 - p["dL_w"]) * math.cos(theta) - p["dperp"] * math.sin(theta)))
    knee = float(kinematics.knee_from_leg_length(L, geometry.thigh_length_m))
    lever = geometry.thigh_length_m * abs(math.sin(0.5 * knee))
    F_side, T_side = 0.5 * F, 0.5 * T
    return StandingStatics(payload_kg=payload_kg, leg_length_m=L, rod_rad=theta,
                           leg_force_n=F_side, rod_torque_nm=T_side, hip_nm=T_side,
                           knee_nm=lever * F_side + 0.5 * T_side)


@dc.dataclass(frozen=True)
class PayloadBound:
    """The heaviest standing payload (kg) with the knee at ``torque_nm``."""

    payload_kg: float
    torque_nm: float
    limit: str  # "peak" (envelope ceiling) or "continuous" (rated torque)
    joint: str  # the joint that reaches it first
    leg_length_m: float
    unloaded: StandingStatics  # the torques with no payload
    at_bound: StandingStatics


def standing_payload_bound(limit: str = "peak", leg_length_m: float = STANDING_LEG_M,
                           motor: Motor | None = None) -> PayloadBound:
    """The payload at which the first joint (the knee) reaches the motor's ``limit``:
    ``peak``, the envelope at zero speed (``TorqueEnvelope.ceiling_nm``), or ``continuous``,
    the rated torque (``continuous_torque_nm``). Bisection on :func:`standing_statics`."""
    env = TorqueEnvelope.from_motor(motor or Motor())
    torque = {"peak": env.ceiling_nm, "continuous": env.continuous_torque_nm}[limit]
    unloaded = standing_statics(0.0, leg_length_m)
    if max(unloaded.hip_nm, unloaded.knee_nm) >= torque:
        raise ValueError(f"at {leg_length_m} m the unloaded robot already needs "
                         f"{max(unloaded.hip_nm, unloaded.knee_nm):.2f} N m > {torque} N m")
    lo, hi = 0.0, 1000.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        s = standing_statics(mid, leg_length_m)
        lo, hi = (mid, hi) if max(s.hip_nm, s.knee_nm) < torque else (lo, mid)
    at = standing_statics(lo, leg_length_m)
    joint = "knee" if at.knee_nm >= at.hip_nm else "hip"
    return PayloadBound(payload_kg=lo, torque_nm=torque, limit=limit, joint=joint,
                        leg_length_m=leg_length_m, unloaded=unloaded, at_bound=at)


@dc.dataclass(frozen=True)
class YawBound:
    """The highest yaw rate on the spot (rad/s) that leaves each wheel ``reserve_nm``."""

    yaw_rate_radps: float
    wheel_speed_radps: float
    reserve_nm: float
    half_track_m: float
    wheel_radius_m: float


def speed_for_torque(envelope: TorqueEnvelope, torque_nm: float) -> float:
    """The highest speed (rad/s) at which the envelope still drives with ``torque_nm``
    (bisection: the driving limit falls monotonically with speed)."""
    if torque_nm > envelope.driving_limit(0.0):
        return 0.0
    lo, hi = 0.0, envelope.no_load_radps
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if envelope.driving_limit(mid) >= torque_nm else (lo, mid)
    return lo


def yaw_rate_bound(reserve_nm: float = 0.0, motor: Motor | None = None,
                   geometry: Geometry = _GEOMETRY) -> YawBound:
    """``psi' = R omega / w`` at the wheel speed omega where the envelope's driving torque
    falls to ``reserve_nm`` (0: the no-load speed)."""
    env = TorqueEnvelope.from_motor(motor or Motor())
    omega = env.no_load_radps if reserve_nm <= 0.0 else speed_for_torque(env, reserve_nm)
    R, w = geometry.wheel_radius_m, geometry.half_track_m
    return YawBound(yaw_rate_radps=omega * R / w, wheel_speed_radps=omega,
                    reserve_nm=reserve_nm, half_track_m=w, wheel_radius_m=R)


def wheel_torque_left_at_yaw_rate(yaw_rate_radps: float, motor: Motor | None = None,
                                  geometry: Geometry = _GEOMETRY) -> float:
    """The driving torque (N m) each wheel still has turning on the spot at ``yaw_rate``."""
    env = TorqueEnvelope.from_motor(motor or Motor())
    return env.driving_limit(yaw_rate_radps * geometry.half_track_m / geometry.wheel_radius_m)


def summary() -> dict:
    """The bounds quoted in the module docstring and the reproduction rows."""
    env = TorqueEnvelope.from_motor(Motor())
    peak, cont = standing_payload_bound("peak"), standing_payload_bound("continuous")
    return {
        "standing_payload_peak_kg": peak.payload_kg,
        "standing_payload_continuous_kg": cont.payload_kg,
        "unloaded_knee_nm": peak.unloaded.knee_nm, "unloaded_hip_nm": peak.unloaded.hip_nm,
        "unloaded_rod_rad": peak.unloaded.rod_rad,
        "yaw_rate_no_load_radps": yaw_rate_bound().yaw_rate_radps,
        "yaw_rate_rated_torque_radps": yaw_rate_bound(env.continuous_torque_nm).yaw_rate_radps,
        "wheel_torque_left_at_3radps_nm": wheel_torque_left_at_yaw_rate(3.0),
    }
