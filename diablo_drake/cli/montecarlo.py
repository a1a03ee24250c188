"""``diablo-drake montecarlo SCENARIO --n N``: a campaign of randomised runs on
``dask.distributed`` (:mod:`diablo_drake.analysis.montecarlo`), needing the optional extra
``montecarlo``.

The rows go to ``FILE.partial`` as they come; ``FILE`` and ``FILE.summary.json`` are written
once all are in. An interrupted or lost campaign leaves ``FILE.partial`` and a summary with
``complete: false``; ``--resume`` keeps those rows and runs the missing seeds. No output is
an input (the scenario, ``--params``), and one campaign at a time owns FILE (``FILE.lock``).
"""

from __future__ import annotations

import json
import math
import os
import sys
from pathlib import Path

from diablo_drake.cli.options import (
    UsageError,
    add_subcommand,
    config_flags,
    config_from_args,
    duration_flag,
    input_files,
    quiet_flag,
    scenario_arg,
)
from diablo_drake.interrupts import Interrupted, interrupts_raise
from diablo_drake.progress import progress_for
from diablo_drake.yaml_io import ConfigError, check_output_file


def add_parser(sub) -> None:
    mc = add_subcommand(sub, "montecarlo", "randomised runs of a scenario on dask.distributed")
    scenario_arg(mc)
    mc.add_argument("--n", type=int, required=True, metavar="N", help="number of runs")
    mc.add_argument("--workers", type=int, default=None, metavar="W",
                    help="local worker processes (default: one per core)")
    mc.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="an existing Dask scheduler, e.g. tcp://host:8786")
    mc.add_argument("--out", default="montecarlo.csv", metavar="FILE",
                    help="the table, .csv or .parquet (default montecarlo.csv); the summary "
                         "goes to FILE.summary.json")
    duration_flag(mc)
    mc.add_argument("--first-seed", type=int, default=0, metavar="S",
                    help="seeds S .. S+N-1 (default 0); --n 1 --first-seed S reruns one")
    mc.add_argument("--resume", action="store_true",
                    help="keep the rows of FILE.partial (or FILE) and run only the missing "
                         "seeds")
    mc.add_argument("--retry-errors", action="store_true",
                    help="with --resume: run the seeds of the rows with an error again too")
    mc.add_argument("--engine", choices=("drake", "mujoco"), default="drake",
                    help="the engine every run is on (default drake; mujoco: the MuJoCo "
                         "loop, the same laws and the same draws, needs the extra mujoco)")
    mc.add_argument("--connect-timeout", type=float, default=30.0, metavar="S",
                    help="wait at most S seconds for --scheduler's handshake and first "
                         "worker, and for a worker whenever none is left (default 30)")
    quiet_flag(mc)
    config_flags(mc)
    mc.set_defaults(func=run)


def run(args) -> int:
    try:  # an optional dependency: the extra ``montecarlo``
        import dask.distributed  # noqa: F401
    except ImportError as err:
        raise UsageError(f"needs dask.distributed ({err}): "
                         "pip install 'diablo-drake[montecarlo]'") from None
    from diablo_drake.analysis.campaign_files import CampaignLock
    from diablo_drake.analysis.montecarlo import MAX_RUNS

    if not 1 <= args.n <= MAX_RUNS:
        raise ConfigError(f"--n={args.n}: allowed range [1, {MAX_RUNS}] (a campaign holds its "
                          "rows in memory; split a larger one with --first-seed)")
    if args.retry_errors and not args.resume:
        raise ConfigError("--retry-errors: only with --resume (it runs the error rows of "
                          "FILE.partial again)")
    # Each worker is a process holding a whole diagram (~150 MB): more than a few per core
    # only queues them and, past memory, kills them.
    max_workers = 4 * (os.cpu_count() or 1)
    if args.workers is not None and not 1 <= args.workers <= max_workers:
        raise ConfigError(f"--workers={args.workers}: allowed range [1, {max_workers}] "
                          f"(4 per core)")
    if args.first_seed < 0 or args.first_seed + args.n > 2**32:
        raise ConfigError(f"--first-seed={args.first_seed}: seeds must lie in [0, 2**32)")
    out = Path(args.out)
    inputs = input_files(args)
    for written in (out, *(out.with_name(out.name + end)
                           for end in (".partial", ".summary.json", ".lock"))):
        # a folder or a read-only place, or one of the inputs: before the runs
        check_output_file("--out", written, inputs)
    if out.suffix == ".parquet":
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise ConfigError(f"--out={out}: Parquet needs pyarrow (pip install pyarrow); "
                              "or write .csv") from None
    connect_timeout = args.connect_timeout
    if not (math.isfinite(connect_timeout) and connect_timeout > 0):
        raise ConfigError(f"--connect-timeout={connect_timeout}: must be a positive number "
                          "of seconds")
    if args.engine == "mujoco":
        try:  # an optional dependency: the extra ``mujoco``
            import mujoco  # noqa: F401
        except ImportError as err:
            raise UsageError(f"--engine mujoco needs the mujoco package ({err}): "
                             "pip install 'diablo-drake[mujoco]'") from None
    scenario = config_from_args(args, "montecarlo")
    if args.engine == "mujoco":  # a config the MuJoCo loop cannot run: before any run
        from diablo_drake.mujoco.loop import UnsupportedConfigError, check_supported
        from diablo_drake.scenarios.config import to_diagram_config

        try:
            check_supported(to_diagram_config(scenario, scenario.duration_s))
        except UnsupportedConfigError as err:
            raise ConfigError(f"--engine mujoco: {err}") from None
    with CampaignLock(out):  # FILE, its partial and its summary are this campaign's
        return _campaign(args, scenario, out, connect_timeout)


def _campaign(args, scenario, out: Path, connect_timeout: float) -> int:
    from diablo_drake.analysis.montecarlo import (
        CampaignLostError,
        RowStream,
        columns,
        format_summary,
        replace_atomically,
        run_campaign,
        summarize,
        write_table,
    )
    from diablo_drake.scenarios.config import check_duration

    duration = float(scenario.duration_s if args.duration is None
                     else check_duration(args.duration))
    seeds = range(args.first_seed, args.first_seed + args.n)
    # The rows go to FILE.partial as they come; FILE (and its summary) only when all are in.
    partial = out.with_name(out.name + ".partial")
    summary_path = out.with_name(out.name + ".summary.json")
    fieldnames = columns(duration)
    if args.resume:
        check_resumed_engine(summary_path, args.engine)
    done = (resumed_rows(out, partial, fieldnames, duration, seeds,
                         retry_errors=args.retry_errors) if args.resume else [])
    stream = RowStream(partial, fieldnames, done)

    def incomplete(why: str) -> None:
        so_far = sorted(stream.rows, key=lambda r: r["seed"])
        write_summary(summary_path, summarize(so_far, scenario.name, duration, args.engine),
                      partial, complete=False)
        print(f"diablo-drake montecarlo: {why}: {len(so_far)} of {args.n} runs kept in "
              f"{partial} (summary: {summary_path}, complete: false); --resume runs the "
              "others", file=sys.stderr)

    try:
        with interrupts_raise(), progress_for("montecarlo", total=args.n - len(done),
                                              unit="runs", quiet=args.quiet) as p:
            rows, summary = run_campaign(scenario, args.n, first_seed=args.first_seed,
                                         duration_s=duration, workers=args.workers,
                                         scheduler=args.scheduler, progress=p,
                                         done_rows=done, on_row=stream.write,
                                         connect_timeout_s=connect_timeout,
                                         engine=args.engine)
    except Interrupted as err:
        stream.close()
        incomplete(f"interrupted ({err})")
        return err.code
    except CampaignLostError as err:
        stream.close()
        incomplete(str(err))
        return 1
    except BaseException:
        stream.close()
        if not stream.rows:
            partial.unlink(missing_ok=True)  # e.g. no worker at --scheduler: nothing ran
        else:
            incomplete("stopped by an error")
        raise
    stream.close()
    replace_atomically(out, lambda tmp: write_table(rows, tmp, parquet=out.suffix == ".parquet"))
    write_summary(summary_path, summary, out, complete=True)
    partial.unlink(missing_ok=True)
    print(format_summary(summary, rows))
    print(f"wrote table: {out}\nwrote summary: {summary_path}", file=sys.stderr)
    # A software error in any run is a bug to look at, not a campaign result: exit 1 (the
    # table and the summary are written all the same, with the errors in their column).
    return 1 if summary["errors"] else 0


def resumed_rows(out: Path, partial: Path, expected: list[str], duration: float,
                 seeds: range, *, retry_errors: bool = False) -> list[dict]:
    """The rows of ``partial`` (or, without it, ``out``) whose seeds are in ``seeds``, checked
    to be this campaign's: its columns, each cell one the campaign can have written (else
    ConfigError naming the line), each row consistent (``success`` what its flags say, an
    error row without metrics), one row per seed, each row's draw for this ``--duration``.
    ``retry_errors``: the rows with an error are left out (their seeds run again)."""
    from diablo_drake.analysis.montecarlo import draw, read_rows, row_problem

    source = partial if partial.exists() else out
    if not source.exists():
        return []
    fieldnames, rows = read_rows(source, runs=len(seeds))
    if fieldnames != expected:
        raise ConfigError(f"--resume: {source} is not a table of this campaign (its columns "
                          "differ)")
    kept = {}
    for r in rows:
        problem = row_problem(r)
        if problem:
            raise ConfigError(f"--resume: {source} row of seed {r['seed']} {problem}: not a "
                              "row a campaign writes (edited?); delete the row to run its "
                              "seed again")
        if r["seed"] not in seeds or r["head_mass_scale"] is None:
            continue  # another range; a run whose draw failed is run again
        if r["seed"] in kept:
            raise ConfigError(f"--resume: {source} has two rows of seed {r['seed']}; a "
                              "campaign writes one")
        for key, value in draw(r["seed"], duration).columns().items():
            if not math.isclose(r[key], value, rel_tol=1e-12, abs_tol=1e-15):
                raise ConfigError(f"--resume: {source} row of seed {r['seed']} has {key}="
                                  f"{r[key]!r}, not this campaign's {value!r} (another "
                                  "--duration?)")
        kept[r["seed"]] = r
    return [r for r in kept.values() if not (retry_errors and r["error"] is not None)]


def check_resumed_engine(summary_path: Path, engine: str) -> None:
    """ConfigError if the summary of the campaign being resumed names another engine (its
    rows are that engine's: a table holds one engine's runs)."""
    if not summary_path.exists():
        return
    try:
        before = json.loads(summary_path.read_text()).get("engine", "drake")
    except (OSError, ValueError, AttributeError):
        return  # not a summary this campaign can read: resumed_rows checks the rows
    if before != engine:
        raise ConfigError(f"--resume: {summary_path} is a campaign on {before}, not "
                          f"--engine {engine}; resume it with --engine {before}")


def write_summary(path: Path, summary: dict, table: Path, complete: bool) -> None:
    """The summary, with the table it describes and whether that table is complete, written
    atomically to ``path``."""
    from diablo_drake.analysis.montecarlo import replace_atomically

    summary["table"] = str(table)
    summary["complete"] = complete
    replace_atomically(path, lambda tmp: tmp.write_text(json.dumps(summary, indent=2) + "\n"))
