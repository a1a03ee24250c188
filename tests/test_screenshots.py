"""scripts/screenshots.py: its shots wait for what a page draws late, and its help says how."""

import importlib.util
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "screenshots.py"


def _script():
    spec = importlib.util.spec_from_file_location("screenshots", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_help_says_how_it_waits():
    run = subprocess.run([sys.executable, str(SCRIPT), "--help"], capture_output=True,
                         text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    assert "--virtual-time-budget" in run.stdout and "/download" in run.stdout


def test_every_shot_runs_on_virtual_time(monkeypatch, tmp_path):
    screenshots = _script()
    calls = []
    monkeypatch.setattr(screenshots.shutil, "which", lambda name: "/usr/bin/" + name)
    monkeypatch.setattr(screenshots.subprocess, "run",
                        lambda cmd, **kwargs: calls.append(cmd))
    screenshots.chromium("file:///page.html", tmp_path / "a.png", virtual_ms=1234)
    (cmd,) = calls
    assert "--virtual-time-budget=1234" in cmd
    assert not any(flag.startswith("--timeout") for flag in cmd)


# A page that draws its content 1.5 s after it loaded (as a Meshcat page draws its scene once
# the scene has arrived): red until then, green after.
LATE_PAGE = """<!DOCTYPE html><html><body style="margin:0;background:rgb(255,0,0)">
<script>setTimeout(() => { document.body.style.background = "rgb(0,255,0)"; }, 1500);
</script></body></html>"""


@pytest.mark.skipif(not (shutil.which("chromium") or shutil.which("chromium-browser")),
                    reason="needs Chromium (apt-get install chromium)")
def test_the_shot_shows_what_the_page_draws_late(tmp_path):
    from matplotlib.image import imread

    page = tmp_path / "late.html"
    page.write_text(LATE_PAGE)
    out = tmp_path / "late.png"
    _script().chromium(page.as_uri(), out, virtual_ms=3000)
    red, green, blue = imread(out)[400, 640, :3]
    assert green > 0.9 and red < 0.1 and blue < 0.1
