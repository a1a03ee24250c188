"""Monte Carlo campaigns of a scenario on ``dask.distributed``: ``diablo-drake montecarlo``.

Each run is one seed. The seed alone decides the run: :func:`draw` maps it (through
``numpy.random.SeedSequence``) to the robot's and sensors' variations below, and the same
seed seeds the sensor noise; so ``--n 1 --first-seed S`` reproduces run S of any campaign.
Each worker builds its own diagram from the picklable :class:`Draw` and scenario
(``MonteCarloSimulation``'s own parallelism is off for Python systems).

Drawn, uniformly (the project's ranges):

* head mass x0.8..1.2 (its inertia about its CoM scaled with it), head CoM offset
  +-2 cm in x and y (head frame);
* tyre-ground friction 0.3..1.2 (dynamic; static keeps the nominal 9/8 ratio);
* IMU white noise x0.5..3 and the IMU biases drawn at the nominal sigmas times that factor;
* sensor delay 0..10 ms on the IMU and encoders;
* each motor's torque x0.9..1.1;
* one push on the head: at a time in the middle half of the run, 0.1 s, 0..60 N
  horizontal in a random direction [est: 60 N x 0.1 s = 6 N s, about what the robot
  takes standing in the push scenarios];
* on rough ground (``terrain.kind: rough``), the tiling: the run's seed is the terrain's
  seed (``terrain.rough.seed``), so each run drives over ground of its own.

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
import functools
import math
from pathlib import Path

import numpy as np

from diablo_drake.analysis import campaign_cluster
from diablo_drake.analysis.campaign_cluster import CampaignLostError
from diablo_drake.analysis.campaign_files import (  # noqa: F401 (names of this module)
    MAX_MESSAGE_CHARS,
    MAX_RUNS,
    RowStream,
    read_rows,
    replace_atomically,
)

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
    terrain = ({"terrain": {"rough": {"seed": d.seed}}}
               if scenario.terrain.kind == "rough" else {})
    return {
        **terrain,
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


#: The engines a campaign runs on: Drake's diagram (``run_scenario``) or the MuJoCo loop
#: (:class:`diablo_drake.mujoco.MujocoLoop`: the same laws, the same drawn config).
ENGINES = ("drake", "mujoco")


def run_config(scenario, d: Draw, duration_s: float):
    """The :class:`~diablo_drake.config.DiabloConfig` of the run of draw ``d``: what
    ``run_scenario`` builds from the scenario and the draw's overrides, on either engine."""
    from diablo_drake.scenarios.config import to_diagram_config

    scenario = dc.replace(scenario, seed=d.seed)
    return to_diagram_config(scenario, duration_s).replace(config_overrides(d, scenario))


def simulate_result(scenario, d: Draw, duration_s: float, engine: str = "drake"):
    """The result of the run of draw ``d`` on ``engine`` (a ``SimulationResult`` or a
    ``MujocoResult``, each with its ``config`` and ``metrics``); raises on a software
    error (not a fall)."""
    import warnings

    if engine not in ENGINES:
        raise ValueError(f"engine={engine!r}: one of {', '.join(ENGINES)}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if engine == "mujoco":
            from diablo_drake.mujoco.loop import MujocoLoop

            return MujocoLoop(run_config(scenario, d, duration_s)).run(duration_s)
        from diablo_drake.scenarios.run import run_scenario

        scenario = dc.replace(scenario, seed=d.seed)
        return run_scenario(scenario, duration=duration_s,
                            config_overrides=config_overrides(d, scenario))


def simulate_run(scenario, d: Draw, duration_s: float, engine: str = "drake") -> dict:
    """The metrics of the run of draw ``d`` on ``engine``; raises on a software error (not
    a fall)."""
    return simulate_result(scenario, d, duration_s, engine).metrics


def error_line(err: BaseException) -> str:
    """``Type: first line of the message``, for the table's ``error`` column (at most
    :data:`~diablo_drake.analysis.campaign_files.MAX_MESSAGE_CHARS` characters)."""
    lines = str(err).strip().splitlines()
    line = f"{type(err).__name__}: {lines[0]}" if lines else type(err).__name__
    return line if len(line) <= MAX_MESSAGE_CHARS else line[:MAX_MESSAGE_CHARS - 3] + "..."


def run_one(scenario, seed: int, duration_s: float, engine: str = "drake") -> dict:
    """One run on ``engine`` (:data:`ENGINES`): the table's row. Runs in a worker process.

    A software error (any exception of the simulation: a genuine fall is a result, not an
    exception) is not a fall: its row has the message in ``error``, no metrics (``fell``
    empty) and ``success`` false. Rows without error have ``error`` empty."""
    d = draw(seed, duration_s)
    row = d.columns()
    try:
        # (Drake's: the three-argument call a replaced simulate_run takes)
        m = (simulate_run(scenario, d, duration_s) if engine == "drake"
             else simulate_run(scenario, d, duration_s, engine))
    except Exception as err:  # the campaign goes on; the summary counts it
        return error_row(seed, duration_s, error_line(err))
    row.update({k: m.get(k) for k in METRICS})
    row["success"] = bool(not m["fell"] and not m["safe_mode_entered"]
                          and m["simulator_error"] is None)
    row["error"] = None
    return row


def error_row(seed: int, duration_s: float, message: str) -> dict:
    """The row of a run that ended in a software error ``message``: the draw's columns (empty
    if the draw itself failed), no metrics, ``success`` false."""
    try:
        row = draw(seed, duration_s).columns()
    except Exception:
        row = dict.fromkeys(draw(0, 1.0).columns())
        row["seed"] = int(seed)
    row.update(dict.fromkeys(METRICS))
    row["success"] = False
    row["error"] = message
    return row


def columns(duration_s: float = 1.0) -> list[str]:
    """The table's columns, in order."""
    return list(error_row(0, duration_s, ""))


# --------------------------------------------------------------------------------------------
# The campaign
# --------------------------------------------------------------------------------------------
def summarize(rows: list[dict], scenario_name: str, duration_s: float,
              engine: str = "drake") -> dict:
    """The campaign's summary on ``engine``. ``success_rate`` is over all runs (a run with a
    software error is not a success); the fall and safe-mode rates, and
    ``all_torques_finite``, are over the runs without error (``errors`` counts the
    others)."""
    n = len(rows)
    ran = [r for r in rows if r.get("error") is None]

    def rate(key, among=ran):
        return sum(bool(r[key]) for r in among) / len(among) if among else None

    pct = {}
    for key in PERCENTILE_METRICS:
        values = np.array([r[key] for r in rows if r[key] is not None], dtype=float)
        pct[key] = ({f"p{p}": float(np.percentile(values, p)) for p in PERCENTILES}
                    if len(values) else None)
    return {"scenario": scenario_name, "engine": engine, "duration_s": duration_s, "runs": n,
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
    lines = [f"montecarlo {s['scenario']} on {s.get('engine', 'drake')}: {s['runs']} runs "
             f"of {s['duration_s']:g} s; "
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


def write_table(rows: list[dict], path: Path, parquet: bool | None = None) -> None:
    """The table at ``path``: Parquet if ``parquet`` (default: if ``path`` ends in .parquet),
    else CSV."""
    if path.suffix == ".parquet" if parquet is None else parquet:
        import pyarrow as pa
        import pyarrow.parquet as pq

        pq.write_table(pa.Table.from_pylist(rows), path)
        return
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]) if rows else columns())
        writer.writeheader()
        writer.writerows(rows)


def row_problem(row: dict) -> str | None:
    """What in a row :func:`run_one` cannot have written (a hand-edited cell), or None: an
    error row has no metrics and is not a success; any other has its flags, and ``success``
    is what they say."""
    if row.get("error") is not None:
        filled = [k for k in METRICS if row.get(k) is not None]
        if filled or row.get("success") is not False:
            return (f"has error={row['error']!r} and also "
                    + (f"{filled[0]}={row[filled[0]]!r}" if filled else
                       f"success={row.get('success')!r}"))
        return None
    for key in ("fell", "torques_finite", "success"):
        if row.get(key) is None:
            return f"has no {key} and no error"
    success = bool(not row["fell"] and not row["safe_mode_entered"]
                   and row["simulator_error"] is None)
    if row["success"] != success:
        return (f"has success={row['success']}, but fell={row['fell']}, safe_mode_entered="
                f"{row['safe_mode_entered']} and simulator_error={row['simulator_error']!r}")
    return None


def run_campaign(scenario, n: int, *, first_seed: int = 0, duration_s: float | None = None,
                 workers: int | None = None, scheduler: str | None = None,
                 progress=None, done_rows=(), on_row=None, connect_timeout_s: float = 30.0,
                 run=None, engine: str = "drake") -> tuple[list[dict], dict]:
    """Rows (sorted by seed) and the summary of ``n`` runs, seeds first_seed.., on
    ``engine`` (:data:`ENGINES`; every run's draw is the same on both).
    ``progress`` (a :class:`diablo_drake.progress.Progress`, None: silent) advances per run.

    ``done_rows``: rows already done (``--resume``); their seeds are not run again.
    ``on_row(row)`` is called with each new row as it arrives. Each run's result is fetched
    and released as soon as the run ends (a worker that dies later costs only the runs it was
    running). A run that raises out of ``run`` (default :func:`run_one`) or whose worker dies
    is tried once more, then becomes a row with ``error`` set. Raises :class:`CampaignLostError`
    if the cluster goes away or has no worker for ``connect_timeout_s``;
    :class:`ConfigError` if ``scheduler`` does not answer as a Dask scheduler, or has no
    worker, within ``connect_timeout_s``."""
    from dask.distributed import as_completed

    from diablo_drake.analysis import recycled
    from diablo_drake.progress import silent_if_none

    p = silent_if_none(progress)
    duration = float(scenario.duration_s if duration_s is None else duration_s)
    seeds = range(first_seed, first_seed + n)
    rows = {r["seed"]: r for r in done_rows if r["seed"] in seeds}
    todo = [s for s in seeds if s not in rows]
    if todo:
        client, cluster = campaign_cluster.connect(workers, scheduler, connect_timeout_s)
        try:
            p.expect(len(todo))  # the runs' clock starts once the cluster is up
            # run_one in a child process replaced every 50 runs: pydrake's leak (recycled.py)
            futures = client.map(run or functools.partial(recycled.call, run_one,
                                                          calls_per_child=50),
                                 [scenario] * len(todo), todo, [duration] * len(todo),
                                 # a caller's ``run`` takes (scenario, seed, duration)
                                 *(() if run is not None else ([engine] * len(todo),)),
                                 pure=False, retries=1)
            seed_of = {f.key: s for f, s in zip(futures, todo, strict=True)}
            completed = as_completed(futures, with_results=True, raise_errors=False)
            del futures  # only `completed` holds them, until each is done
            failed = 0
            for future, result in campaign_cluster.results(completed, client,
                                                           connect_timeout_s,
                                                           scheduler or "local"):
                seed, status = seed_of.pop(future.key), future.status
                future.release()  # its result is here: nothing to keep on the worker
                if status == "cancelled":
                    raise CampaignLostError(f"lost the cluster ({scheduler or 'local'}) with "
                                       f"{len(seed_of) + 1} runs to go: {result}")
                row = (error_row(seed, duration, error_line(result[1]))
                       if status == "error" else result)
                rows[seed] = row
                failed += not row["success"]
                if on_row is not None:
                    on_row(row)
                p.advance(status=f"{failed} not successful")
        finally:
            campaign_cluster.close(client, cluster)
    out = [rows[s] for s in seeds]
    return out, summarize(out, scenario.name, duration, engine)
