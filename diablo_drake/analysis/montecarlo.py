"""Monte Carlo campaigns of a scenario on ``dask.distributed``: ``diablo-drake montecarlo``.

Each run is one seed. The seed alone decides the run: :func:`draw` maps it (through
``numpy.random.SeedSequence``) to the robot's and sensors' variations below, and the same
seed seeds the sensor noise; so ``--n 1 --first-seed S`` reproduces run S of any campaign.
Each worker builds its own diagram from the picklable :class:`Draw` and scenario
(``MonteCarloSimulation``'s own parallelism is off for Python systems).

Drawn, uniformly (the issue's ranges):

* head mass x0.8..1.2 (its inertia about its CoM scaled with it), head CoM offset
  +-2 cm in x and y (head frame);
* tyre-ground friction 0.3..1.2 (dynamic; static keeps the nominal 9/8 ratio);
* IMU white noise x0.5..3 and the IMU biases drawn at the nominal sigmas times that factor;
* sensor delay 0..10 ms on the IMU and encoders;
* each motor's torque x0.9..1.1;
* one push on the head: at a time in the middle half of the run, 0.1 s, 0..60 N
  horizontal in a random direction [est: 60 N x 0.1 s = 6 N s, about what the robot
  takes standing in the push scenarios].

The table has one row per run: ``seed``, the drawn parameters, and the metrics of
:data:`METRICS`; ``success`` is neither fallen nor in safe mode (nor a simulator failure);
``error`` is empty, or the message of a software error (an exception of the simulation, which
is not a fall: that row's metrics, ``fell`` too, are empty).
The summary: success, fall and safe-mode rates, the count of software errors (``errors``; the
fall and safe-mode rates are over the other runs), and p5 / p50 / p95 of
:data:`PERCENTILE_METRICS`.
"""

from __future__ import annotations

import csv
import dataclasses as dc
import json
import math
import os
import sys
from pathlib import Path

import numpy as np

RANGES = {
    "head_mass_scale": (0.8, 1.2),
    "head_com_offset_m": (-0.02, 0.02),
    "wheel_friction": (0.3, 1.2),
    "imu_noise_scale": (0.5, 3.0),
    "sensor_delay_s": (0.0, 0.010),
    "motor_torque_scale": (0.9, 1.1),
    "push_force_n": (0.0, 60.0),
}
PUSH_DURATION_S = 0.1
METRICS = ("fell", "fell_time_s", "safe_mode_entered", "safe_mode_time_s", "safe_mode_reason",
           "max_abs_pitch_rad", "max_abs_pendulum_rad", "max_abs_roll_rad", "speed_rmse_mps",
           "max_abs_wheel_torque_nm", "max_abs_joint_torque_nm",
           "max_estimation_error_pitch_rad", "settled_pendulum_deviation_rad",
           "torques_finite", "simulator_error", "simulated_s", "wall_time_s")
PERCENTILE_METRICS = ("max_abs_pitch_rad", "max_abs_pendulum_rad", "max_abs_roll_rad",
                      "speed_rmse_mps", "max_abs_wheel_torque_nm",
                      "max_estimation_error_pitch_rad", "wall_time_s")
PERCENTILES = (5, 50, 95)


@dc.dataclass(frozen=True)
class Draw:
    """One run's variations (picklable; see the module docstring)."""

    seed: int
    head_mass_scale: float
    head_com_offset_m: tuple[float, float, float]
    wheel_friction: float
    imu_noise_scale: float
    imu_bias: tuple[float, ...]
    sensor_delay_s: float
    motor_torque_scale: tuple[float, ...]
    push_t_s: float
    push_force_n: tuple[float, float, float]

    def columns(self) -> dict:
        """Flat, named columns for the table."""
        out = {"seed": self.seed, "head_mass_scale": self.head_mass_scale,
               "head_com_offset_x_m": self.head_com_offset_m[0],
               "head_com_offset_y_m": self.head_com_offset_m[1],
               "wheel_friction": self.wheel_friction, "imu_noise_scale": self.imu_noise_scale}
        from diablo_drake.signals import ACTUATORS, IMU

        for name, b in zip(IMU.names, self.imu_bias, strict=True):
            out[f"imu_bias_{name}"] = b
        out["sensor_delay_s"] = self.sensor_delay_s
        for name, s in zip(ACTUATORS.names, self.motor_torque_scale, strict=True):
            out[f"torque_scale_{name}"] = s
        out["push_t_s"] = self.push_t_s
        out["push_fx_n"], out["push_fy_n"] = self.push_force_n[:2]
        return out


def draw(seed: int, duration_s: float) -> Draw:
    """The variations of run ``seed`` (deterministic in the seed and the run's length)."""
    from diablo_drake.hardware.sensors import SensorNoise

    rng = np.random.default_rng(np.random.SeedSequence(int(seed)))

    def u(name, size=None):
        lo, hi = RANGES[name]
        return rng.uniform(lo, hi, size)

    nominal = SensorNoise()
    noise_scale = float(u("imu_noise_scale"))
    bias = np.concatenate([rng.normal(0.0, nominal.gyro_bias_sigma_radps, 3),
                           rng.normal(0.0, nominal.accel_bias_sigma_mps2, 3)]) * noise_scale
    com = u("head_com_offset_m", 2)
    force = float(u("push_force_n"))
    heading = rng.uniform(-math.pi, math.pi)
    return Draw(
        seed=int(seed),
        head_mass_scale=float(u("head_mass_scale")),
        head_com_offset_m=(float(com[0]), float(com[1]), 0.0),
        wheel_friction=float(u("wheel_friction")),
        imu_noise_scale=noise_scale,
        imu_bias=tuple(float(b) for b in bias),
        sensor_delay_s=float(u("sensor_delay_s")),
        motor_torque_scale=tuple(float(s) for s in u("motor_torque_scale", 6)),
        push_t_s=float(rng.uniform(0.25, 0.75) * duration_s),
        push_force_n=(force * math.cos(heading), force * math.sin(heading), 0.0),
    )


def config_overrides(d: Draw, scenario) -> dict:
    """The :class:`~diablo_drake.config.DiabloConfig` fields a draw sets (a nested dict for
    ``load_config``'s ``overrides``)."""
    pushes = [*_scenario_pushes(scenario),
              {"t": d.push_t_s, "duration_s": PUSH_DURATION_S, "force_n": list(d.push_force_n)}]
    return {
        "seed": d.seed,
        "robot": {"head_mass_scale": d.head_mass_scale,
                  "head_com_offset_m": list(d.head_com_offset_m),
                  "wheel_friction": d.wheel_friction,
                  "motor_torque_scale": list(d.motor_torque_scale)},
        "sensors": {"noise_model": {"scale": d.imu_noise_scale}, "imu_bias": list(d.imu_bias),
                    "delay_s": d.sensor_delay_s},
        "pushes": pushes,
    }


def _scenario_pushes(scenario):
    return [{"t": float(p.t), "duration_s": float(p.duration_s),
             "force_n": [float(f) for f in p.force_n]} for p in scenario.pushes]


def simulate_run(scenario, d: Draw, duration_s: float) -> dict:
    """The metrics of the run of draw ``d``; raises on a software error (not a fall)."""
    import warnings

    from diablo_drake.scenarios.run import run_scenario

    scenario = dc.replace(scenario, seed=d.seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = run_scenario(scenario, duration=duration_s,
                              config_overrides=config_overrides(d, scenario))
    return result.metrics


def error_line(err: BaseException) -> str:
    """``Type: first line of the message``, for the table's ``error`` column."""
    lines = str(err).strip().splitlines()
    return f"{type(err).__name__}: {lines[0]}" if lines else type(err).__name__


def run_one(scenario, seed: int, duration_s: float) -> dict:
    """One run: the table's row. Runs in a worker process.

    A software error (any exception of the simulation: a genuine fall is a result, not an
    exception) is not a fall: its row has the message in ``error``, no metrics (``fell``
    empty) and ``success`` false. Rows without error have ``error`` empty."""
    d = draw(seed, duration_s)
    row = d.columns()
    try:
        m = simulate_run(scenario, d, duration_s)
    except Exception as err:  # the campaign goes on; the summary counts it
        row.update(dict.fromkeys(METRICS))
        row["success"] = False
        row["error"] = error_line(err)
        return row
    row.update({k: m.get(k) for k in METRICS})
    row["success"] = bool(not m["fell"] and not m["safe_mode_entered"]
                          and m["simulator_error"] is None)
    row["error"] = None
    return row


# --------------------------------------------------------------------------------------------
# The campaign
# --------------------------------------------------------------------------------------------
def summarize(rows: list[dict], scenario_name: str, duration_s: float) -> dict:
    """The campaign's summary. ``success_rate`` is over all runs (a run with a software error
    is not a success); the fall and safe-mode rates, and ``all_torques_finite``, are over the
    runs without error (``errors`` counts the others)."""
    n = len(rows)
    ran = [r for r in rows if r.get("error") is None]

    def rate(key, among=ran):
        return sum(bool(r[key]) for r in among) / len(among) if among else None

    pct = {}
    for key in PERCENTILE_METRICS:
        values = np.array([r[key] for r in rows if r[key] is not None], dtype=float)
        pct[key] = ({f"p{p}": float(np.percentile(values, p)) for p in PERCENTILES}
                    if len(values) else None)
    return {"scenario": scenario_name, "duration_s": duration_s, "runs": n,
            "seeds": [r["seed"] for r in rows], "success_rate": rate("success", rows),
            "fell_rate": rate("fell"), "safe_mode_rate": rate("safe_mode_entered"),
            "all_torques_finite": (all(bool(r["torques_finite"]) for r in ran)
                                   if ran else None),
            "simulator_errors": sum(r["simulator_error"] is not None for r in ran),
            "errors": n - len(ran),
            "error_seeds": [r["seed"] for r in rows if r.get("error") is not None],
            "percentiles": pct, "ranges": {k: list(v) for k, v in RANGES.items()}}


def format_summary(s: dict, rows: list[dict] | None = None) -> str:
    """The summary as text; with the ``rows``, one line per distinct software error."""
    def pc(rate):
        return "n/a" if rate is None else f"{100 * rate:.1f} %"

    errors = s.get("errors", 0)
    lines = [f"montecarlo {s['scenario']}: {s['runs']} runs of {s['duration_s']:g} s; "
             f"success {pc(s['success_rate'])} (fell {pc(s['fell_rate'])}, "
             f"safe mode {pc(s['safe_mode_rate'])}"
             + (f" of the {s['runs'] - errors} runs without error" if errors else "")
             + f", simulator errors {s['simulator_errors']}, torques finite: "
             f"{s['all_torques_finite']}); software errors: {errors}"]
    by_message: dict[str, list] = {}
    for r in rows or ():
        if r.get("error") is not None:
            by_message.setdefault(r["error"], []).append(r["seed"])
    for message, seeds in by_message.items():
        lines.append(f"  error in {len(seeds)} run(s), seeds {_seed_list(seeds)}: {message}")
    for key, p in s["percentiles"].items():
        if p:
            lines.append(f"  {key:32s} " + "  ".join(f"{k} {v:.4g}" for k, v in p.items()))
    return "\n".join(lines)


def _seed_list(seeds: list, shown: int = 10) -> str:
    head = ", ".join(str(s) for s in seeds[:shown])
    return head + (f", ... ({len(seeds) - shown} more)" if len(seeds) > shown else "")


def write_table(rows: list[dict], path: Path) -> None:
    if path.suffix == ".parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq

        pq.write_table(pa.Table.from_pylist(rows), path)
        return
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def _client(workers: int | None, scheduler: str | None):
    from dask.distributed import Client, LocalCluster

    if scheduler:
        return Client(scheduler), None
    # One single-threaded process per core: the runs are Python- and plant-step bound.
    cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, processes=True,
                           threads_per_worker=1, dashboard_address=None)
    return Client(cluster), cluster


def run_campaign(scenario, n: int, *, first_seed: int = 0, duration_s: float | None = None,
                 workers: int | None = None, scheduler: str | None = None,
                 progress=None) -> tuple[list[dict], dict]:
    """Rows (sorted by seed) and the summary of ``n`` runs, seeds first_seed.. .
    ``progress`` (a :class:`diablo_drake.progress.Progress`, None: silent) advances per run."""
    from dask.distributed import as_completed

    from diablo_drake.progress import silent_if_none

    p = silent_if_none(progress)
    duration = float(scenario.duration_s if duration_s is None else duration_s)
    client, cluster = _client(workers, scheduler)
    p.expect(n)  # the runs' clock starts once the cluster is up
    try:
        seeds = list(range(first_seed, first_seed + n))
        futures = client.map(run_one, [scenario] * n, seeds, [duration] * n, pure=False)
        rows = []
        for future in as_completed(futures):
            rows.append(future.result())
            p.advance(status=f"{sum(not r['success'] for r in rows)} not successful")
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    rows.sort(key=lambda r: r["seed"])
    return rows, summarize(rows, scenario.name, duration)


def cli_montecarlo(args) -> int:
    from diablo_drake.scenarios.config import check_duration
    from diablo_drake.yaml_io import ConfigError

    if args.n < 1:
        raise ConfigError(f"--n={args.n}: must be >= 1")
    # Each worker is a process holding a whole diagram (~150 MB): more than a few per core
    # only queues them and, past memory, kills them.
    max_workers = 4 * (os.cpu_count() or 1)
    if args.workers is not None and not 1 <= args.workers <= max_workers:
        raise ConfigError(f"--workers={args.workers}: allowed range [1, {max_workers}] "
                          f"(4 per core)")
    if args.first_seed < 0 or args.first_seed + args.n > 2**32:
        raise ConfigError(f"--first-seed={args.first_seed}: seeds must lie in [0, 2**32)")
    out = Path(args.out)
    if not out.resolve().parent.is_dir():
        raise ConfigError(f"--out={out}: the directory {out.resolve().parent} does not exist")
    if out.suffix == ".parquet":
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise ConfigError(f"--out={out}: Parquet needs pyarrow (pip install pyarrow); "
                              "or write .csv") from None
    from diablo_drake.scenarios.run import config_from_args

    scenario = config_from_args(args, "montecarlo")
    duration = None if args.duration is None else check_duration(args.duration)
    from diablo_drake.progress import progress_for

    with progress_for("montecarlo", total=args.n, unit="runs",
                      quiet=getattr(args, "quiet", False)) as p:
        rows, summary = run_campaign(scenario, args.n, first_seed=args.first_seed,
                                     duration_s=duration, workers=args.workers,
                                     scheduler=args.scheduler, progress=p)
    write_table(rows, out)
    summary_path = out.with_name(out.name + ".summary.json")
    summary["table"] = str(out)
    summary_path.write_text(json.dumps(summary, indent=2) + "\n")
    print(format_summary(summary, rows))
    print(f"wrote table: {out}\nwrote summary: {summary_path}", file=sys.stderr)
    # A software error in any run is a bug to look at, not a campaign result: exit 1 (the
    # table and the summary are written all the same, with the errors in their column).
    return 1 if summary["errors"] else 0
