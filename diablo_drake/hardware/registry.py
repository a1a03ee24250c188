"""The station's sensors, registered: :class:`SensorSpec` and :func:`default_sensors`.

A sensor is registered like a controller (``controller.default_controllers``): by name, as a
:class:`SensorSpec` holding its law, its output layout and port, its noise stream, its
per-run bias, the channel groups a fault can target, and the symmetries it breaks. The
station (:func:`diablo_drake.station.build_station`) builds every registered sensor, puts
all of them through the sensor faults and the sensor delay, and exports each one's output
port; the controller wires an output whose name is an optional estimator input
(``heading``); :meth:`diablo_drake.DiabloSimulation.reset` reseeds them all
(:func:`reseed_sensors`). ``docs/sensors.md`` describes the contract and how to add one.

A law-based sensor (the default form) is a plain object read once per tick by
:class:`LawSensor`::

    law.noise_size                        # unit white-noise samples per tick (0: none)
    law.reading(state, noise, bias) -> list   # the output, ``layout`` order

``state``: the plant's ``[q, v]`` (a numpy array, of AutoDiffXd for ``T = AutoDiffXd``);
``noise``: this tick's samples of the sensor's own seeded stream (None with the noise off);
``bias``: the run's biases (a list, ``SensorSpec.bias``'s draw).
"""

from __future__ import annotations

import dataclasses as dc
from collections.abc import Callable

import numpy as np
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from diablo_drake.errors import InputError
from diablo_drake.hardware.faults import ENCODER_CHANNELS, IMU_CHANNELS, SensorChannels
from diablo_drake.hardware.sensors import (
    ImuSensor,
    JointEncoders,
    declare_noise,
    draw_imu_bias,
    set_noise_seed,
)
from diablo_drake.signals import IMU, JOINTS, Layout
from diablo_drake.systems import SCALARS, as_array

# Noise streams: the same seed drives every sensor's own stream, apart.
ENCODER_NOISE_STREAM, IMU_NOISE_STREAM = 1, 2

#: The closed loop's structural symmetry directions a sensor can break
#: (``SensorSpec.breaks``): the names the linearisation's neutral-direction candidates use.
SYMMETRIES = {
    "position x": "the base's world x (flat ground; only the wheels' odometry sees it)",
    "position y": "the base's world y (no sensor measures it)",
    "heading": "the base's yaw about world z (gravity and flat ground are invariant about z; "
               "the IMU senses only the yaw rate)",
    "wheel angles": "each wheel's angle (a sphere to the ground)",
    "estimator x offset": "the estimator's x offset (x0) against the references of x",
    "estimator yaw offset": "the estimator's yaw against the references of yaw",
}

# The station's own outputs: a sensor's port may not take one of these names.
STATION_OUTPUTS = ("plant_state", "torque", "measured_torque", "query_object",
                   "contact_results", "body_poses")


class SensorError(InputError):
    """A sensor registration the station cannot build (a clash of names or streams)."""


@dc.dataclass(frozen=True)
class SensorBuild:
    """What a sensor's builder is handed: the config, the station's builder, its plant
    (finalised, its default positions set), the robot's handles and the plant-state indices
    of the six motors (``ACTUATORS`` order). A builder that adds systems besides the
    sensor's own names them in ``systems``."""

    config: object  # DiabloConfig
    builder: object
    plant: object
    robot: object  # model.robot.DiabloHandles
    actuated_positions: list
    actuated_velocities: list
    systems: dict = dc.field(default_factory=dict)  # the station's systems by name (add yours)

    @property
    def dt_s(self) -> float:
        return float(self.config.dt_s)

    @property
    def noise(self):
        """The config's :class:`~diablo_drake.hardware.sensors.SensorNoise` (``enabled``
        False in the linearisation build)."""
        return self.config.noise

    def noise_stream(self, stream: int | None):
        """``(period_s, seed, stream)`` of a sensor's own seeded noise, or None (noise off,
        or no stream)."""
        if stream is None or not self.noise.enabled:
            return None
        return (self.dt_s, int(self.config.seed), int(stream))


@dc.dataclass(frozen=True)
class SensorSpec:
    """One sensor of the station.

    ``make_law(build: SensorBuild) -> law``: the law (module docstring), wrapped as a
    :class:`LawSensor` on the plant's state. ``layout``: the output's channel names (a
    :class:`~diablo_drake.signals.Layout`). ``output``: the output port's name, on the
    sensor system and on the station (an optional estimator input by that name reads it:
    ``heading``). ``noise_stream``: the id of its own seeded white-noise stream (one per
    sensor: the seed is shared), or None. ``bias(config, seed) -> list``: its per-run biases
    (zeros with the noise off), or None. ``targets``: named channel groups a fault can target
    (``all`` and each channel's name are implicit); ``rates``: rate channel -> the channel
    it is the derivative of (it reads zero while that one is stuck). ``breaks``: the
    :data:`SYMMETRIES` this sensor makes observable, for the linearisation (the closed loop
    is no longer invariant along those directions alone). ``system(build, name) -> system``:
    instead of ``make_law``, add the sensor's systems to ``build.builder`` and return the one
    named ``name`` whose ``output`` port is the reading (it has ``seed_index`` and
    ``set_seed``, and ``set_bias`` when ``bias`` is given).
    """

    make_law: Callable | None
    layout: Layout
    output: str
    noise_stream: int | None = None
    bias: Callable | None = None
    targets: dict = dc.field(default_factory=dict)
    rates: dict = dc.field(default_factory=dict)
    breaks: tuple[str, ...] = ()
    system: Callable | None = None

    def channels(self, name: str) -> SensorChannels:
        """Its frame as the faults and the delay see it."""
        return SensorChannels(name, self.output, tuple(self.layout.names), dict(self.targets),
                              dict(self.rates))


@TemplateSystem.define("LawSensor_", T_list=SCALARS)
def LawSensor_(T):
    class Impl(LeafSystem_[T]):
        """A registered sensor's law (:mod:`diablo_drake.hardware.registry`) on the plant's
        state, memoryless, with its own seeded noise and its biases as parameters.

        .. pydrake_system::

            name: LawSensor
            input_ports:
            - plant_state
            output_ports:
            - reading

        ``plant_state``: the plant's [q, v]; the output port is named by the spec's
        ``output`` (``reading`` when built without one), in its ``layout``.
        """

        def _construct(self, law, state_size: int, size: int, output: str = "reading",
                       noise_stream=None, bias=(), converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.law, self.state_size, self.size, self.output = law, state_size, size, output
            self.noise_stream = noise_stream
            self.bias = tuple(float(b) for b in bias)
            self.state_port = self.DeclareVectorInputPort("plant_state", state_size)
            self.bias_index = None
            if self.bias:  # a parameter: a new seed changes them without a rebuild
                self.bias_index = self.DeclareNumericParameter(
                    BasicVector_[T]([T(b) for b in self.bias]))
            self._draw = None
            self.seed_index = None
            if noise_stream is not None and law.noise_size > 0:
                self._draw = declare_noise(self, T, law.noise_size, True, noise_stream)
            self.DeclareVectorOutputPort(output, size, self._calc)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.law, other.state_size, other.size, other.output,
                            other.noise_stream, other.bias, converter=converter)

        def set_seed(self, context, seed: int) -> None:
            """The own noise stream's seed in this system's ``context``."""
            set_noise_seed(self, context, seed)

        def set_bias(self, context, bias) -> None:
            """The biases in this system's ``context``."""
            if self.bias_index is None:
                return
            context.get_mutable_numeric_parameter(self.bias_index).SetFromVector(
                np.asarray(bias, dtype=float))

        def _calc(self, context, output):
            noise = None if self._draw is None else self._draw(context)
            bias = [] if self.bias_index is None else \
                context.get_numeric_parameter(self.bias_index).CopyToVector().tolist()
            output.SetFromVector(as_array(
                self.law.reading(self.state_port.Eval(context), noise, bias)))

    return Impl


LawSensor = LawSensor_[None]


def imu_bias(config, seed: int | None = None) -> np.ndarray:
    """The run's IMU biases: the config's, or drawn from the seed (zero with noise off)."""
    noise = config.noise
    if not noise.enabled:
        return np.zeros(6)
    if config.sensors.imu_bias is not None:
        return np.asarray(config.sensors.imu_bias, dtype=float)
    return draw_imu_bias(noise, np.random.default_rng(config.seed if seed is None else seed))


def _encoders(build: SensorBuild, name: str):
    plant = build.plant
    encoders = build.builder.AddNamedSystem(name, JointEncoders(
        build.actuated_positions, build.actuated_velocities, plant.num_multibody_states(),
        build.noise, build.noise_stream(ENCODER_NOISE_STREAM)))
    build.builder.Connect(plant.get_state_output_port(), encoders.GetInputPort("plant_state"))
    return encoders


def _imu(build: SensorBuild, name: str):
    """Drake's ideal gyro and accelerometer on the IMU frame (the systems ``gyroscope`` and
    ``accelerometer``), then the BMI088's bias and noise (the system ``name``)."""
    from pydrake.systems.sensors import Accelerometer, Gyroscope

    builder, plant, handles = build.builder, build.plant, build.robot
    X_HI = handles.imu.GetFixedPoseInBodyFrame()
    gyro = builder.AddNamedSystem("gyroscope", Gyroscope(handles.head, X_HI))
    accel = builder.AddNamedSystem(
        "accelerometer",
        Accelerometer(handles.head, X_HI, plant.gravity_field().gravity_vector()))
    for sensor in (gyro, accel):
        builder.Connect(plant.get_body_poses_output_port(), sensor.get_body_poses_input_port())
        builder.Connect(plant.get_body_spatial_velocities_output_port(),
                        sensor.get_body_velocities_input_port())
    builder.Connect(plant.get_body_spatial_accelerations_output_port(),
                    accel.get_body_accelerations_input_port())
    imu = builder.AddNamedSystem(name, ImuSensor(build.noise, imu_bias(build.config),
                                                 build.noise_stream(IMU_NOISE_STREAM)))
    builder.Connect(gyro.get_measurement_output_port(), imu.GetInputPort("angular_velocity"))
    builder.Connect(accel.get_measurement_output_port(), imu.GetInputPort("specific_force"))
    build.systems.update(gyroscope=gyro, accelerometer=accel)
    return imu


def default_sensors() -> dict[str, SensorSpec]:
    """The robot's own sensors, by name (the system's name; the output port in brackets):
    the BMI088 IMU (``imu``) and the joint encoders with the motor drivers' rates
    (``joints``). The order is the faults' and the delay's frame order."""
    return {
        "imu": SensorSpec(None, IMU, IMU_CHANNELS.port, noise_stream=IMU_NOISE_STREAM,
                          bias=imu_bias, targets=IMU_CHANNELS.targets, system=_imu),
        "encoders": SensorSpec(None, JOINTS, ENCODER_CHANNELS.port,
                               noise_stream=ENCODER_NOISE_STREAM,
                               targets=ENCODER_CHANNELS.targets, rates=ENCODER_CHANNELS.rates,
                               system=_encoders),
    }


def check_sensors(specs: dict) -> None:
    """:class:`SensorError` for registrations that would clash: two outputs, two noise
    streams or two channels of one name, a station output's name, an unknown symmetry."""
    seen_outputs, seen_streams, seen_channels = {}, {}, {}
    for name, spec in specs.items():
        if spec.output in STATION_OUTPUTS:
            raise SensorError(f"sensors[{name!r}].output={spec.output!r}: a station output "
                              f"of its own ({', '.join(STATION_OUTPUTS)})")
        for what, key, seen in (("output", spec.output, seen_outputs),
                                ("noise_stream", spec.noise_stream, seen_streams)):
            if key is not None and key in seen:
                raise SensorError(f"sensors[{name!r}].{what}={key!r}: sensor {seen[key]!r} "
                                  "has it already")
            seen[key] = name
        for channel in spec.layout.names:
            if channel in seen_channels:
                raise SensorError(f"sensors[{name!r}].layout: channel {channel!r} is a "
                                  f"channel of sensor {seen_channels[channel]!r} already "
                                  "(channel names label the fault and delay state)")
            seen_channels[channel] = name
        unknown = sorted(set(spec.breaks) - set(SYMMETRIES))
        if unknown:
            raise SensorError(f"sensors[{name!r}].breaks={unknown}: allowed {list(SYMMETRIES)}")


def build_sensor(build: SensorBuild, name: str, spec: SensorSpec):
    """Add one registered sensor to the station's builder; returns its system (named
    ``name``)."""
    if spec.system is not None:
        return spec.system(build, name)
    law = spec.make_law(build)
    bias = () if spec.bias is None else tuple(spec.bias(build.config, None))
    plant = build.plant
    system = build.builder.AddNamedSystem(name, LawSensor(
        law, plant.num_multibody_states(), spec.layout.size, spec.output,
        build.noise_stream(spec.noise_stream), bias))
    build.builder.Connect(plant.get_state_output_port(), system.GetInputPort("plant_state"))
    return system


def reseed_sensors(specs: dict, systems: dict, root_context, config, seed: int) -> None:
    """Every registered sensor's noise stream on ``seed``, and its biases drawn from it, in
    the diagram's context ``root_context`` (``systems``: the built systems by name)."""
    for name, spec in specs.items():
        system = systems[name]
        context = system.GetMyMutableContextFromRoot(root_context)
        if getattr(system, "seed_index", None) is not None:  # None: no noise of its own
            system.set_seed(context, int(seed))
        if spec.bias is not None:
            system.set_bias(context, spec.bias(config, int(seed)))


__all__ = ["LawSensor", "SYMMETRIES", "SensorBuild", "SensorError", "SensorSpec",
           "build_sensor", "check_sensors", "default_sensors", "imu_bias", "reseed_sensors"]
