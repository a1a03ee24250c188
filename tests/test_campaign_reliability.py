"""Campaigns lose nothing (issue 13): the montecarlo rows stream to FILE.partial and FILE only
appears complete; SIGTERM / SIGINT keep the rows, say ``complete: false``, exit 143 / 130 and
leave no worker process; ``--resume`` finishes the same table an uninterrupted campaign
writes; a run that raises or kills its worker is a row, and costs no other run; a scheduler
with no worker, or one that dies, does not hang the campaign; ``reproduce``'s pool ends with
it on a signal, SIGKILL and an exception."""

import contextlib
import csv
import dataclasses as dc
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("dask.distributed")
psutil = pytest.importorskip("psutil")

from diablo_drake.analysis import montecarlo as mc  # noqa: E402

DURATION = "0.5"
N = 8


def _cli(*args):
    return [sys.executable, "-m", "diablo_drake", *args]


def _campaign(out, *extra):
    return _cli("montecarlo", "balance", "--n", str(N), "--workers", "2", "--duration",
                DURATION, "--out", str(out), "--quiet", *extra)


def _read(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _by_seed(rows):
    """The rows without their wall time (the only column not decided by the seed)."""
    return {r["seed"]: {k: v for k, v in r.items() if k != "wall_time_s"} for r in rows}


def _lines(path):
    return len(path.read_text().splitlines()) if path.exists() else 0


def _interrupt(cmd, partial, rows_before, sig):
    """Run ``cmd``; once ``partial`` holds ``rows_before`` rows, send ``sig``. The exit code,
    stderr, and the processes it had started that are still alive 10 s later."""
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while _lines(partial) < 1 + rows_before and time.monotonic() < deadline:
        assert proc.poll() is None, "finished before it could be interrupted"
        time.sleep(0.02)
    children = psutil.Process(proc.pid).children(recursive=True)
    assert children, "the campaign has no worker processes"
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    _, alive = psutil.wait_procs(children, timeout=10)
    return proc.returncode, err, alive


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = tmp_path_factory.mktemp("whole") / "runs.csv"
    run = subprocess.run(_campaign(out), capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    return out


def test_interrupted_then_resumed_equals_uninterrupted(uninterrupted, tmp_path):
    """SIGTERM after 2 rows, resume, SIGINT after 4, resume: the same rows as one campaign.
    An older FILE at --out is not touched until the new table is complete."""
    out = tmp_path / "runs.csv"
    partial = tmp_path / "runs.csv.partial"
    summary_path = tmp_path / "runs.csv.summary.json"
    out.write_text("an older campaign\n")

    code, err, alive = _interrupt(_campaign(out), partial, 2, signal.SIGTERM)
    assert code == 143, err[-2000:]
    assert not alive, f"orphaned processes: {alive}"
    assert out.read_text() == "an older campaign\n"
    kept = _read(partial)
    summary = json.loads(summary_path.read_text())
    assert summary["complete"] is False and summary["table"] == str(partial)
    assert summary["runs"] == len(kept) >= 2 and "--resume" in err

    code, err, alive = _interrupt(_campaign(out, "--resume"), partial, 4, signal.SIGINT)
    assert code == 130, err[-2000:]
    assert not alive, f"orphaned processes: {alive}"
    assert out.read_text() == "an older campaign\n"
    again = _read(partial)
    assert _by_seed(kept).items() <= _by_seed(again).items()  # the rows kept are kept
    assert json.loads(summary_path.read_text())["complete"] is False

    run = subprocess.run(_campaign(out, "--resume"), capture_output=True, text=True,
                         timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    assert not partial.exists()
    rows, whole = _read(out), _read(uninterrupted)
    assert [r["seed"] for r in rows] == [str(s) for s in range(N)]
    assert list(rows[0]) == list(whole[0])
    assert _by_seed(rows) == _by_seed(whole)
    summary = json.loads(summary_path.read_text())
    reference = json.loads(uninterrupted.with_name("runs.csv.summary.json").read_text())
    assert summary["complete"] is True and summary["table"] == str(out)
    for key in ("runs", "seeds", "success_rate", "fell_rate", "errors", "error_seeds"):
        assert summary[key] == reference[key], key

    # Resuming a complete table runs nothing and changes nothing
    run = subprocess.run(_campaign(out, "--resume"), capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 0 and _read(out) == rows


# -- failed runs ------------------------------------------------------------------------------
@dc.dataclass(frozen=True)
class Planted:
    """A stand-in scenario: what run_campaign reads of one, and where runs leave a trace."""

    logdir: str
    name: str = "planted"
    duration_s: float = 1.0


def planted_run(scenario, seed, duration_s):
    """Seed 1 kills its worker, seed 2 always raises, seed 3 raises the first time; each start
    of a run is one line in its log."""
    log = Path(scenario.logdir) / f"{seed}.log"
    with log.open("a") as f:
        f.write("ran\n")
    time.sleep(0.3)  # results of runs before it have left their workers by now
    if seed == 1:
        os._exit(1)
    if seed == 2:
        raise RuntimeError("planted")
    if seed == 3 and len(log.read_text().splitlines()) == 1:
        raise RuntimeError("once")
    row = mc.error_row(seed, duration_s, None)
    row["success"] = True
    return row


def test_failed_runs_become_rows_and_cost_no_other_run(tmp_path):
    import cloudpickle

    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    streamed = []
    rows, summary = mc.run_campaign(Planted(str(tmp_path)), 6, workers=2, run=planted_run,
                                    on_row=streamed.append)
    assert [r["seed"] for r in rows] == list(range(6))
    assert sorted(r["seed"] for r in streamed) == list(range(6))
    errors = {r["seed"]: r["error"] for r in rows if r["error"] is not None}
    assert errors.keys() == {1, 2}
    assert errors[1].startswith("KilledWorker") and errors[2] == "RuntimeError: planted"
    assert rows[1]["fell"] is None and rows[1]["success"] is False
    assert summary["errors"] == 2 and summary["error_seeds"] == [1, 2]
    runs = {s: _lines(tmp_path / f"{s}.log") for s in range(6)}
    # retried once each; the worker's death re-ran none of the runs already done
    assert runs == {0: 1, 1: 2, 2: 2, 3: 2, 4: 1, 5: 1}


def _broken_after_two_rows(breaking):
    """An in-process cluster of one worker, the rows streamed from it, and an ``on_row``
    that calls ``breaking(cluster)`` once two rows are in."""
    from dask.distributed import LocalCluster

    cluster = LocalCluster(n_workers=1, processes=False, threads_per_worker=1,
                           dashboard_address=None)
    streamed = []

    def on_row(row):
        streamed.append(row)
        if len(streamed) == 2:
            breaking(cluster)

    return cluster, streamed, on_row


def test_the_scheduler_dying_keeps_the_rows_and_does_not_hang(tmp_path):
    cluster, streamed, on_row = _broken_after_two_rows(
        lambda cluster: cluster.sync(cluster.scheduler.close))
    t0 = time.monotonic()
    try:
        with pytest.raises(mc.CampaignLostError, match="lost the cluster"):
            mc.run_campaign(Planted(str(tmp_path)), 12, first_seed=4, run=planted_run,
                            scheduler=cluster.scheduler_address, on_row=on_row)
        elapsed = time.monotonic() - t0
    finally:
        with contextlib.suppress(Exception):  # its scheduler is gone: don't wait for it
            cluster.close(timeout=1)
    assert 2 <= len(streamed) < 12 and elapsed < 15


# -- a cluster that is not there ----------------------------------------------------------------
def test_a_scheduler_without_workers_exits_2_after_the_timeout(tmp_path):
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=0, processes=False, protocol="tcp", host="127.0.0.1",
                      dashboard_address=None) as cluster:
        address = cluster.scheduler_address
        t0 = time.monotonic()
        run = subprocess.run(_cli("montecarlo", "balance", "--n", "2", "--scheduler", address,
                                  "--connect-timeout", "2", "--out", str(tmp_path / "r.csv")),
                             capture_output=True, text=True, timeout=120)
        elapsed = time.monotonic() - t0
    assert run.returncode == 2, run.stderr[-2000:]
    assert address in run.stderr and "no worker joined within 2 s" in run.stderr
    assert elapsed < 20
    assert not list(tmp_path.iterdir())  # nothing ran: no partial, no summary


def test_an_unreachable_scheduler_exits_2(tmp_path):
    run = subprocess.run(_cli("montecarlo", "balance", "--n", "2", "--scheduler",
                              "tcp://127.0.0.1:9", "--connect-timeout", "1",
                              "--out", str(tmp_path / "r.csv")),
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2 and "tcp://127.0.0.1:9" in run.stderr, run.stderr[-2000:]


def test_bad_connect_timeout_exits_2():
    run = subprocess.run(_cli("montecarlo", "balance", "--n", "2", "--connect-timeout", "0"),
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2 and "--connect-timeout=0" in run.stderr


# -- the streamed file ------------------------------------------------------------------------
def test_streamed_rows_read_back_as_they_were_and_a_cut_row_is_dropped(tmp_path):
    path = tmp_path / "runs.csv.partial"
    rows = [mc.error_row(s, 1.0, "RuntimeError: x" if s == 1 else None) for s in range(3)]
    rows[0].update(fell=False, success=True, max_abs_pitch_rad=0.1 + 0.2, torques_finite=True)
    stream = mc.RowStream(path, mc.columns(1.0), rows[:1])
    for row in rows[1:]:
        stream.write(row)
        assert mc.read_rows(path)[1][-1] == row  # on disk once written
    stream.close()
    with path.open("a") as f:
        f.write("3,0.9")  # a writer killed in the middle of a row
    fieldnames, back = mc.read_rows(path)
    assert fieldnames == mc.columns(1.0) and back == rows


def test_resume_refuses_a_table_of_another_duration(tmp_path):
    out = tmp_path / "runs.csv"
    stream = mc.RowStream(out.with_name("runs.csv.partial"), mc.columns(1.0),
                          [mc.error_row(0, 1.0, "x")])
    stream.close()
    run = subprocess.run(_cli("montecarlo", "balance", "--n", "2", "--duration", "2",
                              "--out", str(out), "--resume"),
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2 and "push_t_s" in run.stderr, run.stderr[-2000:]


# -- reproduce's process pool -----------------------------------------------------------------
@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGKILL, -9)])
def test_killing_reproduce_leaves_no_worker(tmp_path, sig, code):
    if sig == signal.SIGKILL and not sys.platform.startswith("linux"):
        pytest.skip("the pool's processes die with their parent on Linux (PR_SET_PDEATHSIG)")
    proc = subprocess.Popen(_cli("reproduce", "--out", str(tmp_path), "--workers", "2",
                                 "--quiet"), stderr=subprocess.PIPE, text=True)
    parent = psutil.Process(proc.pid)
    deadline = time.monotonic() + 60
    while len(parent.children()) < 2 and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)  # into their runs
    children = parent.children(recursive=True)
    assert len(children) >= 2
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err[-2000:]
    _, alive = psutil.wait_procs(children, timeout=10)
    assert not alive, f"orphaned processes: {alive}"


def _boom_or_wait(name):
    if name == "boom":
        raise RuntimeError("planted")
    time.sleep(60)


def test_an_exception_in_reproduce_ends_the_pool(monkeypatch):
    from diablo_drake.scenarios import reproduce

    monkeypatch.setattr(reproduce, "run_one", _boom_or_wait)
    before = {p.pid for p in psutil.Process().children(recursive=True)}
    t0 = time.monotonic()
    with pytest.raises(RuntimeError, match="planted"):
        reproduce.run_all(["slow", "boom", "slow too"], workers=2)
    assert time.monotonic() - t0 < 20  # not the 60 s the other runs would take
    pool = [p for p in psutil.Process().children(recursive=True) if p.pid not in before]
    _, alive = psutil.wait_procs(pool, timeout=5)
    assert not alive


# -- inputs are never outputs; one campaign per --out ----------------------------------------
@pytest.mark.parametrize("how", ["same", "symlink", "hardlink", "params", "summary"])
def test_the_out_is_never_an_input(tmp_path, how):
    scenario = tmp_path / "scen.yaml"
    scenario.write_text("duration_s: 0.1\n")
    args = ["montecarlo", str(scenario), "--n", "1", "--quiet"]
    out = {"same": scenario, "symlink": tmp_path / "link.csv",
           "hardlink": tmp_path / "hard.csv", "params": tmp_path / "p.csv",
           "summary": tmp_path / "r.csv"}[how]
    if how == "symlink":
        out.symlink_to(scenario)
    elif how == "hardlink":
        os.link(scenario, out)
    elif how == "params":
        args = ["montecarlo", "balance", "--n", "1", "--params", str(out), "--quiet"]
        out.write_text("duration_s: 0.1\n")
    elif how == "summary":  # a file the campaign writes next to FILE
        scenario = tmp_path / "r.csv.summary.json"
        scenario.write_text("duration_s: 0.1\n")
        args[1] = str(scenario)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    run = subprocess.run(_cli(*args, "--out", str(out)), capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 2, run.stderr[-2000:]
    assert "is the input" in run.stderr and "it would be overwritten" in run.stderr
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


def test_a_second_campaign_on_the_same_out_exits_2_naming_the_first(tmp_path):
    """The lock of a running campaign (held here) keeps a second one off its files: it
    names the pid holding them and writes nothing."""
    from diablo_drake.analysis.campaign_files import CampaignBusyError, CampaignLock

    out = tmp_path / "runs.csv"
    with CampaignLock(out) as lock:
        assert lock.path.read_text() == f"{os.getpid()}\n"
        with pytest.raises(CampaignBusyError, match=f"pid {os.getpid()}"):
            CampaignLock(out).__enter__()  # another open file: flock refuses it as well
        run = subprocess.run(_campaign(out), capture_output=True, text=True, timeout=120)
        assert run.returncode == 2, run.stderr[-2000:]
        assert f"another campaign (pid {os.getpid()}) is running on it" in run.stderr
        assert sorted(p.name for p in tmp_path.iterdir()) == ["runs.csv.lock"]
    assert not list(tmp_path.iterdir())  # released and removed


def test_a_lock_left_by_a_killed_campaign_is_taken_over(tmp_path):
    from diablo_drake.analysis.campaign_files import CampaignLock

    out = tmp_path / "runs.csv"
    out.with_name("runs.csv.lock").write_text("999999\n")  # its holder died: no flock
    with CampaignLock(out) as lock:
        assert lock.path.read_text() == f"{os.getpid()}\n"


def test_n_is_bounded():
    run = subprocess.run(_cli("montecarlo", "balance", "--n", "4294967296"),
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2 and "--n=4294967296: allowed range [1, 100000]" in run.stderr


# -- waits with an end ------------------------------------------------------------------------
def test_a_server_that_is_not_dask_exits_2_after_the_timeout(tmp_path):
    """A socket that accepts and never answers: Dask's Client waits for ever on it."""
    import socket

    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(8)
    address = f"tcp://127.0.0.1:{server.getsockname()[1]}"
    try:
        run = subprocess.run(_cli("montecarlo", "balance", "--n", "2", "--scheduler", address,
                                  "--connect-timeout", "2", "--out", str(tmp_path / "r.csv")),
                             capture_output=True, text=True, timeout=120)
    finally:
        server.close()
    assert run.returncode == 2, run.stderr[-2000:]
    assert f"--scheduler={address}: no scheduler answered within 2 s" in run.stderr
    assert not list(tmp_path.iterdir())


def test_a_cluster_whose_workers_all_leave_fails_keeping_its_rows(tmp_path):
    cluster, streamed, on_row = _broken_after_two_rows(  # the scheduler stays, its worker goes
        lambda cluster: cluster.sync(next(iter(cluster.workers.values())).close))
    try:
        with pytest.raises(mc.CampaignLostError, match=r"no worker in the cluster .* for 2 s"):
            mc.run_campaign(Planted(str(tmp_path)), 12, first_seed=4, run=planted_run,
                            scheduler=cluster.scheduler_address, on_row=on_row,
                            connect_timeout_s=2.0)  # seeds 1 to 3 fail on purpose
    finally:
        with contextlib.suppress(Exception):
            cluster.close(timeout=5)
    assert 2 <= len(streamed) < 12


# -- resume is strict -------------------------------------------------------------------------
def _partial(tmp_path, rows, duration=0.5):
    out = tmp_path / "runs.csv"
    mc.RowStream(out.with_name("runs.csv.partial"), mc.columns(duration), rows).close()
    return out, out.with_name("runs.csv.partial")


def _ok_row(seed, duration=0.5):
    row = mc.error_row(seed, duration, None)
    row.update(fell=False, safe_mode_entered=False, torques_finite=True, success=True,
               max_abs_pitch_rad=0.01)
    return row


def _resume(out, partial, n=4, retry_errors=False, duration=0.5):
    from diablo_drake.cli.montecarlo import resumed_rows

    return resumed_rows(out, partial, mc.columns(duration), duration, range(n),
                        retry_errors=retry_errors)


@pytest.mark.parametrize("edit, named", [
    (lambda text: text.replace(",0.01,", ",\x00.01,", 1), "line 2: a NUL byte"),
    (lambda text: text.replace(",0.01,", ",abc,", 1), "line 2: max_abs_pitch_rad='abc': "
                                                       "expected a number"),
    (lambda text: text.replace("False", "maybe", 1), "line 2: fell='maybe': expected True "
                                                     "or False"),
    (lambda text: text + "\xff\xfe binary\n", "line 4: not UTF-8 text"),
    (lambda text: text.replace("\n", "\n1,2,3\n", 2).replace("\n1,2,3\n", "\n", 1),
     "line 3: 3 cells, the table has"),
    (lambda text: text + "x" * 20 + ",\n", "line 4: 2 cells"),
    (lambda text: text.replace("\n0,", "\nzero,", 1), "line 2: seed='zero'"),
])
def test_a_corrupt_partial_is_exit_2_naming_the_line(tmp_path, edit, named):
    from diablo_drake.yaml_io import ConfigError

    out, partial = _partial(tmp_path, [_ok_row(0), _ok_row(1)])
    raw = edit(partial.read_text(encoding="utf-8"))
    partial.write_bytes(raw.encode("utf-8", "surrogateescape") if "\xff" not in raw else
                        raw.encode("latin-1", "replace"))
    with pytest.raises(ConfigError, match=re.escape(f"{partial} {named}")):
        _resume(out, partial)


def test_a_corrupt_partial_exits_2_on_the_command_line(tmp_path):
    out, partial = _partial(tmp_path, [_ok_row(0)])
    partial.write_text(partial.read_text().replace("True", "\x00", 1))
    run = subprocess.run(_cli("montecarlo", "balance", "--n", "2", "--duration", "0.5",
                              "--out", str(out), "--resume"),
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2, run.stderr[-2000:]
    assert f"{partial} line 2: a NUL byte" in run.stderr and "Traceback" not in run.stderr


@pytest.mark.parametrize("change, named", [
    (dict(fell=True), "has success=True, but fell=True"),  # a fall written over a success
    (dict(success=False), "has success=False, but fell=False"),
    (dict(error="RuntimeError: x"), "has error='RuntimeError: x' and also fell=False"),
    (dict(fell=None), "has no fell and no error"),
])
def test_edited_rows_are_refused(tmp_path, change, named):
    from diablo_drake.yaml_io import ConfigError

    row = _ok_row(1)
    row.update(change)
    out, partial = _partial(tmp_path, [_ok_row(0), row])
    with pytest.raises(ConfigError, match=re.escape(f"row of seed 1 {named}")):
        _resume(out, partial)


def test_a_seed_twice_is_refused(tmp_path):
    from diablo_drake.yaml_io import ConfigError

    out, partial = _partial(tmp_path, [_ok_row(0), _ok_row(0)])
    with pytest.raises(ConfigError, match="has two rows of seed 0"):
        _resume(out, partial)


def test_a_resume_file_is_size_checked_before_it_is_read(tmp_path):
    from diablo_drake.analysis.campaign_files import table_limit
    from diablo_drake.yaml_io import ConfigError

    out, partial = _partial(tmp_path, [_ok_row(0)])
    partial.unlink()
    partial.symlink_to("/dev/zero")  # read, it never ends
    with pytest.raises(ConfigError, match="is a character device, not a regular file"):
        _resume(out, partial)
    partial.unlink()
    with partial.open("wb") as f:  # sparse: no disk, no memory unless read
        f.truncate(table_limit(4) + 1)
    with pytest.raises(ConfigError, match="larger than .* kB, more than a table of this "
                                          "campaign holds"):
        _resume(out, partial)


def test_retry_errors_runs_the_error_rows_again(tmp_path):
    error = mc.error_row(0, 0.5, "RuntimeError: an old bug")
    out, partial = _partial(tmp_path, [error, _ok_row(1)])
    assert [r["seed"] for r in _resume(out, partial, n=2)] == [0, 1]
    assert [r["seed"] for r in _resume(out, partial, n=2, retry_errors=True)] == [1]
    # without the flag the old error is kept, nothing runs, and the exit code says so
    run = subprocess.run(_cli("montecarlo", "balance", "--n", "2", "--duration", "0.5",
                              "--out", str(out), "--resume", "--quiet"),
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 1 and "an old bug" in run.stdout, run.stderr[-2000:]
    assert _read(out)[0]["error"] == "RuntimeError: an old bug"
    _partial(tmp_path, [error, _ok_row(1)])
    run = subprocess.run(_cli("montecarlo", "balance", "--n", "2", "--duration", "0.5",
                              "--workers", "1", "--out", str(out), "--resume",
                              "--retry-errors", "--quiet"),
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    rows = _read(out)
    assert rows[0]["error"] == "" and rows[0]["fell"] in ("True", "False")  # run again
    assert rows[1]["max_abs_pitch_rad"] == "0.01"  # kept as it was


def test_resume_refuses_a_campaign_of_the_other_engine(tmp_path):
    """A table holds one engine's runs: ``--resume --engine E`` refuses a summary naming the
    other (a summary without ``engine`` is Drake's, written before there was a choice)."""
    from diablo_drake.cli.montecarlo import check_resumed_engine
    from diablo_drake.yaml_io import ConfigError

    summary = tmp_path / "mc.csv.summary.json"
    check_resumed_engine(summary, "mujoco")  # no summary yet: nothing to hold it to
    summary.write_text(json.dumps({"engine": "drake", "complete": False}))
    check_resumed_engine(summary, "drake")
    with pytest.raises(ConfigError, match="resume it with --engine drake"):
        check_resumed_engine(summary, "mujoco")
    summary.write_text(json.dumps({"complete": False}))
    with pytest.raises(ConfigError):
        check_resumed_engine(summary, "mujoco")


def test_the_summary_names_its_engine():
    rows = [mc.error_row(0, 1.0, "RuntimeError: planted")]
    for engine in ("drake", "mujoco"):
        summary = mc.summarize(rows, "balance", 1.0, engine)
        assert summary["engine"] == engine
        assert mc.format_summary(summary).startswith(f"montecarlo balance on {engine}:")
