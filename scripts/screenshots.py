"""The screenshots in docs/img, taken with headless Chromium (Debian's `chromium`):

* ``meshcat.png``: the live page of ``diablo-drake simulate balance --meshcat``;
* ``replay.png``: a frame of the ``--html`` replay after a 3.7 m drive at 1 m/s.

Run: ``.venv/bin/python scripts/screenshots.py [OUT_DIR]`` (needs ``apt-get install
chromium``; about a minute).
"""

import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CLI = [str(Path(sys.executable).with_name("diablo-drake"))]
SIZE = "1280,800"


def chromium(url: str, out: Path, *, timeout_ms: int | None = None,
             virtual_ms: int | None = None) -> None:
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        sys.exit("screenshots: Chromium is missing: apt-get install chromium")
    with tempfile.TemporaryDirectory() as profile:
        flags = ["--headless", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader",
                 "--enable-unsafe-swiftshader", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", f"--user-data-dir={profile}", f"--window-size={SIZE}",
                 f"--screenshot={out}"]
        if timeout_ms:
            flags.append(f"--timeout={timeout_ms}")
        if virtual_ms:
            flags.append(f"--virtual-time-budget={virtual_ms}")
        subprocess.run([exe, *flags, url], capture_output=True, timeout=180, check=True)


def live(out: Path) -> None:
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
        time.sleep(2.0)
        chromium(url, out, timeout_ms=15000)  # mid-run: the page takes a while to load
    finally:
        proc.terminate()
        proc.wait(timeout=30)


def replay(out: Path, html: Path) -> None:
    subprocess.run([*CLI, "simulate", "balance", "--duration", "4", "--html", str(html),
                    "--set", "commands=[{t: 0.0, speed_mps: 0.0}, {t: 0.5, speed_mps: 1.0}]"],
                   check=True, capture_output=True)
    chromium(html.as_uri(), out, virtual_ms=3800)  # near the end of the 4 s loop


if __name__ == "__main__":
    out_dir = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "docs" / "img"
    out_dir.mkdir(parents=True, exist_ok=True)
    live(out_dir / "meshcat.png")
    with tempfile.TemporaryDirectory() as tmp:
        replay(out_dir / "replay.png", Path(tmp) / "drive.html")
    print(f"wrote {out_dir / 'meshcat.png'} and {out_dir / 'replay.png'}")
