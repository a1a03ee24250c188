"""Stability margins of the sagittal balance loop, broken at the plant input.

The loop is the design model in the diagram's pipeline (:func:`delayed_design_loop`: the
estimate holds the plant state one tick, the controller's held torque another), sampled at
1 ms. Broken at the plant input, ``y = G(z) u`` maps the torque injected into the plant to the
torque the controller returns; closing is ``u = y``, so the loop transfer in the usual
negative-feedback form is ``L = -G`` (2x2).

Per channel (loop at a time, the other channel closed):

* gain margins: the interval [k_lo, k_hi] of gains on that channel for which the loop stays
  stable (the plant is open-loop unstable, so there is a lower, gain-reduction margin too);
  found at the phase crossovers of the frequency response and checked by eigenvalues;
* phase margin: the smallest |phase| at a gain crossover (|L| = 1);
* delay margin: the smallest added delay that brings a gain crossover to -180 deg,
  ``(angle(L) + pi) mod 2 pi / w`` (seconds, and in controller ticks).

Multivariable: the balanced disk margin ``alpha = 1 / max_w sigma_max(S - I / 2)``,
``S = (I + L)^-1`` (Seiler, Packard, Gahinet 2020), for an unstructured perturbation at both
inputs at once: a lower bound of the simultaneous (diagonal) disk margin. Its gain range
``[(1 - a/2) / (1 + a/2), (1 + a/2) / (1 - a/2)]``, phase ``2 atan(a / 2)``. And the
simultaneous delay margin: the smallest whole number of extra sensor ticks (a delay on the
estimate of every state, as the config's ``sensors.delay_s`` puts it) that destabilises.

Measured on the 3D diagram: :func:`diablo_drake.analysis.delay_margin.measured_delay_margin`
bisects ``sensors.delay_s`` there (a simulation, so it lives apart from this linear maths).
"""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np

from diablo_drake.analysis.neutral import neutral_directions
from diablo_drake.control import design
from diablo_drake.params import DiabloParams

FREQ_POINTS = 20000  # log grid up to Nyquist; crossings are refined by bisection after
FREQ_MIN_RAD_S = 1e-3  # below the slowest closed-loop mode (0.5 rad/s)
MAX_EXTRA_TICKS = 200  # search bound of the simultaneous delay margin (0.2 s)
#: "Held": not fallen and |pitch| within the design's pitch bound (params.BalanceDesign, Q):
#: past the linear delay margin the head limit-cycles against the torque limits long
#: before the robot falls, so "did not fall" alone overstates the margin.
PITCH_BOUND_RAD = 0.05


def delayed_design_loop(result) -> np.ndarray:
    """The design closed loop in the diagram's pipeline: the estimate holds the plant's
    state one tick, the controller's held output another (u_k = -K X_{k-2}), and the
    integrals run in the controller by forward Euler on the held estimate.

    State [s (6), estimate (6), integrals (2), held torque (2)].
    """
    Ad6, Bd6, K, dt = result.Ad[:6, :6], result.Bd[:6], result.K, result.dt_s
    A = np.zeros((16, 16))
    A[0:6, 0:6], A[0:6, 14:16] = Ad6, Bd6
    A[6:12, 0:6] = np.eye(6)
    A[12:14, 12:14] = np.eye(2)
    A[12, 6] = A[13, 8] = dt  # int(gamma), int(x) of the held estimate
    A[14:16, 6:12], A[14:16, 12:14] = -K[:, :6], -K[:, 6:]
    return A


@dc.dataclass
class Loop:
    """Discrete state space of G (u_in -> returned torque), L = -G; period dt."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    dt: float

    def closed(self, gains=None) -> np.ndarray:
        """Closed-loop matrix with u_in = diag(gains) y (default: every gain 1)."""
        gains = np.ones(self.B.shape[1]) if gains is None else gains
        return self.A + self.B @ np.diag(np.asarray(gains, dtype=complex)) @ self.C

    def response(self, w: np.ndarray) -> np.ndarray:
        """L(e^{j w dt}), shape (len(w), m, m) for m channels."""
        n, m = self.A.shape[0], self.B.shape[1]
        out = np.empty((len(w), m, m), dtype=complex)
        for k, wk in enumerate(w):
            zI = np.exp(1j * wk * self.dt) * np.eye(n)
            out[k] = -self.C @ np.linalg.solve(zI - self.A, self.B)
        return out


def balance_loop(result: design.BalanceDesignResult, extra_ticks: int = 0) -> Loop:
    """The delayed design loop broken at the plant input, with ``extra_ticks`` more ticks
    of delay on the estimate (a sensor delay)."""
    Acl = delayed_design_loop(result)
    n = Acl.shape[0]
    A = Acl.copy()
    A[0:6, 14:16] = 0.0  # cut the held torque -> plant path
    B = np.zeros((n, 2))
    B[0:6] = result.Bd[:6]
    C = np.zeros((2, n))
    C[:, 14:16] = np.eye(2)
    if extra_ticks:
        A, B, C = _delay_estimate(A, B, C, extra_ticks)
    return Loop(A, B, C, result.dt_s)


def _delay_estimate(A, B, C, ticks: int):
    """Insert a chain of ``ticks`` 6-state registers between the plant and the estimate."""
    n = A.shape[0]
    m = n + 6 * ticks
    A2 = np.zeros((m, m))
    A2[:n, :n] = A
    A2[6:12, 0:6] = 0.0  # the estimate now reads the last register
    A2[n:n + 6, 0:6] = np.eye(6)
    for k in range(1, ticks):
        A2[n + 6 * k:n + 6 * k + 6, n + 6 * (k - 1):n + 6 * k] = np.eye(6)
    A2[6:12, m - 6:m] = np.eye(6)
    B2 = np.vstack([B, np.zeros((6 * ticks, B.shape[1]))])
    C2 = np.hstack([C, np.zeros((C.shape[0], 6 * ticks))])
    return A2, B2, C2


def spectral_radius(M: np.ndarray) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(M))))


def channel_loop(loop: Loop, i: int) -> Loop:
    """SISO loop of input i with the other channels closed (as a 1x1 Loop)."""
    A = loop.A
    for j in range(loop.B.shape[1]):
        if j != i:
            A = A + np.outer(loop.B[:, j], loop.C[j])
    return Loop(A, loop.B[:, [i]], loop.C[[i]], loop.dt)


def siso_response(loop: Loop, w) -> np.ndarray:
    n = loop.A.shape[0]
    w = np.atleast_1d(w)
    return np.array([-(loop.C @ np.linalg.solve(np.exp(1j * wk * loop.dt) * np.eye(n) - loop.A,
                                                loop.B))[0, 0] for wk in w])


def _grid(dt: float) -> np.ndarray:
    return np.logspace(math.log10(FREQ_MIN_RAD_S), math.log10(math.pi / dt), FREQ_POINTS)


def _refine(fun, a: float, b: float, steps: int = 60) -> float:
    """Root of fun between a and b (sign change), by bisection."""
    fa = fun(a)
    for _ in range(steps):
        m = 0.5 * (a + b)
        fm = fun(m)
        if (fm > 0) == (fa > 0):
            a, fa = m, fm
        else:
            b = m
    return 0.5 * (a + b)


@dc.dataclass
class ChannelMargins:
    name: str
    gain_margin: tuple[float, float]  # stable for gains in (lo, hi); lo < 1 < hi
    phase_margin_deg: float
    delay_margin_s: float
    crossover_rad_s: float  # the gain crossover that sets the delay margin
    phase_crossovers_rad_s: list[float]
    gain_crossovers_rad_s: list[float]

    def as_dict(self) -> dict:
        d = dc.asdict(self)
        d["gain_margin"] = list(self.gain_margin)
        d["gain_margin_db"] = [20 * math.log10(g) if 0 < g < math.inf else None
                               for g in self.gain_margin]
        return d


def siso_margins(loop: Loop, name: str = "") -> ChannelMargins:
    """Gain, phase and delay margins of a SISO loop (L = -G), from its frequency response."""
    w = _grid(loop.dt)
    Lw = siso_response(loop, w)
    phase_x, gain_x = [], []
    for k in range(len(w) - 1):
        if np.sign(Lw[k].imag) != np.sign(Lw[k + 1].imag):
            wc = _refine(lambda x: siso_response(loop, x)[0].imag, w[k], w[k + 1])
            phase_x.append(wc)
        if np.sign(abs(Lw[k]) - 1) != np.sign(abs(Lw[k + 1]) - 1):
            wc = _refine(lambda x: abs(siso_response(loop, x)[0]) - 1.0, w[k], w[k + 1])
            gain_x.append(wc)
    # candidate critical gains: 1 + k L = 0 at a real negative L
    crit = []
    for wc in phase_x:
        Lc = siso_response(loop, wc)[0]
        if Lc.real < 0:
            crit.append(-1.0 / Lc.real)
    # DC and the Nyquist frequency: L is real at both (a real pole crossing +1 or -1; at the
    # actuators of the 3D loop the hips' lower gain margins are at DC)
    for w_real in (0.0, math.pi / loop.dt):
        try:  # an integrator in the open loop: no finite L at DC, nothing crosses there
            with np.errstate(all="ignore"):
                L_real = siso_response(loop, w_real)[0]
        except np.linalg.LinAlgError:
            continue
        if np.isfinite(L_real.real) and L_real.real < 0:
            crit.append(-1.0 / L_real.real)
    lo = max([k for k in crit if k < 1.0], default=0.0)
    hi = min([k for k in crit if k > 1.0], default=math.inf)
    pm, dm, wdm = math.inf, math.inf, math.nan
    for wc in gain_x:
        ang = float(np.angle(siso_response(loop, wc)[0]))
        pm = min(pm, abs(math.degrees(math.pi - abs(ang))))
        lag = (ang + math.pi) % (2 * math.pi)  # extra phase lag that reaches -180 deg
        if lag / wc < dm:
            dm, wdm = lag / wc, wc
    return ChannelMargins(name, (lo, hi), pm, dm, wdm, phase_x, gain_x)


def gain_interval_by_eigenvalues(loop: Loop, i: int, lo: float, hi: float,
                                 eps: float = 1e-3) -> tuple[bool, bool, bool]:
    """(stable at 1, stable just inside both ends, unstable just outside) for channel i."""
    def stable(k):
        g = [1.0] * loop.B.shape[1]
        g[i] = k
        return spectral_radius(loop.closed(g)) < 1.0

    inside = stable(lo * (1 + eps) if lo > 0 else eps) and (hi == math.inf
                                                              or stable(hi * (1 - eps)))
    outside = (lo == 0.0 or not stable(lo * (1 - eps))) and (hi == math.inf
                                                              or not stable(hi * (1 + eps)))
    return stable(1.0), inside, outside


@dc.dataclass
class DiskMargin:
    alpha: float
    gain_range: tuple[float, float]
    phase_deg: float
    frequency_rad_s: float


def disk_margin(loop: Loop, w: np.ndarray | None = None) -> DiskMargin:
    """Balanced (skew 0) disk margin of the MIMO loop, unstructured: 1 / max sigma(S - I/2)."""
    w = _grid(loop.dt) if w is None else w
    Lw = loop.response(w)
    eye = np.eye(loop.B.shape[1])
    worst, w_worst = 0.0, math.nan
    for k in range(len(w)):
        S = np.linalg.inv(eye + Lw[k])
        s = float(np.linalg.svd(S - 0.5 * eye, compute_uv=False)[0])
        if s > worst:
            worst, w_worst = s, w[k]
    return _disk(1.0 / worst, w_worst)


def siso_disk_margin(loop: Loop) -> DiskMargin:
    w = _grid(loop.dt)
    Lw = siso_response(loop, w)
    s = np.abs(1.0 / (1.0 + Lw) - 0.5)
    k = int(np.argmax(s))
    return _disk(1.0 / s[k], w[k])


def _disk(alpha: float, w: float) -> DiskMargin:
    gain = ((1 - alpha / 2) / (1 + alpha / 2), (1 + alpha / 2) / (1 - alpha / 2)
            if alpha < 2 else math.inf)
    return DiskMargin(alpha, gain, math.degrees(2 * math.atan(alpha / 2)), w)


def simultaneous_delay_ticks(result: design.BalanceDesignResult,
                             max_ticks: int = MAX_EXTRA_TICKS) -> int:
    """Largest number of extra sensor ticks the design loop stays stable with."""
    for n in range(1, max_ticks + 1):
        loop = balance_loop(result, n)
        if spectral_radius(loop.closed()) >= 1.0:
            return n - 1
    return max_ticks


@dc.dataclass
class MarginReport:
    leg_length_m: float
    dt_s: float
    channels: list[ChannelMargins]
    channel_disks: list[DiskMargin]
    disk: DiskMargin
    delay_ticks: int  # simultaneous, whole ticks on top of the 2-tick pipeline

    def as_dict(self) -> dict:
        return {
            "leg_length_m": self.leg_length_m,
            "model": "2D design model, ZOH 1 ms, two-tick pipeline (delayed_design_loop), "
                     "loop broken at the plant input",
            "channels": {c.name: dict(c.as_dict(), disk_alpha=d.alpha,
                                      disk_gain_range=list(d.gain_range),
                                      disk_phase_deg=d.phase_deg)
                         for c, d in zip(self.channels, self.channel_disks, strict=True)},
            "disk_margin": {"alpha": self.disk.alpha, "gain_range": list(self.disk.gain_range),
                            "phase_deg": self.disk.phase_deg,
                            "frequency_rad_s": self.disk.frequency_rad_s,
                            "kind": "unstructured (both inputs at once), balanced skew 0"},
            "simultaneous_delay_margin_ticks": self.delay_ticks,
            "simultaneous_delay_margin_s": self.delay_ticks * self.dt_s,
        }


def design_margins(leg_length_m: float, params: DiabloParams | None = None,
                   pitch_rad: float = 0.0) -> MarginReport:
    result = design.design_balance(leg_length_m, params or DiabloParams(), pitch_rad=pitch_rad)
    loop = balance_loop(result)
    names = design.INPUT_NAMES
    siso = [channel_loop(loop, i) for i in range(2)]
    return MarginReport(
        leg_length_m, result.dt_s,
        [siso_margins(s, names[i]) for i, s in enumerate(siso)],
        [siso_disk_margin(s) for s in siso],
        disk_margin(loop), simultaneous_delay_ticks(result))


def format_margins(m: dict) -> str:
    lines = [f"Margins at the plant input ({m['model']}):"]
    for name, c in m["channels"].items():
        lo, hi = c["gain_margin"]
        lines.append(f"  {name:6s} gain x[{lo:.3f}, {hi:.3f}]  phase {c['phase_margin_deg']:.1f} "
                     f"deg  delay {c['delay_margin_s'] * 1e3:.2f} ms at "
                     f"{c['crossover_rad_s']:.1f} rad/s  disk alpha {c['disk_alpha']:.3f}")
    d = m["disk_margin"]
    lines.append(f"  both   disk alpha {d['alpha']:.3f}: gain x[{d['gain_range'][0]:.3f}, "
                 f"{d['gain_range'][1]:.3f}], phase +-{d['phase_deg']:.1f} deg (unstructured)")
    lines.append(f"  simultaneous sensor delay the design loop survives: "
                 f"{m['simultaneous_delay_margin_ticks']} extra ticks "
                 f"({m['simultaneous_delay_margin_s'] * 1e3:.0f} ms)")
    if m.get("measured_delay_s") is not None:
        lines.append(f"  3D diagram (balance, noise on, 3 s): does not fall up to a sensor delay "
                     f"of {m['measured_delay_s'] * 1e3:.1f} ms; keeps |pitch| <= "
                     f"{PITCH_BOUND_RAD} rad up to {m['measured_delay_held_s'] * 1e3:.1f} ms")
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------
# The same margins on the whole 3D diagram
# --------------------------------------------------------------------------------------------
def broken_loop(Phi: np.ndarray, B: np.ndarray, C: np.ndarray, neutral_vectors: list,
                dt: float) -> Loop:
    """The closed loop ``Phi`` broken where ``B`` injects and ``C`` reads (``Phi = A + B C``
    with ``A`` the loop cut there), the neutral directions deflated: they hold nothing the
    loop reads and are fixed by Phi, so in the basis [neutral, rest] A is block triangular
    with C zero on the neutral block, and the loop transfer is exactly that of the rest
    (what the eigenvalue checks need: the neutral |lambda| = 1 stay out)."""
    n = Phi.shape[0]
    A = Phi - B @ C
    N = np.column_stack(neutral_vectors)
    Q, _ = np.linalg.qr(np.column_stack([N, np.eye(n)]))
    Qp = Q[:, N.shape[1]:n]
    return Loop(Qp.T @ A @ Qp, Qp.T @ B, C @ Qp, dt)


def diagram_loop(built, lin, at: str = "balance.out") -> Loop:
    """The whole diagram's one-tick map (``closed_loop.linearize_closed_loop``) broken where
    a controller's held output (``at``, a state group; default the balance controller's
    held torque [tau_H, tau_w], where it enters the mixer: the 2D design's plant input, so
    the margins compare one to one) is read. Everything else stays closed: the other
    controllers, the mixer's VMC map, motors, the 3D plant, sensors and estimator.

    ``A`` is Phi with the held output's columns cut, ``B`` those columns, ``C`` picks the
    held output (closing ``u = y`` gives Phi back); the neutral directions
    (``neutral.neutral_directions``: positions, heading, rollers, offsets) are deflated
    (:func:`broken_loop`)."""
    y = lin.slices[at]
    n = len(lin.x_star)
    B = lin.Phi[:, y].copy()
    C = np.zeros((B.shape[1], n))
    C[:, y] = np.eye(B.shape[1])
    return broken_loop(lin.Phi, B, C, [m.vector for m in neutral_directions(built, lin)],
                       lin.dt_s)


def loop_margins(loop: Loop, names: list[str], model: str) -> dict:
    """Loop-at-a-time and disk margins of a broken loop, JSON-ready, with the eigenvalue
    check of each gain interval; ``names`` its channels, ``model`` what it is."""
    channels = {}
    for i, name in enumerate(names):
        siso = channel_loop(loop, i)
        c, d = siso_margins(siso, name), siso_disk_margin(siso)
        nominal, inside, outside = gain_interval_by_eigenvalues(loop, i, *c.gain_margin)
        channels[name] = dict(c.as_dict(), disk_alpha=d.alpha,
                              disk_gain_range=list(d.gain_range),
                              disk_phase_deg=d.phase_deg,
                              eigenvalue_check=bool(nominal and inside and outside))
    d = disk_margin(loop)
    return {
        "model": model,
        "channels": channels,
        "disk_margin": {"alpha": d.alpha, "gain_range": list(d.gain_range),
                        "phase_deg": d.phase_deg, "frequency_rad_s": d.frequency_rad_s,
                        "kind": "unstructured (all inputs at once), balanced skew 0"
                        if len(names) > 2 else
                        "unstructured (both inputs at once), balanced skew 0"},
    }


def diagram_margins(built, lin, at: str = "balance.out") -> dict:
    """:func:`loop_margins` of :func:`diagram_loop` at a held output (default the balance
    torque, its channels named ``tau_H``, ``tau_w``)."""
    loop = diagram_loop(built, lin, at)
    fields = [name.removeprefix(f"{at}.") for name in lin.state_names[lin.slices[at]]]
    if at == "balance.out":
        return loop_margins(loop, list(design.INPUT_NAMES),
                            "3D diagram linearised at standing (analyze --model 3d), broken at "
                            "the balance torque [tau_H, tau_w] into the mixer")
    return loop_margins(loop, fields, f"3D diagram linearised at standing, broken at {at} "
                                      f"[{', '.join(fields)}]")
