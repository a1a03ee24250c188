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


def test_the_scheduler_dying_keeps_the_rows_and_does_not_hang(tmp_path):
    from dask.distributed import LocalCluster

    cluster = LocalCluster(n_workers=1, processes=False, threads_per_worker=1,
                           dashboard_address=None)
    streamed = []

    def on_row(row):
        streamed.append(row)
        if len(streamed) == 2:
            cluster.sync(cluster.scheduler.close)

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
