"""Progress of the long commands: on stderr only (a bar on a terminal, plain lines
otherwise), none with --quiet, --json stdout still one JSON object. The slow workloads
(3D runs, SOS programs, scenarios) are replaced by fakes; the real `analyze --model 3d` is
checked in test_closed_loop.py."""

import io
import json
import math
import re
import time

import numpy as np
import pytest

from diablo_drake import cli, progress
from diablo_drake.analysis import delay_margin, roa
from diablo_drake.analysis import roa_certificate as roa_cert
from diablo_drake.progress import Progress, progress_for

LINE = re.compile(r"^work: (\d+)/4 runs, step \d+ \((\d+ s) elapsed(, ~\d+ s left)?\)$")


class FakeTerminal(io.StringIO):
    def isatty(self):
        return True


def test_plain_lines_when_not_a_terminal():
    out = io.StringIO()
    with Progress("work", total=4, unit="runs", stream=out, interval_s=0.0) as p:
        for k in range(4):
            p.advance(status=f"step {k}")
    lines = out.getvalue().splitlines()
    assert "\r" not in out.getvalue() and len(lines) == 4
    for k, line in enumerate(lines, start=1):
        m = LINE.match(line)
        assert m, line
        assert int(m[1]) == k
        assert (m[3] is not None) == (k < 4)  # the time left while there is some


def test_plain_lines_are_throttled_but_the_last_one_shows():
    out = io.StringIO()
    with Progress("work", total=10, stream=out, interval_s=60.0) as p:
        for _ in range(10):
            p.advance()
    lines = out.getvalue().splitlines()
    assert len(lines) == 2 and lines[0].startswith("work: 1/10") \
        and lines[1].startswith("work: 10/10")
    out = io.StringIO()
    with Progress("work", stream=out, interval_s=60.0) as p:  # total unknown
        for _ in range(3):
            p.advance()
    assert [line.split(" (")[0] for line in out.getvalue().splitlines()] == \
        ["work: 1", "work: 3"]  # close() shows the state held back


def test_quiet_and_not_yet_say_nothing():
    out = io.StringIO()
    with Progress("work", total=3, stream=out, quiet=True) as p:
        for _ in range(3):
            p.advance()
        p.stage("x")
    with Progress("work", total=3, stream=out, after_s=3600.0) as p:
        p.advance()
    assert out.getvalue() == ""


def test_a_bar_on_a_terminal():
    out = FakeTerminal()
    p = Progress("work", total=4, unit="runs", stream=out, interval_s=0.0)
    p.advance(status="first")
    p.advance(status="second, longer")
    p.advance(status="3")
    assert "\n" not in out.getvalue() and out.getvalue().count("\r") == 3
    assert "work: [" + "#" * 18 + "." * 6 + "] 3/4 runs, 3" in out.getvalue()
    p.close()
    assert out.getvalue().endswith("\n")
    # each redraw covers the longer line before it
    frames = out.getvalue().rstrip("\n").split("\r")[1:]
    assert len(frames[2]) >= len(frames[1])


def test_stages_and_finish():
    out = io.StringIO()
    with Progress("analyze", unit="stages", stream=out, interval_s=60.0) as p:
        p.expect(3)
        for name in ("a", "b", "c"):
            p.stage(name)
        p.finish()
    heads = [line.split(" (")[0] for line in out.getvalue().splitlines()]
    assert heads == ["analyze: 0/3 stages, a ...", "analyze: 1/3 stages, b ...",
                     "analyze: 2/3 stages, c ...", "analyze: 3/3 stages, done"]
    assert "left" not in out.getvalue()  # stages differ in length: no estimate


def test_time_left_from_the_work_of_unequal_steps():
    p = Progress("work", quiet=True)
    p.expect(3, work=12.0)  # a step of cost 10, then two of 1
    time.sleep(0.05)
    p.advance(work=10.0)
    assert p.remaining_s == pytest.approx(p.elapsed_s * 2 / 10, rel=0.05)
    q = Progress("work", total=3, quiet=True)  # no work given: the mean step
    time.sleep(0.05)
    q.advance()
    assert q.remaining_s == pytest.approx(q.elapsed_s * 2, rel=0.05)


def test_progress_for_writes_stderr_not_stdout(capsys):
    with progress_for("cmd", total=2.0, unit="s") as p:
        p.update(0.5)
        p.update(2.0)
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.splitlines()[-1].startswith("cmd: 2/2 s (")
    assert "cmd: 0.5/2 s" in captured.err
    with progress_for("cmd", total=2.0, quiet=True) as p:
        p.update(2.0)
    assert capsys.readouterr() == ("", "")


def test_a_closed_stream_does_not_crash():
    out = io.StringIO()
    out.close()
    with Progress("work", total=2, stream=out) as p:
        p.advance()
        p.advance()


def test_bisection_counts_are_the_runs_made():
    assert progress.bisection_steps(1.2, 0.02) == 6
    for tol, limit in ((0.02, 1.2), (0.05, 0.3), (0.001, 1.0)):
        calls = []

        def holds(theta, calls=calls):
            calls.append(theta)
            return abs(theta) < 0.37

        roa.bisect_tilt(holds, +1.0, tol, limit)
        assert len(calls) == roa.bisection_runs(tol, limit)


def test_delay_margin_advances_per_run(monkeypatch):
    calls = []

    def survives(delay_s, **kw):
        calls.append(delay_s)
        return delay_s < 0.0123

    monkeypatch.setattr(delay_margin, "survives_delay", survives)
    out = io.StringIO()
    with Progress("delay", stream=out, interval_s=0.0) as p:
        good, bad = delay_margin.measured_delay_margin(progress=p)
    assert good < 0.0123 <= bad
    lines = out.getvalue().splitlines()
    assert len(calls) == len(lines) == delay_margin.delay_margin_runs() == p.total == p.done
    assert "sensor delay 50.00 ms: failed" in lines[0]


def _fake_delay(monkeypatch):
    monkeypatch.setattr(delay_margin, "survives_delay", lambda delay_s, **kw: delay_s < 0.0123)


@pytest.mark.parametrize("quiet", [False, True])
def test_analyze_delay_margin_json_stays_clean(monkeypatch, capsys, quiet):
    _fake_delay(monkeypatch)
    args = ["analyze", "--delay-margin", "--json"] + (["--quiet"] if quiet else [])
    assert cli.main(args) == 0
    captured = capsys.readouterr()
    report = json.loads(captured.out)  # stdout is the one JSON object
    assert report["margins"]["measured_delay_s"] < 0.0123
    mine = [line for line in captured.err.splitlines()
            if line.startswith("analyze --delay-margin:")]
    if quiet:
        assert mine == []
    else:
        runs = 2 * delay_margin.delay_margin_runs()
        assert mine[-1].startswith(f"analyze --delay-margin: {runs}/{runs} runs, ")


def _fake_roa(monkeypatch):
    def certify(leg_length_m, params=None, steps=roa_cert.RHO_BISECTION_STEPS, progress=None,
                **_options):  # fast=...: the real one's paths, not the fake's concern
        for _ in range(roa_cert.certify_solves(steps)):
            progress.advance(status="fake SOS")
        S = np.eye(8)
        return roa_cert.Certificate(leg_length_m, 0.04, 0.01, 0.09, S, 0.0, 0.2, None,
                                       "fake", 0.0)

    monkeypatch.setattr(roa, "certify", certify)
    monkeypatch.setattr(roa, "survives", lambda leg, theta, pitch=0.0, supervisor=True,
                        **_options: abs(theta) < (0.5 if supervisor else 0.7))


@pytest.mark.parametrize("quiet", [False, True])
def test_roa_progress_per_bisection_step(monkeypatch, capsys, quiet):
    _fake_roa(monkeypatch)
    # one process: the fakes exist only in this one (a pool's workers would run the real roa)
    args = ["roa", "--leg-length", "0.2", "--json", "--workers", "1"] \
        + (["--quiet"] if quiet else [])
    assert cli.main(args) == 0
    captured = capsys.readouterr()
    report = json.loads(captured.out)
    assert math.isclose(report["simulated_pendulum_rad"][1], 0.5, abs_tol=roa.SIM_TOLERANCE_RAD)
    mine = [line for line in captured.err.splitlines() if line.startswith("roa:")]
    if quiet:
        assert mine == []
        return
    total = roa.roa_steps()
    assert total == roa_cert.certify_solves() + 6 * roa.bisection_runs()
    assert mine[-1].startswith(f"roa: {total}/{total} steps, done (")
    assert any("left)" in line for line in mine[:-1])  # the time left, while there is some


def test_reproduce_advances_per_scenario(monkeypatch):
    from diablo_drake.scenarios import reproduce

    def run_one(name):
        return reproduce.ScenarioRun(name, {"fell": name == "b"}, {}, 0.1)

    monkeypatch.setattr(reproduce, "run_one", run_one)
    out = io.StringIO()
    with Progress("reproduce", unit="scenarios", stream=out, interval_s=0.0) as p:
        runs = reproduce.run_all(["a", "b", "c"], workers=1, progress=p)
    assert list(runs) == ["a", "b", "c"]
    heads = [line.split(" (")[0] for line in out.getvalue().splitlines()]
    assert heads == ["reproduce: 1/3 scenarios, a ok", "reproduce: 2/3 scenarios, b FELL",
                     "reproduce: 3/3 scenarios, c ok"]
    assert reproduce.run_all(["a"], workers=1).keys() == {"a"}  # silent by default


@pytest.mark.parametrize("command", ["analyze", "simulate balance", "reproduce",
                                     "montecarlo balance --n 1", "roa"])
def test_quiet_flag_everywhere(command):
    args = cli.build_parser().parse_args([*command.split(), "--quiet"])
    assert args.quiet is True
