"""The wheels' contacts at every plant step, where an impact is seen (it lasts 4-8 ms, a
sample or two of the 200 Hz log), and the obstacle metrics made from them.

:class:`ContactRecorder` is a simulator monitor: after each step (the plant's, 1 kHz) it
reads the plant's contact results and keeps, per wheel, whether it touches a terrain block
and how (its top: the contact normal within 25 deg of vertical; else an edge or a face),
and the slip speed at each of its contacts (the contact's tangential relative speed: the
true rim speed against the true ground speed there). :func:`obstacle_metrics` reduces them:

* ``impacts``: onsets of a wheel's contact with a block's edge or face from none (a top
  contact is not an impact: it is where a hop lands; rolling off a top over its edge is not
  one either), its bounces within ``DEBOUNCE_S`` of the contact one impact, both wheels
  counted;
* ``first_impact_s``, ``last_impact_s``: when the first and the last began (None: none);
* ``max_slip_mps``: the largest slip of either wheel on anything;
* ``slip_after_impacts_mps``: the largest slip from 0.5 s after the last impact (or from
  0.5 s, with no impact) to the end;
* ``crossed`` (a ``step`` terrain only): both wheels on the step's top together for at
  least 0.5 s;
* ``safe_stop`` (a ``step`` terrain only): still balancing (no fall, no safe mode), at most
  two impacts, ``slip_after_impacts_mps`` under 0.1 m/s, and never on the top (in front of
  the step).

It runs only when the terrain has blocks (a Python call each step: the flat runs pay
nothing). The monitor reads the plant's cached outputs and changes no state, so the logs are
the same with or without it.
"""

from __future__ import annotations

import math

import numpy as np

#: A contact whose normal is within this of vertical is on a block's top, not its edge.
TOP_NORMAL_COS = math.cos(math.radians(25.0))
CROSSED_S = 0.5  # both wheels on the top this long
SETTLE_S = 0.5  # slip measured from this long after the last impact
SAFE_SLIP_MPS = 0.1
MAX_SAFE_IMPACTS = 2
DEBOUNCE_S = 0.02  # an impact lasts 4-8 ms; its bounces come within a few ms
SIDES = ("left", "right")


class ContactRecorder:
    """Per plant step: time, per wheel (left, right) block contact 0 none / 1 edge or face /
    2 top, and the largest slip speed at the wheel's contacts (0 in the air)."""

    def __init__(self, plant, plant_context, handles):
        self.plant, self.plant_context = plant, plant_context
        self._wheel = {int(handles.leg(side).wheel_link.index()): k
                       for k, side in enumerate(SIDES)}
        self._blocks = {gid.get_value() for gid in handles.terrain_geometry_ids[1:]}
        self.clear()

    def clear(self) -> None:
        self.times: list[float] = []
        self.touch: list[tuple[int, int]] = []
        self.slip: list[float] = []

    def monitor(self, context):
        results = self.plant.get_contact_results_output_port().Eval(self.plant_context)
        touch, slip = [0, 0], 0.0
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            k = self._wheel.get(int(info.bodyA_index()),
                                self._wheel.get(int(info.bodyB_index())))
            if k is None:
                continue
            slip = max(slip, info.slip_speed())
            pair = info.point_pair()
            if pair.id_A.get_value() in self._blocks or pair.id_B.get_value() in self._blocks:
                top = abs(pair.nhat_BA_W[2]) >= TOP_NORMAL_COS
                touch[k] = max(touch[k], 2 if top else 1)
        self.times.append(context.get_time())
        self.touch.append(tuple(touch))
        self.slip.append(slip)

    def arrays(self):
        """(times, touch as an (n, 2) int array, slip): the steps recorded so far."""
        return (np.asarray(self.times, dtype=float),
                np.asarray(self.touch, dtype=int).reshape(-1, 2),
                np.asarray(self.slip, dtype=float))


def _longest_run(times, mask) -> float:
    """The longest time span over which ``mask`` holds at consecutive steps."""
    best, start = 0.0, None
    for t, m in zip(times, mask, strict=True):
        if m and start is None:
            start = t
        elif not m and start is not None:
            start = None
        if start is not None:
            best = max(best, t - start)
    return best


def obstacle_metrics(recorder: ContactRecorder | None, terrain, *, fell: bool,
                     safe_mode: bool) -> dict:
    """The obstacle metrics (module docstring) of a run; all None without a recorder."""
    keys = ("impacts", "first_impact_s", "last_impact_s", "max_slip_mps",
            "slip_after_impacts_mps", "crossed", "safe_stop")
    if recorder is None:
        return dict.fromkeys(keys)
    times, touch, slip = recorder.arrays()
    onsets = []
    for k in range(2):
        # from no block contact onto an edge or face (rolling off a top onto its edge is
        # not an impact), and a bounce within DEBOUNCE_S of the last contact is the same one
        last_contact = -math.inf
        for i in range(len(times)):
            now, before = touch[i, k], touch[i - 1, k] if i else 0
            if now == 1 and before == 0 and times[i] - last_contact > DEBOUNCE_S:
                onsets.append(float(times[i]))
            if now:
                last_contact = times[i]
    onsets.sort()
    last = onsets[-1] if onsets else 0.0
    after = slip[times >= last + SETTLE_S]
    out = dict(impacts=len(onsets), first_impact_s=onsets[0] if onsets else None,
               last_impact_s=onsets[-1] if onsets else None,
               max_slip_mps=float(slip.max()) if slip.size else 0.0,
               slip_after_impacts_mps=float(after.max()) if after.size else None,
               crossed=None, safe_stop=None)
    if terrain.kind == "step":
        on_top = (touch == 2).all(axis=1)
        out["crossed"] = bool(_longest_run(times, on_top) >= CROSSED_S - 1e-9)
        ever_on_top = bool((touch == 2).any())
        out["safe_stop"] = bool(
            not fell and not safe_mode and len(onsets) <= MAX_SAFE_IMPACTS
            and out["slip_after_impacts_mps"] is not None
            and out["slip_after_impacts_mps"] < SAFE_SLIP_MPS and not ever_on_top)
    return out
