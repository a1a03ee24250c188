"""Draw docs/img/conventions.png: which way the estimate's, the command's and the mixer's
signals are positive (docs/custom-controller.md). The conventions are those of
``diablo_drake/params.py``'s module docstring: every sagittal angle is a right-handed rotation
about the robot's +y (left) axis, roll about +x (forward), yaw about +z (up).

Side view from the robot's right (x right, z up, so +y points into the page and a positive
rotation about it turns clockwise), top view (x right, y up) and front view (looking back
at the robot: its left on the right). The robot is drawn with every angle positive.

Run: ``.venv/bin/python scripts/draw_conventions.py`` (writes the PNG, prints its path).
"""

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Circle, FancyArrowPatch, Polygon  # noqa: E402

OUT = Path(__file__).resolve().parents[1] / "docs" / "img" / "conventions.png"
BLUE, RED, GREEN, GREY = "#1f5fa8", "#b3261e", "#2e7d32", "#555555"


def arrow(ax, start, end, color, text=None, at=None, **kw):
    ax.add_patch(FancyArrowPatch(start, end, arrowstyle="-|>", mutation_scale=14,
                                 color=color, lw=1.8, **kw))
    if text:
        ax.text(*(at or end), text, color=color, fontsize=9, ha="left", va="center")


def turn(ax, centre, radius, a0, a1, color, text, at, clockwise=True):
    """A curved arrow about ``centre`` from angle a0 to a1 (deg)."""
    r0 = (centre[0] + radius * math.cos(math.radians(a0)),
          centre[1] + radius * math.sin(math.radians(a0)))
    r1 = (centre[0] + radius * math.cos(math.radians(a1)),
          centre[1] + radius * math.sin(math.radians(a1)))
    arrow(ax, r0, r1, color, connectionstyle=f"arc3,rad={-0.45 if clockwise else 0.45}")
    ax.text(*at, text, color=color, fontsize=9, ha="left", va="center")


def head(ax, centre, angle, w=0.34, h=0.12, color=GREY):
    """A rectangle turned clockwise by ``angle`` (rad) about ``centre``."""
    c, s = math.cos(angle), math.sin(angle)
    corners = [(-w / 2, -h / 2), (w / 2, -h / 2), (w / 2, h / 2), (-w / 2, h / 2)]
    pts = [(centre[0] + c * x + s * y, centre[1] - s * x + c * y) for x, y in corners]
    ax.add_patch(Polygon(pts, closed=True, fc="#dddddd", ec=color, lw=1.5))


def side_view(ax):
    R, L, theta, pitch = 0.09, 0.34, 0.35, 0.2
    wheel = (0.0, R)
    hip = (wheel[0] + L * math.sin(theta), wheel[1] + L * math.cos(theta))
    ax.plot([-0.4, 0.62], [0, 0], color="k", lw=1)
    ax.add_patch(Circle(wheel, R, fc="#eeeeee", ec=GREY, lw=1.5))
    ax.plot([wheel[0], wheel[0]], [wheel[1], wheel[1] + 0.36], ls=":", color=GREY)
    ax.plot([wheel[0], hip[0]], [wheel[1], hip[1]], color=GREY, lw=5)
    head(ax, hip, pitch, w=0.36, h=0.1)
    ax.plot([hip[0] - 0.2, hip[0] + 0.26], [hip[1], hip[1]], ls=":", color=GREY)
    turn(ax, wheel, 0.19, 95, 85 - math.degrees(theta), BLUE,
         "+pendulum θ:\nhip ahead of the wheel", (0.13, 0.27))
    turn(ax, hip, 0.23, 12, -math.degrees(pitch) - 14, BLUE, "+pitch:\nnose down",
         (hip[0] + 0.27, hip[1] - 0.02))
    turn(ax, wheel, R + 0.035, 150, 40, RED, "+tau_w (wheel torque):\nrolls forward",
         (-0.39, 0.3))
    turn(ax, hip, 0.12, 150, 40, RED, "+tau_H (hip, on the head);\nthe rods feel -tau_H",
         (-0.39, hip[1] + 0.14))
    d = (math.sin(theta), math.cos(theta))
    start = (wheel[0] + 0.45 * L * d[0] + 0.04, wheel[1] + 0.45 * L * d[1] - 0.015)
    arrow(ax, start, (start[0] - 0.11 * d[0], start[1] - 0.11 * d[1]), GREEN,
          "+leg force F: extends\n(leg length, leg rate +)", (0.09, 0.1))
    arrow(ax, (0.3, 0.03), (0.52, 0.03), GREEN, "+x, +speed", (0.34, -0.03))
    ax.text(-0.39, 0.74, "side view from the right\n(+y into the page: + turns clockwise)",
            fontsize=9)


def top_view(ax):
    w, s = 0.24, 0.07
    head(ax, (0.0, 0.0), 0.0, w=0.22, h=0.38)
    for y, dx, name in ((w, s, "left"), (-w, -s, "right")):
        ax.add_patch(Polygon([(dx - 0.09, y - 0.02), (dx + 0.09, y - 0.02),
                              (dx + 0.09, y + 0.02), (dx - 0.09, y + 0.02)],
                             closed=True, fc="#eeeeee", ec=GREY))
        ax.text(dx + 0.11, y, f"{name} wheel", fontsize=8, va="center", color=GREY)
    arrow(ax, (0.0, 0.0), (0.3, 0.0), GREEN, "+x", (0.31, -0.03))
    arrow(ax, (0.0, 0.0), (0.0, 0.16), GREEN, "+y (left)", (0.02, 0.15))
    turn(ax, (0.0, 0.0), 0.12, -60, 60, BLUE, "+yaw, +yaw_rate:\nturns left", (0.13, 0.11),
         clockwise=False)
    ax.text(-0.46, -0.36, "+split = pendulum_right - pendulum_left:\nthe right wheel behind "
            "the left\n+dtau (wheel_torque_delta): right +, left -", fontsize=8, color=BLUE)
    ax.text(-0.46, 0.38, "top view", fontsize=9)


def front_view(ax):
    roll, half = 0.15, 0.24
    centre = (0.0, 0.45)
    head(ax, centre, -roll, w=0.42, h=0.1)
    for side, y in (("left", half), ("right", -half)):
        sx = -y  # looking back at the robot: its left (+y) on the right of the page
        hip = (centre[0] - sx * math.cos(roll), centre[1] - sx * math.sin(roll))
        ax.plot([hip[0], hip[0]], [hip[1] - 0.05, 0.09], color=GREY, lw=4)
        ax.add_patch(Polygon([(hip[0] - 0.03, 0.0), (hip[0] + 0.03, 0.0),
                              (hip[0] + 0.03, 0.18), (hip[0] - 0.03, 0.18)], closed=True,
                             fc="#eeeeee", ec=GREY))
        ax.text(hip[0] - 0.05, -0.05, side, fontsize=8, color=GREY)
    ax.plot([-0.45, 0.45], [0, 0], color="k", lw=1)
    turn(ax, centre, 0.26, -25, 25, BLUE, "+roll: the left side up", (0.08, 0.8),
         clockwise=False)
    ax.text(-0.5, 0.9, "front view (looking back at the robot)", fontsize=9)


def main() -> Path:
    fig, axes = plt.subplots(1, 3, figsize=(13.5, 4.4))
    for draw, ax in zip((side_view, top_view, front_view), axes, strict=True):
        draw(ax)
        ax.set_aspect("equal")
        ax.axis("off")
    axes[0].set_xlim(-0.42, 0.66)
    axes[0].set_ylim(-0.06, 0.82)
    axes[1].set_xlim(-0.5, 0.5)
    axes[1].set_ylim(-0.45, 0.45)
    axes[2].set_xlim(-0.55, 0.55)
    axes[2].set_ylim(-0.1, 0.98)
    fig.tight_layout()
    OUT.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(OUT, dpi=110)
    return OUT


if __name__ == "__main__":
    print(main())
