"""The records of the config tree, each field with its range (:mod:`diablo_drake.fields`);
the tree itself is :class:`diablo_drake.config.tree.DiabloConfig`."""

# No `from __future__ import annotations`: the loader reads the real types.

import dataclasses as dc
import math

from pydrake.multibody.plant import MultibodyPlantConfig

from diablo_drake.control.balance import LeanPlanning
from diablo_drake.control.speed_shaper import SpeedShaping
from diablo_drake.fields import OpenRecord, Spec, at, declare_struct, spec
from diablo_drake.hardware.sensors import SensorNoise
from diablo_drake.hardware.thermal import DEFAULT_AMBIENT_C
from diablo_drake.model.terrain import TERRAIN_FRICTION
from diablo_drake.params import MAX_DURATION_S, BalanceDesign, Motor

MIN_BREAKPOINT_SPAN_S = 0.001  # s between command breakpoints: the controller period
TILT_LIMIT_RAD = 1.2  # the "fell" bound on |pitch| and |pendulum| (metrics.FALL_ANGLE_RAD)
# The paper carries 80 kg crawling (head on its rollers, Sec. III-A): the bound leaves room
# above that claim to probe it (standing, the knees hold far less: analysis/envelope_bounds).
MAX_PAYLOAD_KG = 100.0
MAX_SENSOR_DELAY_S = 0.1  # 100 ms: far beyond what balance survives, still a short buffer
NOMINAL_LEG_LENGTH_M = 0.20  # the fixed gains (yaw, split, height's mass) are designed here
# A leg length anywhere in the tree lies in the balance design's range.
LEG_MIN = at("controllers.balance.leg_length_min_m")
LEG_MAX = at("controllers.balance.leg_length_max_m")

POSES = ("standing", "crawl", "trim")
REQUESTABLE_MODES = ("balance", "crawl", "stand_up", "sit_down", "jump")


class ScenarioWarning(UserWarning):
    """A configuration is valid but asks for something the robot cannot do (too fast)."""


def _sigma(default: float):
    return spec(default, lo=0.0, hi=100.0)


@dc.dataclass
class Initial:
    """Initial pose, at rest. ``pose: standing`` (default): both legs at ``leg_length_m``
    with rod angle ``pendulum_rad`` (rad, about +y, positive: hips ahead of the wheels),
    head pitch ``pitch_rad``, balancing. ``pose: trim``: the same leg length at the balance
    trim (the rod leant until the CoM is over the wheels: no lurch at start; the pendulum
    field is ignored). ``pose: crawl``: head level on its rollers, legs folded (the other
    fields are ignored), in crawl mode."""

    pendulum_rad: float = spec(0.0, lo=-TILT_LIMIT_RAD, hi=TILT_LIMIT_RAD, lo_open=True,
                               hi_open=True)
    pitch_rad: float = spec(0.0, lo=-TILT_LIMIT_RAD, hi=TILT_LIMIT_RAD, lo_open=True,
                            hi_open=True)
    leg_length_m: float = spec(0.20, lo=LEG_MIN, hi=LEG_MAX)
    pose: str = spec("standing", choices=POSES)


@dc.dataclass
class CommandPoint:
    """One breakpoint of the command profile; ``None`` keeps the previous value."""

    # bounded (t = 1e300 overflowed span**2 in the profile) and, by the tree's rules, sorted
    # and spaced (a span of 1e-200 s divided by zero)
    t: float = spec(0.0, lo=0.0, hi=MAX_DURATION_S, unit="s",
                    note=f"the first 0, then increasing by >= {MIN_BREAKPOINT_SPAN_S:g} s")
    speed_mps: float | None = spec(None, lo=-10.0, hi=10.0,
                                   note="beyond the wheels' no-load speed clamped with a warning")
    yaw_rate_radps: float | None = spec(None, lo=-50.0, hi=50.0,
                                        note="beyond what the wheels can do clamped with a "
                                             "warning")
    leg_length_m: float | None = spec(None, lo=LEG_MIN, hi=LEG_MAX)
    pitch_rad: float | None = spec(None, lo=-TILT_LIMIT_RAD, hi=TILT_LIMIT_RAD)
    roll_rad: float | None = spec(None, lo=-TILT_LIMIT_RAD, hi=TILT_LIMIT_RAD)
    split_rad: float | None = spec(None, lo=-TILT_LIMIT_RAD, hi=TILT_LIMIT_RAD)
    # A mode request from t on (control/modes.py): stand_up (from crawl), sit_down and
    # jump (from balance); the robot changes mode when the request changes.
    mode: str | None = spec(None, choices=REQUESTABLE_MODES)


@dc.dataclass
class SplitWave:
    """A sinusoid added to the split command from ``start_s`` on."""

    amplitude_rad: float = spec(0.0, lo=0.0, hi=TILT_LIMIT_RAD)
    frequency_hz: float = spec(1.0, lo=0.0, hi=50.0, lo_open=True)
    start_s: float = spec(0.0, lo=0.0, hi=math.inf, hi_open=True)


@dc.dataclass
class Push:
    """A force (N, world axes) on the head's origin from ``t`` for ``duration_s``."""

    t: float = spec(0.0, lo=0.0, hi=math.inf, hi_open=True, unit="s")
    duration_s: float = spec(0.1, lo=0.0, hi=MAX_DURATION_S, lo_open=True)
    force_n: list[float] = spec([0.0, 0.0, 0.0], size=3, lo=-1e4, hi=1e4,
                                note="N, world x y z")


@dc.dataclass
class NoiseModel:
    """The sensors' noise figures (:class:`~diablo_drake.hardware.sensors.SensorNoise`,
    whose docstring gives their sources); ``scale`` multiplies every white-noise sigma."""

    gyro_sigma_radps: float = _sigma(SensorNoise.gyro_sigma_radps)
    accel_sigma_mps2: float = _sigma(SensorNoise.accel_sigma_mps2)
    gyro_bias_sigma_radps: float = _sigma(SensorNoise.gyro_bias_sigma_radps)
    accel_bias_sigma_mps2: float = _sigma(SensorNoise.accel_bias_sigma_mps2)
    joint_rate_sigma_radps: float = _sigma(SensorNoise.joint_rate_sigma_radps)
    encoder_counts_per_rev: int = spec(SensorNoise.encoder_counts_per_rev, lo=16, hi=2**24,
                                       integer=True)
    scale: float = _sigma(SensorNoise.scale)


@dc.dataclass
class Sensors:
    noise: bool = True  # white noise and biases on; off: ideal sensors (still quantised)
    # pure delay (s) on the IMU and encoder signals into the controller
    delay_s: float = spec(0.0, lo=0.0, hi=MAX_SENSOR_DELAY_S)
    # Gyro xyz (rad/s), accel xyz (m/s^2); None: drawn from the seed (noise on only).
    imu_bias: list[float] | None = spec(None, size=6, lo=-10.0, hi=10.0, note="or null")
    noise_model: NoiseModel = dc.field(default_factory=NoiseModel)

    def sensor_noise(self) -> SensorNoise:
        return SensorNoise(enabled=bool(self.noise), **dc.asdict(self.noise_model))


@dc.dataclass
class World:
    """The robot's surroundings beyond the terrain."""

    # The air the motors shed their heat to (hardware/thermal.py); the default is the motors'
    # rating ambient. Table II's operating range is -15 to 45 C; the field allows a margin.
    ambient_c: float = spec(DEFAULT_AMBIENT_C, lo=-40.0, hi=60.0, unit="C",
                            note="Table II operates -15 to 45")


@dc.dataclass
class WheelConfig:
    """The wheel motor's construction (model/wheel_rotor.py)."""

    # The share of the wheel link's mass that spins (the rotor and tyre); the rest is the
    # stator, fixed to the shin. 1: the maker's file, which lumps the whole hub motor into
    # the wheel (the default until a rotor is measured: model/wheel_rotor.py says why).
    spinning_mass_fraction: float = spec(1.0, lo=0.1, hi=1.0)


@dc.dataclass
class RobotConfig:
    """The robot's variations (the controllers keep the nominal design). Its geometry and
    mass properties are the model file's (``models/diablo.urdf``); the motors' figures are
    Table II's."""

    motor: Motor = dc.field(default_factory=Motor)
    # the head body's mass and rotational inertia
    head_mass_scale: float = spec(1.0, lo=0.1, hi=3.0)
    head_com_offset_m: list[float] = spec([0.0, 0.0, 0.0], size=3, lo=-0.1, hi=0.1,
                                          note="head frame")
    # tyre-ground dynamic mu; None: the model's 0.8
    wheel_friction: float | None = spec(None, lo=0.0, hi=2.0 * TERRAIN_FRICTION[1],
                                        lo_open=True, hi_open=True, note="or null")
    motor_torque_scale: list[float] = spec([1.0] * 6, size=6, lo=0.0, hi=2.0,
                                           note="per motor, ACTUATORS order")
    wheel: WheelConfig = dc.field(default_factory=WheelConfig)


@dc.dataclass
class HeightGains:
    """Leg-length PD (control/height.py), per unit carried mass."""

    kp: float = spec(300.0, lo=0.0, hi=1e6, unit="1/s^2")
    kd: float = spec(24.0, lo=0.0, hi=1e5, unit="1/s")


@dc.dataclass
class RollGains:
    """Roll PD on the legs' force difference (control/roll.py)."""

    kp: float = spec(800.0, lo=0.0, hi=1e6, unit="N/rad")
    kd: float = spec(75.0, lo=0.0, hi=1e5, unit="N s/rad")


@dc.dataclass
class YawGains:
    """Yaw LQR (control/yaw.py). ``gain`` None: the antisymmetric design, scheduled over the
    leg length; a list of 4 (on yaw, split, yaw rate, split rate errors): that fixed gain.
    ``gain_scale`` multiplies either."""

    gain: list[float] | None = spec(None, size=4, lo=-1e4, hi=1e4,
                                    note="or null: the designed schedule")
    gain_scale: float = spec(1.0, lo=0.0, hi=100.0)
    max_angle_error_rad: float = spec(0.3, lo=0.0, hi=math.pi, lo_open=True)
    # Under a split, let the head yaw by psi_c = (L / w) cos(theta) sin(split / 2), which
    # keeps both wheels' ground speeds equal (control/yaw.py derives it), instead of holding
    # the heading: a law of the yaw controller for any split command (the wave, breakpoints,
    # teleop), so here and not in split_wave. Off: the heading is held.
    head_counter_yaw: bool = False


@dc.dataclass
class SplitGains:
    """Split PD (control/split.py). None: the antisymmetric design, scheduled."""

    kp: float | None = spec(None, lo=0.0, hi=1e4, unit="N m/rad", together="kd",
                            note="or null: the designed schedule")
    kd: float | None = spec(None, lo=0.0, hi=1e4, unit="N m s/rad", together="kp",
                            note="or null: the designed schedule")
    # The split's gravity fed forward with its command (the design's static balance,
    # -16.2 N m/rad at 0.20 m, scheduled with the leg length when kp/kd are the design's).
    gravity_feedforward: bool = True


@dc.dataclass
class ControllersConfig(OpenRecord):
    """Every controller's gains, at ``controllers.<name>``. A controller registered with a
    config record (``diablo_drake.controller.register_controller``, its
    ``ControllerSpec.config``) adds its own key here, loaded and checked like these."""

    # The balance LQR: Q, R, the controller period dt_s (every held system runs at it),
    # the leg-length range and the gain schedule's fit.
    balance: BalanceDesign = dc.field(default_factory=BalanceDesign)
    height: HeightGains = dc.field(default_factory=HeightGains)
    roll: RollGains = dc.field(default_factory=RollGains)
    yaw: YawGains = dc.field(default_factory=YawGains)
    split: SplitGains = dc.field(default_factory=SplitGains)
    # The speed command's acceleration and jerk limits (control/speed_shaper.py).
    speed_shaping: SpeedShaping = dc.field(default_factory=SpeedShaping)
    # The planned lean (control/balance.py PlannedBalanceLaw): the speed command as the
    # design model's flat output, a reference the LQR can follow; off by default.
    lean_planning: LeanPlanning = dc.field(default_factory=LeanPlanning)


# --------------------------------------------------------------------------------------------
# Drake's plant config, held as it is (``plant:`` in a file)
# --------------------------------------------------------------------------------------------
#: The SAP-solved approximations: the legs' ball constraints need SAP (model/robot.py).
CONTACT_APPROXIMATIONS = ("lagged", "similar", "sap")
declare_struct(
    MultibodyPlantConfig,
    settable={
        "discrete_contact_approximation": Spec(choices=CONTACT_APPROXIMATIONS,
                                               note="all solved by SAP"),
        # SAP's near-rigid regime (Drake's default 1): a constraint stiffer than this
        # fraction of the time step's is treated as near-rigid.
        "sap_near_rigid_threshold": Spec(lo=0.0, hi=100.0),
    },
    derived={
        "time_step": "set by the build: the plant steps at the controller period "
                     "(set controllers.balance.dt_s)",
        "use_sampled_output_ports": "set by the build: off only in the linearisation's",
        "contact_model": "set by the build: point contact (the tyres, rollers and terrain "
                         "carry point-contact materials)",
        "penetration_allowance": "not used: every contact geometry has its own stiffness",
        "stiction_tolerance": "not used by SAP",
        "contact_surface_representation": "not used by point contact",
        "adjacent_bodies_collision_filters": "kept at Drake's default (true): the model "
                                             "relies on it",
    })


def plant_config() -> MultibodyPlantConfig:
    """The plant's settings a config starts from (``robot.make_plant_config``'s)."""
    return MultibodyPlantConfig(contact_model="point", discrete_contact_approximation="lagged")
