"""The screenshots in docs/img, taken with headless Chromium (Debian's `chromium`):

* ``meshcat.png``: the scene of the live page of ``diablo-drake simulate balance --meshcat``,
  mid-run;
* ``replay.png``: a frame of the ``--html`` replay after a 3.7 m drive at 1 m/s.

Run: ``.venv/bin/python scripts/screenshots.py [OUT_DIR]`` (needs ``apt-get install
chromium``; about a minute).

How it waits for the scene: each page is a self-contained HTML file, shot after it has run
for a budget of Chromium's virtual time (``--virtual-time-budget``), so the shot comes once
the page has loaded its scene and drawn it for that long, however slow the machine. The live
page itself cannot be shot so: its scene arrives over an open connection to the Meshcat
server, which never lets virtual time settle, and ``--timeout`` shoots the page before the
scene arrives (an empty floor). Its scene is taken from the server instead: the page the
server offers at ``/download``, the scene as it stands, in one file.
"""

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CLI = [str(Path(sys.executable).with_name("diablo-drake"))]
SIZE = "1280,800"
LIVE_BUDGET_MS = 3000  # the downloaded scene is still: enough to load and draw it
REPLAY_BUDGET_MS = 3800  # near the end of the replay's 4 s loop


def chromium(url: str, out: Path, *, virtual_ms: int) -> None:
    """Shoot ``url`` to ``out`` after ``virtual_ms`` of the page's virtual time."""
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        sys.exit("screenshots: Chromium is missing: apt-get install chromium")
    with tempfile.TemporaryDirectory() as profile:
        flags = ["--headless", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader",
                 "--enable-unsafe-swiftshader", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", f"--user-data-dir={profile}", f"--window-size={SIZE}",
                 f"--screenshot={out}", f"--virtual-time-budget={virtual_ms}"]
        subprocess.run([exe, *flags, url], capture_output=True, timeout=180, check=True)


def live(out: Path, scene: Path) -> None:
    """The live page's scene mid-run, saved to ``scene`` from the server, then shot."""
    proc = subprocess.Popen([*CLI, "simulate", "balance", "--meshcat", "--duration", "30",
                             "--hold", "5"], stderr=subprocess.PIPE, text=True)
    try:
        url = None
        while url is None:
            line = proc.stderr.readline()
            if not line:
                sys.exit("screenshots: simulate --meshcat ended before printing its URL")
            match = re.search(r"http://[\w.:-]+", line)
            url = match.group(0) if match else None
        time.sleep(2.0)  # mid-run
        with urllib.request.urlopen(f"{url}/download", timeout=60) as page:
            scene.write_bytes(page.read())
    finally:
        proc.terminate()
        proc.wait(timeout=30)
    chromium(scene.as_uri(), out, virtual_ms=LIVE_BUDGET_MS)


def replay(out: Path, html: Path) -> None:
    subprocess.run([*CLI, "simulate", "balance", "--duration", "4", "--html", str(html),
                    "--set", "commands=[{t: 0.0, speed_mps: 0.0}, {t: 0.5, speed_mps: 1.0}]"],
                   check=True, capture_output=True)
    chromium(html.as_uri(), out, virtual_ms=REPLAY_BUDGET_MS)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("out_dir", nargs="?", default=str(ROOT / "docs" / "img"),
                        metavar="OUT_DIR", help="where to write them (default docs/img)")
    out_dir = Path(parser.parse_args(argv).out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        live(out_dir / "meshcat.png", Path(tmp) / "live.html")
        replay(out_dir / "replay.png", Path(tmp) / "drive.html")
    print(f"wrote {out_dir / 'meshcat.png'} and {out_dir / 'replay.png'}")


if __name__ == "__main__":
    main()
