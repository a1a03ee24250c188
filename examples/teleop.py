"""Drive DIABLO: the keys the Meshcat buttons bind, pressed from a script.

    python examples/teleop.py             # headless: a scripted drive, printed
    python examples/teleop.py --meshcat   # the same, watched live (then drive it yourself:
                                          # the page's buttons, keys W A S D Q E, Space ...)

``diablo-drake teleop`` is the interactive version of this: Meshcat buttons, keyboard and
sliders, at real time, until Ctrl-C.
"""

import argparse

from diablo_drake import load_config
from diablo_drake.teleop import KEYS, Teleop

# (key, seconds to hold the result): faster twice, turn left, stop, jump
DRIVE = [("w", 0.0), ("w", 2.5), ("a", 2.0), ("x", 1.5), (" ", 2.0)]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--meshcat", action="store_true", help="watch it in Meshcat")
    parser.add_argument("--quick", action="store_true", help="a shorter drive")
    args = parser.parse_args()

    meshcat = None
    if args.meshcat:
        from diablo_drake.viewer import make_meshcat

        meshcat = make_meshcat()
    teleop = Teleop(load_config("balance", {"initial": {"pendulum_rad": -0.08}}),
                    meshcat=meshcat)
    scale = 0.6 if args.quick else 1.0
    for key, hold_s in DRIVE:
        teleop.press(key)  # the handler the buttons call
        teleop.run(hold_s * scale, realtime_rate=1.0 if meshcat else 0.0)
        print(f"t = {teleop.sim.context.get_time():5.2f} s  after {KEYS[key][0]:<10s} "
              f"{teleop.status_line()}")
    result = teleop.sim.result()
    print(f"drove {result.truth['x'][-1]:.2f} m, turned {result.truth['yaw'][-1]:.2f} rad, "
          f"highest wheel clearance {result.truth['wheel_clearance'].max():.3f} m, "
          f"fell: {result.fell}")
    if meshcat is not None:
        print(f"now drive it yourself at {meshcat.web_url()} (Ctrl-C to quit)")
        teleop.run(None)


if __name__ == "__main__":
    main()
