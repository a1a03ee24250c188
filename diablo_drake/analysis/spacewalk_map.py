"""The spacewalk's frequency x speed map: which split waves the robot carries.

The paper (Fig. 10) swings the split angle sinusoidally up to 0.5 rad while moving at 2 m/s
and gives no frequency. The wave's cost is in the wheels: with the heading held, the split
moves each wheel fore and aft of its hip, at up to ``L cos(theta) s'/2`` (0.31 m/s at 1 Hz,
L = 0.20 m), on top of the robot's speed, and the wheel motor turns relative to its shin,
which turns with the split as well (``s'/2``). With the head counter-yawing
(``controllers.yaw.head_counter_yaw``, :mod:`diablo_drake.control.yaw`) the wheels keep
equal ground speeds and only the shin's turn is left.

:func:`spacewalk_map` runs the built-in ``spacewalk`` scenario through the scenario runner
at each (frequency, speed, yaw mode) with config overrides: the wave's frequency, the speed
command scaled (the same ramp, 0.5 .. 3.5 s, to the cell's speed), the duration (the wave's
grow-in period and ``periods`` full periods from its 4.5 s start) and the yaw mode. Each row
has: whether the robot fell, the largest |split| reached, the largest |speed - command|
during the wave and the peak wheel speeds relative to the no-load speed (the motors' joint
speed, which the torque envelope sees, and the wheel centre's ground speed over the no-load
ground speed), all up to the fall if it fell. :func:`plot_spacewalk_map` draws the map.
"""

from __future__ import annotations

import dataclasses as dc
import math
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

FREQUENCIES_HZ = (0.2, 0.3, 0.5, 0.7, 1.0)
SPEEDS_MPS = (1.0, 1.5, 2.0)
YAW_MODES = ("held", "counter_yaw")  # controllers.yaw.head_counter_yaw false, true
SCENARIO = "spacewalk"
#: The pass bounds of the reproduction's spacewalk rows (diablo_drake/scenarios/claims.py):
#: the split reaches 95 % of its amplitude, the speed stays within 0.1 m/s of the command.
SPLIT_FRACTION = 0.95


@dc.dataclass(frozen=True)
class Cell:
    frequency_hz: float
    speed_mps: float
    yaw_mode: str = "held"  # or "counter_yaw"


def cell_overrides(cell: Cell, *, scenario: str = SCENARIO, periods: int = 2,
                   seed: int | None = None) -> dict:
    """The config overrides (``load_config``'s) of ``cell`` over ``scenario``."""
    from diablo_drake.config import to_dict
    from diablo_drake.scenarios.config import load_scenario

    if cell.yaw_mode not in YAW_MODES:
        raise ValueError(f"yaw_mode={cell.yaw_mode!r}: allowed {YAW_MODES}")
    base = load_scenario(scenario, warn=False)
    commands = to_dict(base)["commands"]
    top = max(abs(p["speed_mps"]) for p in commands if p["speed_mps"] is not None)
    for point in commands:
        if point["speed_mps"] is not None and top > 0:
            point["speed_mps"] = point["speed_mps"] * cell.speed_mps / top
    start = base.split_wave.start_s
    overrides = {
        "duration_s": start + (1 + periods) / cell.frequency_hz,
        "commands": commands,
        "split_wave": {"frequency_hz": float(cell.frequency_hz)},
        "controllers": {"yaw": {"head_counter_yaw": cell.yaw_mode == "counter_yaw"}},
    }
    if seed is not None:
        overrides["seed"] = int(seed)
    return overrides


def run_cell(cell: Cell, *, scenario: str = SCENARIO, periods: int = 2,
             seed: int | None = None) -> dict:
    """One cell's row (see the module docstring)."""
    from diablo_drake.config import load_config
    from diablo_drake.scenarios.claims import SPEED_TOLERANCE_MPS
    from diablo_drake.scenarios.config import to_diagram_config
    from diablo_drake.simulation import DiabloSimulation

    config = to_diagram_config(load_config(
        scenario, cell_overrides(cell, scenario=scenario, periods=periods, seed=seed),
        warn=False))
    # run_scenario's steps, keeping the simulation for its plant (the wheels' joints).
    sim = DiabloSimulation(config)
    result = sim.run(config.duration_s)
    m = result.metrics
    cols = result.columns()
    t = cols["t"]
    start = config.split_wave.start_s
    end = m["fell_time_s"] if m["fell"] and m["fell_time_s"] is not None else math.inf
    wave = (t >= start) & (t < end)
    peaks = _wheel_speeds(sim, result.logs["state"].data[:, wave], t[wave])
    split = float(np.max(np.abs(cols["split_rad"][wave]))) if wave.any() else 0.0
    speed_err = float(np.max(np.abs(cols["speed_mps"][wave] - cols["speed_cmd_mps"][wave]))) \
        if wave.any() else math.inf
    yaw = np.unwrap(cols["yaw_rad"])
    yaw_swing = float(np.max(np.abs(yaw[wave] - yaw[wave][0]))) if wave.any() else 0.0
    amplitude = config.split_wave.amplitude_rad
    fell = bool(m["fell"])
    passed = (not fell and split >= SPLIT_FRACTION * amplitude
              and speed_err <= SPEED_TOLERANCE_MPS)
    return {
        "frequency_hz": float(cell.frequency_hz), "speed_mps": float(cell.speed_mps),
        "yaw_mode": cell.yaw_mode, "seed": int(config.seed),
        "duration_s": float(config.duration_s),
        "outcome": "fell" if fell else ("pass" if passed else "short"),
        "fell": fell, "fell_time_s": m["fell_time_s"],
        "max_abs_split_rad": split, "max_speed_error_mps": speed_err,
        **peaks,
        "max_head_yaw_swing_rad": yaw_swing,
        "max_abs_wheel_torque_nm": m["max_abs_wheel_torque_nm"],
    }


def _wheel_speeds(sim, states: np.ndarray, times: np.ndarray) -> dict:
    """Over the plant states ``states`` ([q; v] per column) at ``times``: the peak |wheel
    joint speed| over the no-load speed and when, the first time a wheel motor reached the
    no-load speed (None: never), and the peak wheel-centre ground speed along the heading
    over the no-load ground speed (no-load speed x R)."""
    from pydrake.math import RollPitchYaw

    out = {"peak_wheel_motor_speed_ratio": 0.0, "peak_wheel_motor_time_s": None,
           "first_no_load_time_s": None, "peak_wheel_ground_speed_ratio": 0.0}
    if states.shape[1] == 0:
        return out
    plant, handles = sim.plant, sim.built.robot
    no_load = sim.config.robot.motor.no_load_speed_radps
    radius = handles.geometry.wheel_radius_m
    nq = plant.num_positions()
    joint = np.max(np.abs([states[nq + handles.leg(side).wheel.velocity_start()]
                           for side in ("left", "right")]), axis=0) / no_load
    k = int(np.argmax(joint))
    out["peak_wheel_motor_speed_ratio"] = float(joint[k])
    out["peak_wheel_motor_time_s"] = float(times[k])
    if np.any(joint >= 1.0):
        out["first_no_load_time_s"] = float(times[int(np.argmax(joint >= 1.0))])
    ctx = plant.CreateDefaultContext()
    ground_peak = 0.0
    wheels = [handles.leg(s).wheel_link for s in ("left", "right")]
    for j in range(states.shape[1]):
        plant.SetPositionsAndVelocities(ctx, states[:, j])
        yaw = RollPitchYaw(plant.EvalBodyPoseInWorld(ctx, handles.head).rotation()).yaw_angle()
        heading = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        for body in wheels:
            v = plant.EvalBodySpatialVelocityInWorld(ctx, body).translational()
            ground_peak = max(ground_peak, abs(float(v @ heading)))
    out["peak_wheel_ground_speed_ratio"] = ground_peak / (no_load * radius)
    return out


def _run(args) -> dict:
    cell, kwargs = args
    return run_cell(cell, **kwargs)


def spacewalk_map(frequencies_hz=FREQUENCIES_HZ, speeds_mps=SPEEDS_MPS, yaw_modes=YAW_MODES,
                  *, workers: int = 2, scenario: str = SCENARIO, periods: int = 2,
                  seed: int | None = None, progress=None) -> list[dict]:
    """The rows of every (yaw mode, speed, frequency) cell, in that order; ``workers`` > 1
    runs them in a process pool; ``progress(row)`` is called as each row comes in."""
    cells = [Cell(float(f), float(v), mode) for mode in yaw_modes for v in speeds_mps
             for f in frequencies_hz]
    kwargs = {"scenario": scenario, "periods": periods, "seed": seed}
    rows = []
    if workers <= 1:
        for cell in cells:
            rows.append(run_cell(cell, **kwargs))
            if progress:
                progress(rows[-1])
        return rows
    from diablo_drake.scenarios.reproduce import _terminate, _worker_init

    pool = ProcessPoolExecutor(max_workers=workers, initializer=_worker_init)
    try:
        futures = [pool.submit(_run, (cell, kwargs)) for cell in cells]
        for future in futures:  # in the cells' order
            rows.append(future.result())
            if progress:
                progress(rows[-1])
    except BaseException:
        _terminate(pool)
        raise
    pool.shutdown()
    return rows


def highest_passing_frequency(rows, speed_mps: float, yaw_mode: str = "held", *,
                              speed_error_fraction: float = 1.0,
                              motor_speed_ratio: float = math.inf) -> float | None:
    """The highest frequency whose cell at ``speed_mps`` passes, and every lower frequency
    too (None if none): no fall, the split reached, the speed error within
    ``speed_error_fraction`` of the rows' 0.1 m/s bound and the wheel motors' peak under
    ``motor_speed_ratio`` of their no-load speed (the defaults: the reproduction's bounds
    alone; :data:`MARGIN` asks for margin)."""
    from diablo_drake.scenarios.claims import SPEED_TOLERANCE_MPS

    best = None
    for row in sorted((r for r in rows if r["speed_mps"] == speed_mps
                       and r["yaw_mode"] == yaw_mode), key=lambda r: r["frequency_hz"]):
        ok = (row["outcome"] == "pass"
              and row["max_speed_error_mps"] <= speed_error_fraction * SPEED_TOLERANCE_MPS
              and row["peak_wheel_motor_speed_ratio"] <= motor_speed_ratio)
        if not ok:
            break
        best = row["frequency_hz"]
    return best


#: "With margin", fixed before the sweep was run: half the speed bound, and the wheel motors
#: under 95 % of their no-load speed (where Table II's envelope still leaves 1 N m).
MARGIN = {"speed_error_fraction": 0.5, "motor_speed_ratio": 0.95}


_COLORS = {"pass": "#9fd89f", "short": "#f3d37a", "fell": "#ef8f8f"}
_LABELS = {"pass": "pass: split >= 0.475 rad, |dv| <= 0.1 m/s, no fall",
           "short": "short: no fall, a bound missed", "fell": "fell"}
_TITLES = {"held": "heading held (default)", "counter_yaw": "head counter-yaw"}


def plot_spacewalk_map(rows, path: str | Path) -> Path:
    """Two panels (heading held, head counter-yaw) of speed x frequency cells, colored by
    outcome (pass, short of a bound, fell), annotated with the fall time, the max |split|,
    the max speed error, the peak wheel motor speed over the no-load speed and when a wheel
    motor first reached the no-load speed (all during the wave, up to a fall)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    path = Path(path)
    freqs = sorted({r["frequency_hz"] for r in rows})
    speeds = sorted({r["speed_mps"] for r in rows})
    modes = [m for m in YAW_MODES if any(r["yaw_mode"] == m for r in rows)]
    fig, axes = plt.subplots(1, len(modes), figsize=(6.2 * len(modes), 1.2 + 1.25 * len(speeds)),
                             squeeze=False)
    for ax, mode in zip(axes[0], modes, strict=True):
        for r in rows:
            if r["yaw_mode"] != mode:
                continue
            i, j = freqs.index(r["frequency_hz"]), speeds.index(r["speed_mps"])
            ax.add_patch(plt.Rectangle((i - 0.5, j - 0.5), 1, 1, color=_COLORS[r["outcome"]],
                                       ec="white", lw=2))
            fell = f"FELL at {r['fell_time_s']:.1f} s\n" if r["fell"] else ""
            limit = r.get("first_no_load_time_s")
            limit = f"\nno-load at {limit:.1f} s" if limit is not None else ""
            ax.text(i, j, f"{fell}split {r['max_abs_split_rad']:.2f}\n"
                          f"|dv| {r['max_speed_error_mps']:.2f}\n"
                          f"wheel {100 * r['peak_wheel_motor_speed_ratio']:.0f} %{limit}",
                    ha="center", va="center", fontsize=7)
        ax.set_xlim(-0.5, len(freqs) - 0.5)
        ax.set_ylim(-0.5, len(speeds) - 0.5)
        ax.set_xticks(range(len(freqs)), [f"{f:g}" for f in freqs])
        ax.set_yticks(range(len(speeds)), [f"{v:g}" for v in speeds])
        ax.set_xlabel("split wave frequency (Hz), 0.5 rad amplitude")
        ax.set_ylabel("speed (m/s)")
        ax.set_title(_TITLES[mode])
        ax.set_aspect("auto")
    fig.legend(handles=[Patch(color=c, label=_LABELS[k]) for k, c in _COLORS.items()],
               loc="lower center", ncol=3, fontsize=8, frameon=False)
    fig.suptitle("spacewalk, 0.5 rad split wave from 4.5 s (grow-in period + 2 periods): max "
                 "|split| (rad), max |speed - command| |dv| (m/s), peak wheel motor speed / "
                 "no-load, during the wave", fontsize=9)
    fig.tight_layout(rect=(0, 0.06, 1, 0.95))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
