"""The scenario's commands: the breakpoints carried forward into a :class:`CommandProfile`,
and the limits of what the wheels can do, to which a too-fast command is clamped."""

from diablo_drake.config.records import CommandPoint
from diablo_drake.control.commands import COMMAND_FIELDS, CommandProfile
from diablo_drake.control.modes import MODE
from diablo_drake.params import BalanceDesign, Geometry, Motor
from diablo_drake.yaml_io import short as _short


def _limits(config=None):
    """(shortest leg, longest leg, the wheels' no-load ground speed, half the track) of a
    config's design and motor (None: the defaults)."""
    b = config.controllers.balance if config is not None else BalanceDesign()
    motor = config.robot.motor if config is not None else Motor()
    g = Geometry()
    v_max = motor.no_load_speed_radps * g.wheel_radius_m
    return b.leg_length_min_m, b.leg_length_max_m, v_max, g.half_track_m



def command_limit_warnings(speed, yaw_rate, where: str, v_max: float, half_track: float):
    """The warnings for a speed or yaw rate beyond what the wheels can do (clamped)."""
    out = []
    if speed is not None and abs(speed) > v_max:
        out.append(f"{where}speed_mps={_short(speed)} is beyond the wheels' no-load speed "
                   f"{v_max:.2f} m/s: clamped to +-{v_max:.2f} m/s")
    if yaw_rate is not None and abs(yaw_rate) * half_track > v_max:
        out.append(f"{where}yaw_rate_radps={_short(yaw_rate)} needs a wheel speed beyond the "
                   f"no-load {v_max:.2f} m/s: clamped to +-{v_max / half_track:.2f} rad/s")
    return out


def command_defaults(config) -> dict:
    """Values a field takes until a breakpoint sets it: the initial pose held."""
    leg = config.initial.leg_length_m
    return {"speed_mps": 0.0, "yaw_rate_radps": 0.0, "leg_length_m": float(leg),
            "pitch_rad": float(config.initial.pitch_rad), "roll_rad": 0.0, "split_rad": 0.0}


def command_profile(config) -> CommandProfile:
    """Breakpoints with the omitted fields carried forward, clamped to what the wheels do."""
    points = config.commands or [CommandPoint(t=0.0)]
    current = command_defaults(config)
    _, _, v_max, half_track = _limits(config)
    limits = {"speed_mps": v_max, "yaw_rate_radps": v_max / half_track}
    times, values = [], {name: [] for name in COMMAND_FIELDS}
    for point in points:
        times.append(float(point.t))
        for name in COMMAND_FIELDS:
            value = getattr(point, name)
            if value is not None:
                current[name] = float(value)
                if name in limits:
                    current[name] = max(-limits[name], min(limits[name], current[name]))
            values[name].append(current[name])
    wave = config.split_wave
    requests = tuple((float(p.t), MODE[p.mode]) for p in points if p.mode is not None)
    return CommandProfile(
        times=tuple(times), values={k: tuple(v) for k, v in values.items()},
        split_amplitude_rad=float(wave.amplitude_rad),
        split_frequency_hz=float(wave.frequency_hz), split_start_s=float(wave.start_s),
        mode_requests=requests)
