"""`diablo-drake reproduce`: every paper scenario run once (sensor noise on, motor envelope
on), each published claim checked on the simulated truth, and the committed report under
docs/reproduction/ still the one the code produces (same pass/fail column)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from diablo_drake.progress import Progress
from diablo_drake.scenarios.config import list_scenarios
from diablo_drake.scenarios.reproduce import ALL_CLAIMS, bounds, paper_scenarios, reproduce

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = ROOT / "docs" / "reproduction"

#: Claims the diagram does not meet, with what we measured and why (see the closing note
#: and docs/reproduction/report.md). strict: a fix that makes one pass must update this.
KNOWN_FAILURES = {
    "spacewalk_1hz_split": "falls at 2 m/s: a 1 Hz split wave moves one wheel to 2.31 m/s, "
                           "past the motors' 2.15 m/s no-load speed (114 % at the motor, which "
                           "turns relative to the shin); the envelope leaves no torque",
    "spacewalk_1hz_speed": "same run as spacewalk_1hz_split (fell)",
}

pytestmark = pytest.mark.slow  # ~6 min: 29 scenarios, two processes


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduction")
    rows = reproduce(out, workers=2, progress=Progress("reproduce", unit="scenarios"))
    return out, {r["key"]: r for r in rows}


def _claim_params():
    """Known failures are strict xfails: a fix that makes one pass turns the run red until
    KNOWN_FAILURES (and the committed report) are updated."""
    return [pytest.param(c, id=c.key, marks=pytest.mark.xfail(
        strict=True, reason=KNOWN_FAILURES[c.key])) if c.key in KNOWN_FAILURES
        else pytest.param(c, id=c.key) for c in ALL_CLAIMS]


@pytest.mark.parametrize("claim", _claim_params())
def test_claim_on_the_simulated_truth(report, claim):
    _, rows = report
    row = rows[claim.key]
    assert not row["fell"], (f"{claim.scenario} fell at {row['fell_time_s']} s "
                             f"(measured {row['measured']:.3f} {row['unit']})")
    lo, hi = bounds(claim)
    assert lo <= row["measured"] <= hi, row


def test_report_matches_the_committed_one(report):
    out, rows = report
    committed = json.loads((COMMITTED / "report.json").read_text())
    assert {r["key"]: r["pass"] for r in committed["rows"]} == \
        {k: r["pass"] for k, r in rows.items()}, \
        "regenerate: diablo-drake reproduce --out docs/reproduction"
    generated = json.loads((out / "report.json").read_text())
    assert generated["summary"]["rows"] == len(ALL_CLAIMS)
    md = (out / "report.md").read_text()
    for claim in ALL_CLAIMS:
        assert claim.quantity.replace("|", "\\|") in md  # table cells escape the bar
    for name in paper_scenarios():
        png = out / f"{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert png.stat().st_size < 150_000  # small enough to commit
        assert (COMMITTED / f"{name}.png").exists()


def test_scenarios_command_lists_every_builtin():
    done = subprocess.run([sys.executable, "-m", "diablo_drake", "scenarios"],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    listed = [line.split()[0] for line in done.stdout.splitlines() if line.strip()]
    assert listed == list_scenarios()
    assert set(paper_scenarios()) <= set(listed)


def test_reproduce_rejects_bad_workers(tmp_path):
    done = subprocess.run([sys.executable, "-m", "diablo_drake", "reproduce", "--out",
                           str(tmp_path), "--workers", "0"], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 2 and "--workers=0" in done.stderr
