"""Physical constants and tunables of DIABLO, as YAML-loadable dataclasses.

Every number says where it comes from:

* ``[T1]`` / ``[T2]``: the paper's Table I (specification) / Table II (M1502D motor);
* ``[maker]``: the maker's public robot description (DDTRobot/diablo-sim-env,
  ``diablo_mesh.urdf``), as summarised in ``docs/robot-facts.md``.
  The links' mass properties live in one place, the model file ``models/diablo.urdf``
  (with the battery we add to reach the paper's 22.90 kg); the 2D design model reads them
  from the plant (:mod:`diablo_drake.model.lumped`);
* ``[est]``: our estimate, with its reasoning next to it.

Conventions used throughout the package (robot frame: x forward, y left, z up):
every sagittal angle (head pitch, rod/pendulum angle, hip, knee and wheel joint angles) is a
right-handed rotation about the robot's +y axis. So a positive pendulum angle leans the hip
ahead of the wheel, a positive head pitch tips the nose down, and a wheel rolling forward turns
positive. Link frames of the leg follow the maker's: x along the link (from its proximal joint
to its distal one), z along the joint axis (+y of the robot on both sides).

Load overrides with :func:`load_params`, e.g. a YAML file holding only
``balance: {dt_s: 0.002}``.
"""


import dataclasses as dc
import math
from pathlib import Path

from diablo_drake.fields import check, sibling, spec
from diablo_drake.hardware.thermal import ThermalConfig
from diablo_drake.loader import load
from diablo_drake.yaml_io import read_yaml_data

GRAVITY = 9.81  # m/s^2
MAX_DURATION_S = 3600.0  # s: the longest run a config asks for (and its latest event)
#: The motor's torque-speed envelopes (hardware/motor.py builds them).
ENVELOPES = ("table2", "linear")


@dc.dataclass
class Geometry:
    """Dimensions. Table I where it gives them, else the maker's description."""

    total_mass_kg: float = 22.90  # [T1]
    width_m: float = 0.540  # [T1]
    length_m: float = 0.371  # [T1]
    height_standing_m: float = 0.491  # [T1]
    height_creeping_m: float = 0.260  # [T1] head resting on its rollers
    arm_length_m: float = 0.090  # L1 [T1]: hip-motor link arm, hip axis to coupler pin
    thigh_length_m: float = 0.140  # L2 [T1]: hip axis to knee (the knee motor drives it)
    coupler_length_m: float = 0.140  # L3 [T1]: passive link closing the parallelogram
    shin_length_m: float = 0.140  # L4 [T1]: knee to wheel axis (carries the wheel motor)
    wheel_radius_m: float = 0.0935  # R [T1]
    hip_offset_y_m: float = 0.18755  # [maker] hip joints at (0, +-y, 0) of the head frame
    wheel_offset_y_m: float = 0.0537  # [maker] wheel plane outboard of its shin
    roller_x_m: list[float] = dc.field(default_factory=lambda: [0.1562, -0.1135])  # [maker]
    roller_y_m: float = 0.08775  # [maker]
    roller_z_m: float = -0.101  # [maker] roller axle height in the head frame
    # [est] roller radius from the maker's roller inertia taken as a solid disc:
    # r = sqrt(2 Iyy / m) = sqrt(2 * 2.8907e-5 / 0.065911) = 0.0296 m.
    roller_radius_m: float = 0.0296
    # [est] The maker's zero pose is the crawl pose: with the head level the wheel axis sits
    # 2 L2 cos(2.8729/2) = 0.0376 m straight below the hip. Knee angle there (our sign, see
    # the module docstring: the knee points forward, so the thigh is rotated negatively
    # about +y from the shin): -2.8729 rad [maker, j1/j2 origins].
    knee_angle_crawl_rad: float = -2.8729
    # [est] Head top above the hip axis, chosen so both Table I heights hold with the
    # rollers: creeping 0.260 = (0.101 + 0.0296) + 0.1294.
    head_top_above_hip_m: float = 0.1294
    # [est] Standing knee angle: Table I standing height 0.491 = R + L_leg + 0.1294 gives
    # L_leg = 0.2681 m = 2 L cos(sigma2/2), sigma2 = -0.5851 rad. We take it as the knee's
    # straight-most limit (the real leg never locks straight).
    knee_angle_standing_rad: float = -0.5851

    @property
    def half_track_m(self) -> float:
        """Lateral distance from the head's centre plane to each wheel's contact plane (half
        the track): the hip offset plus the wheel plane's offset outboard of its shin."""
        return self.hip_offset_y_m + self.wheel_offset_y_m


@dc.dataclass
class Motor:
    """M1502D direct-drive motor [T2]. All six joints use it, without a gearbox.

    The torque-speed envelope (``hardware.motor.TorqueEnvelope``) is built from these
    figures; how each maps to the curve is written there. ``bus_voltage_v`` is the supply
    the robot runs on (24 V nominal; a sagging battery is lower): the no-load speed scales
    with it. ``envelope``: ``table2`` (the paper's rated point on the curve, default) or
    ``linear`` (the straight line from stall to no-load, to compare with).
    """

    stall_torque_nm: float = spec(17.0, lo=0.0, hi=1e4, lo_open=True)  # [T2]
    # The curve needs the rated point under the stall torque and before the no-load speed.
    rated_torque_nm: float = spec(9.6, lo=0.0, hi=sibling("stall_torque_nm"), lo_open=True)  # [T2]
    no_load_speed_rpm: float = spec(220.0, lo=0.0, hi=1e4, lo_open=True)  # [T2], rated voltage
    rated_speed_rpm: float = spec(115.0, lo=0.0, hi=sibling("no_load_speed_rpm"), lo_open=True,
                                  hi_open=True)  # [T2]
    encoder_counts_per_rev: int = spec(16384, lo=1, hi=2**24, integer=True)  # [T2]
    mass_kg: float = spec(2.6, lo=0.0, hi=1e4, lo_open=True)  # [T2]
    rated_voltage_v: float = spec(24.0, lo=0.0, hi=1e4, lo_open=True)  # [T2]
    stall_current_a: float = spec(15.5, lo=0.0, hi=1e4, lo_open=True)  # [T2], bus
    # [T2], bus, continuous: at most the stall current
    rated_current_a: float = spec(12.0, lo=0.0, hi=sibling("stall_current_a"), lo_open=True)
    # The driver's current limit: the stall current, the highest the table gives (it states
    # no separate peak). Lower it to model a current-limited driver; a driver may allow some
    # overcurrent, up to twice the stall current.
    current_limit_a: float = spec(15.5, lo=0.0, hi=sibling("stall_current_a", scale=2.0),
                                  lo_open=True, note="a driver may allow overcurrent")
    max_efficiency: float = spec(0.76, lo=0.0, hi=1.0, lo_open=True)  # [T2], "at least"
    # The supply [est: the rated voltage]: a sagging battery down to a quarter of the
    # rating, a fresh one to 1.25 x.
    bus_voltage_v: float = spec(24.0, lo=sibling("rated_voltage_v", scale=0.25, label=None),
                                hi=sibling("rated_voltage_v", scale=1.25, label=None))
    envelope: str = spec("table2", choices=ENVELOPES,
                         note="table2: Table II's rated point on the curve")
    # The windings' heating (hardware/thermal.py: the network, its calibration, derating).
    thermal: ThermalConfig = dc.field(default_factory=ThermalConfig)
    # [est] The share of braking energy the battery takes back, once the bus has fed the
    # other motors (scenarios/motor_load.py). 0: none (a driver that clamps its bus with a brake
    # resistor; the paper does not say DIABLO's drivers regenerate): the conservative figure.
    braking_return_efficiency: float = spec(0.0, lo=0.0, hi=1.0)

    @property
    def no_load_speed_radps(self) -> float:
        """The no-load speed at ``bus_voltage_v`` (rad/s): back-EMF proportional to speed."""
        return (self.no_load_speed_rpm * 2 * math.pi / 60
                * self.bus_voltage_v / self.rated_voltage_v)


@dc.dataclass
class BalanceDesign:
    """LQR design of the 8-state balance model (paper Sec. V-A).

    States [pitch, pendulum, x, pitch rate, pendulum rate, x rate, int pitch error,
    int x error]; inputs [hip torque, wheel torque], both sides lumped. Weights follow
    Bryson's rule, Q_ii = 1 / (largest acceptable deviation)^2, R_ii = 1 / (torque budget)^2
    [est]: pitch 0.02 rad (the paper's simulated pitch bound); pendulum 0.5 rad (its
    pendulum bound); position 0.5 m; rates 1 rad/s, 2 rad/s, 1 m/s; integrals
    0.1 rad s and 1 m s; torque budget 34 Nm for each lumped input (two 17 Nm motors).
    Pitch is weighted as a 0.05 rad bound, not the paper's 0.02 rad: the diagram's
    estimator-then-controller pipeline delays the torque by two ticks, and with the 0.02 rad
    weight the design's fastest pole (380 rad/s at 0.20 m) leaves no margin for a third
    (checked by the delayed closed loop in tests/test_design.py).
    """

    # controller period: 1 kHz [est; the paper's MCU rate is not given]. The plant steps at
    # it too, so a run's wall time grows as 1 / dt_s: measured on one core, a default run
    # (5 s) takes about 13 s at 1 ms and 90 s at the 0.1 ms floor, which keeps it under
    # 2 minutes (scripts can still ask for an hour-long run: duration_s).
    dt_s: float = spec(0.001, lo=1e-4, hi=0.01,
                       note="a default run: about 90 s of wall time at the floor, 13 s at 1 ms")
    # Each entry in range; with R_diag (and dt_s) they must also give a stabilising LQR at
    # the nominal leg length, which the config checks by solving its DARE
    # (diablo_drake.config.tree.design_problem).
    Q_diag: list[float] = spec([400.0, 4.0, 4.0, 1.0, 0.25, 1.0, 100.0, 1.0], size=8, lo=0.0,
                               hi=1e9, allowed="8 numbers in [0, 1e+09]; with R_diag, a "
                               "stabilising LQR (solved to check)")
    R_diag: list[float] = spec([1 / 34.0**2, 1 / 34.0**2], size=2, lo=1e-12, hi=1e9,
                               allowed="2 numbers in [1e-12, 1e+09]; with Q_diag, a "
                               "stabilising LQR (solved to check)")
    # Leg lengths the balance design covers: 0.06 m (lowest with the rollers 2 cm clear of
    # the ground at level head) up to standing (Table I). The knee reaches 0.0376 m (crawl).
    leg_length_min_m: float = spec(0.06, lo=0.04, hi=0.2681, hi_open=True)  # below the max
    # at most the knee's straight-most limit (Geometry.knee_angle_standing_rad)
    leg_length_max_m: float = spec(0.2681, lo=sibling("leg_length_min_m"), hi=0.2681,
                                   lo_open=True, note="the knee's straight-most limit")
    schedule_points: int = spec(50, lo=sibling("schedule_fit_degree", offset=1, label=None),
                                hi=1000, integer=True, note="more than the fit degree")
    # worst fit error 5e-5 of max |K| (`analyze`: max_fit_error)
    schedule_fit_degree: int = spec(6, lo=1, hi=10, integer=True)


@dc.dataclass
class DiabloParams:
    geometry: Geometry = dc.field(default_factory=Geometry)
    motor: Motor = dc.field(default_factory=Motor)
    balance: BalanceDesign = dc.field(default_factory=BalanceDesign)
    gravity: float = GRAVITY


def load_params(path: str | Path | None = None) -> DiabloParams:
    """Defaults, overridden by the YAML file at ``path`` (unknown keys are an error), checked
    against the fields' declared ranges (the same as a scenario's)."""
    if path is None:
        return DiabloParams()
    params = load(DiabloParams, read_yaml_data(path, "DiabloParams"), source=str(path))
    check(params, str(path))
    return params
