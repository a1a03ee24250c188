"""The M1502D's heating: copper loss into a two-node thermal network, per motor.

**The loss.** The current is ``I = tau / Kt`` (``Kt = 17 N m / 15.5 A``, the envelope's torque
constant, ``hardware/motor.py``) and the copper loss ``P = R I^2``. Iron and friction losses
(speed-dependent) are left out: the table's no-load bus current, 0.18 A at 24 V, puts them at
4.3 W per motor at 220 rpm, against 100 W of copper at the rated point.

**The resistance** (``resistance_ohm``; null: derived). The table implies two figures:
24 V / 15.5 A = 1.55 ohm (the stall current at the rated voltage) and ``Kt Ke / slope`` =
1.31 ohm (``Ke`` = 24 V over the no-load 23.04 rad/s, ``slope`` the envelope's 0.873 N m per
rad/s through the rated point). We take ``Kt Ke / slope`` of the envelope in use: it is the
winding the simulated torque-speed line implies (at 115 rpm and 24 V the back-EMF leaves
24 - 1.042 x 12.04 = 11.5 V, which drives 11.5 / 1.31 = 8.8 A, the current the rated
9.6 N m needs), and for ``envelope: linear`` it gives the other reading, 1.55 ohm. Copper's
+0.39 %/K is left out: the resistance is the one of the envelope, held constant. The
temperatures do not depend on it at all (the calibration below fixes R x R_th), only the
energy does.

**The rated current** heating the winding is the phase current at the rated torque,
``9.6 / Kt = 8.75 A``, not the table's 12 A: that is a bus current (the driver's input at
24 V), the figure the mean bus current of a run is held against.

**The network**, per motor, as rises above the ambient ``T_a`` (``world.ambient_c``)::

    C_w dT_w/dt = P - (T_w - T_h) / R_wh              (winding: copper and stator teeth)
    C_h dT_h/dt = (T_w - T_h) / R_wh - (T_h - T_a) / R_ha     (housing: rotor, shell, shaft)

**Calibration** from the rated point: the rated torque held continuously settles at the
limit at the rating's ambient (what "rated" means), so ``R_wh + R_ha = (limit_c -
rating_ambient_c) / (R I_rated^2)`` = 95 K / 100 W = 0.95 K/W with the defaults.
``winding_share`` of it lies between winding and housing, and the time constants are
``R_wh C_w`` and ``R_ha C_h``. Our choices [est], for a 2.6 kg outer-rotor direct-drive
motor (no datasheet gives them):

* ``limit_c`` 120 C: class B insulation (130 C) less a 10 K hot-spot allowance for a
  winding whose temperature is not measured.
* ``rating_ambient_c`` 25 C: the ambient small servo and hub-motor datasheets rate at
  (industrial IEC ratings use 40 C; the figure ``docs/img/thermal_sensitivity.png`` runs
  25-40 C, and the 34 C rows depend on it most).
* ``winding_time_constant_s`` 60 s and ``housing_time_constant_s`` 900 s: the heat
  capacities of the masses (2.6 kg at about 480 J/(kg K), steel, copper and aluminium:
  1250 J/K, of which winding and teeth about 15 %, 190 J/K) on the calibrated 0.95 K/W split
  30 / 70 (``winding_share`` 0.3; the housing's film to still air dominates a motor with no
  heat sink): 0.28 K/W x 190 J/K = 54 s and 0.66 K/W x 1060 J/K = 700 s, rounded up (the
  legs' aluminium links add mass to the housing node).

**Derating** (``derate``, default off): the envelope is scaled by 1 up to
``limit_c - derate_margin_c``, falling linearly to ``derate_floor`` at the limit and held
there beyond (0.5: a 8.5 N m ceiling, under the rated torque, so the winding cools). With it
on the station carries a :class:`MotorThermal` system updated every ``update_period_s``;
without it the temperatures are computed after the run from the logged torques
(:func:`winding_temperatures`), so every existing trajectory is unchanged.
"""

# No `from __future__ import annotations`: the config loader reads the real types.

import dataclasses as dc
import math

import numpy as np

from diablo_drake.fields import sibling, spec

#: The paper's operating ambient range of the M1502D (Table II): -15 to 45 C.
OPERATING_AMBIENT_C = (-15.0, 45.0)
#: Where the motor's temperature rows start: the rating's ambient (``world.ambient_c``'s
#: default; a real robot starts cold).
DEFAULT_AMBIENT_C = 25.0


@dc.dataclass
class ThermalConfig:
    """The motors' thermal network and derating (``robot.motor.thermal``); the module
    docstring gives each figure's reasoning."""

    derate: bool = False  # scale the envelope down near the limit (the supervisor reports it)
    limit_c: float = spec(120.0, lo=50.0, hi=250.0, unit="C",
                          note="winding limit: class B less 10 K")
    rating_ambient_c: float = spec(25.0, lo=OPERATING_AMBIENT_C[0], hi=OPERATING_AMBIENT_C[1],
                                   unit="C", note="the rated point's ambient")
    winding_time_constant_s: float = spec(60.0, lo=1.0, hi=1e4)  # R_wh C_w
    housing_time_constant_s: float = spec(900.0, lo=sibling("winding_time_constant_s"),
                                          hi=1e5)  # R_ha C_h
    winding_share: float = spec(0.3, lo=0.0, hi=1.0, lo_open=True, hi_open=True,
                                note="of the thermal resistance, winding to housing")
    resistance_ohm: float | None = spec(None, lo=0.01, hi=100.0, unit="ohm",
                                        note="null: Kt Ke / slope of the envelope (1.31)")
    derate_margin_c: float = spec(10.0, lo=0.0, hi=100.0, lo_open=True, unit="K",
                                  note="derating starts this far below the limit")
    derate_floor: float = spec(0.5, lo=0.0, hi=1.0, note="the envelope's scale at the limit")
    # With derate on, how often the in-loop network steps: the winding's 60 s time constant
    # is 6000 of these periods, so the discrete update is exact (ZOH) to far below 1 mK.
    update_period_s: float = spec(0.01, lo=1e-4, hi=1.0)

    def check_rules(self, prefix: str) -> str | None:
        if self.rating_ambient_c >= self.limit_c:
            return (f"{prefix}rating_ambient_c={self.rating_ambient_c:g}: must be below "
                    f"limit_c={self.limit_c:g}")
        return None


def motor_constants(motor) -> tuple[float, float]:
    """(torque constant N m/A, winding resistance ohm) of a ``params.Motor``: ``Kt`` from
    the stall point and ``R`` the thermal config's, else ``Kt Ke / slope`` of its envelope
    (``Ke`` the rated voltage over the no-load speed at it)."""
    kt = motor.stall_torque_nm / motor.stall_current_a
    if motor.thermal.resistance_ohm is not None:
        return kt, float(motor.thermal.resistance_ohm)
    rpm = 2.0 * math.pi / 60.0
    no_load = motor.no_load_speed_rpm * rpm  # at the rated voltage
    if motor.envelope == "linear":
        slope = motor.stall_torque_nm / no_load
    else:
        slope = motor.rated_torque_nm / ((motor.no_load_speed_rpm - motor.rated_speed_rpm)
                                         * rpm)
    ke = motor.rated_voltage_v / no_load
    return kt, kt * ke / slope


@dc.dataclass(frozen=True)
class ThermalNetwork:
    """One motor's two-node network (module docstring), in rises above the ambient."""

    torque_constant_nm_per_a: float
    resistance_ohm: float
    r_winding_k_per_w: float  # winding to housing
    r_housing_k_per_w: float  # housing to ambient
    c_winding_j_per_k: float
    c_housing_j_per_k: float
    limit_c: float
    rated_torque_nm: float

    @classmethod
    def from_motor(cls, motor) -> "ThermalNetwork":
        """Calibrated on ``motor``'s rated point (a ``params.Motor``, its ``thermal``)."""
        th = motor.thermal
        kt, resistance = motor_constants(motor)
        rated_loss = resistance * (motor.rated_torque_nm / kt) ** 2
        total = (th.limit_c - th.rating_ambient_c) / rated_loss
        r_w, r_h = th.winding_share * total, (1.0 - th.winding_share) * total
        return cls(kt, resistance, r_w, r_h, th.winding_time_constant_s / r_w,
                   th.housing_time_constant_s / r_h, th.limit_c, motor.rated_torque_nm)

    # -- the linear system x' = A x + B P, x = [winding, housing] rises (K), P (W) ----------
    @property
    def A(self) -> np.ndarray:
        g_w, g_h = 1.0 / self.r_winding_k_per_w, 1.0 / self.r_housing_k_per_w
        return np.array([[-g_w / self.c_winding_j_per_k, g_w / self.c_winding_j_per_k],
                         [g_w / self.c_housing_j_per_k, -(g_w + g_h) / self.c_housing_j_per_k]])

    @property
    def B(self) -> np.ndarray:
        return np.array([1.0 / self.c_winding_j_per_k, 0.0])

    @property
    def total_resistance_k_per_w(self) -> float:
        return self.r_winding_k_per_w + self.r_housing_k_per_w

    def copper_loss_w(self, torque):
        """``R (tau / Kt)^2`` (W), elementwise."""
        return self.resistance_ohm * (np.asarray(torque, float)
                                      / self.torque_constant_nm_per_a) ** 2

    def steady_rise_k(self, power_w: float) -> np.ndarray:
        """[winding, housing] rise (K) with ``power_w`` held: ``-A^-1 B P``."""
        return np.array([self.total_resistance_k_per_w, self.r_housing_k_per_w]) * power_w

    def continuous_torque_nm(self, ambient_c: float) -> float:
        """The torque held indefinitely at ``ambient_c`` (settling at the limit); 0 at or
        above the limit."""
        room = self.limit_c - ambient_c
        if room <= 0.0:
            return 0.0
        current = math.sqrt(room / (self.resistance_ohm * self.total_resistance_k_per_w))
        return current * self.torque_constant_nm_per_a

    def _modes(self):
        """Eigenvalues (1/s, both real and negative: a passive RC network), the modal
        basis V (x = V z) and the input in modal coordinates."""
        lam, V = np.linalg.eig(self.A)
        lam, V = lam.real, V.real
        order = np.argsort(lam)
        lam, V = lam[order], V[:, order]
        return lam, V, np.linalg.solve(V, self.B)

    def time_constants_s(self) -> np.ndarray:
        """The network's two time constants (s), fast then slow: -1 / eigenvalues of A."""
        return -1.0 / self._modes()[0]

    def simulate(self, power_w, dt_s: float, x0=None) -> np.ndarray:
        """Rises (K) [winding, housing] at the ``n + 1`` instants ``0, dt, ..., n dt`` for the
        losses ``power_w`` (``(..., n)``, each held over its interval: exact zero-order
        hold), from ``x0`` (``(..., 2)``; default 0). Returns ``(..., 2, n + 1)``."""
        from scipy.signal import lfilter

        power = np.asarray(power_w, float)
        lam, V, b = self._modes()
        a = np.exp(lam * dt_s)
        gain = (a - 1.0) / lam * b  # ZOH input of each mode
        z0 = np.zeros(power.shape[:-1] + (2,)) if x0 is None else \
            np.linalg.solve(V, np.asarray(x0, float)[..., None])[..., 0]
        z = np.empty(power.shape[:-1] + (2, power.shape[-1] + 1))
        for i in range(2):  # z[k+1] = a z[k] + gain P[k], first-order and well conditioned
            z[..., i, 0] = z0[..., i]
            z[..., i, 1:] = lfilter([gain[i]], [1.0, -a[i]], power, axis=-1,
                                    zi=(a[i] * z0[..., i])[..., None])[0]
        return np.einsum("ij,...jk->...ik", V, z)

    def repeat(self, power_w, dt_s: float, duration_s: float, ambient_c: float,
               x0=None) -> dict:
        """The network alone on the duty cycle ``power_w`` (one motor's losses, ``(n,)``, at
        ``dt_s``) repeated for ``duration_s``, from ``x0`` (default: at the ambient).

        Exact and cheap: within a cycle the winding's rise is ``c(t) . s + f(t)``, ``s`` the
        modal state at the cycle's start (free response ``c``, forced ``f`` from rest, both
        computed once), and ``s`` steps from cycle to cycle by ``s' = e^(lam T) s + f_T``.
        Returns ``peak_winding_c``, ``time_to_limit_s`` (None: never within
        ``duration_s``), ``final_winding_c`` and ``cycles``."""
        power = np.asarray(power_w, float)
        n = power.shape[-1]
        period = n * dt_s
        lam, V, _ = self._modes()
        forced = self.simulate(power, dt_s)  # x, from rest, at 0 .. n dt
        f_modal = np.linalg.solve(V, forced)  # (2, n + 1)
        t = np.arange(n + 1) * dt_s
        free = np.exp(np.outer(lam, t))  # (2, n + 1)
        s = np.zeros(2) if x0 is None else np.linalg.solve(V, np.asarray(x0, float))
        cycles = int(math.ceil(duration_s / period - 1e-12))
        peak, crossing, winding = -math.inf, None, 0.0
        room = self.limit_c - ambient_c
        for k in range(cycles):
            z = free * s[:, None] + f_modal
            winding = V[0] @ z
            last = n if k < cycles - 1 else \
                int(round((duration_s - k * period) / dt_s))
            w = winding[:last + 1]
            peak = max(peak, float(np.max(w)))
            if crossing is None and np.any(w >= room):
                j = int(np.argmax(w >= room))
                crossing = k * period + _interpolate(t, winding, j, room)
            s = z[:, n]
        final = float(winding[min(last, n)]) if cycles else 0.0
        return {"peak_winding_c": ambient_c + peak, "time_to_limit_s": crossing,
                "final_winding_c": ambient_c + final, "cycles": cycles}

    def time_to_limit_s(self, power_w: float, ambient_c: float, x0=None) -> float | None:
        """When the winding reaches the limit with ``power_w`` held from ``x0`` (default:
        at the ambient), by bisection on the closed form; None when its steady state is at
        or under the limit (it would reach an equal limit only asymptotically)."""
        room = self.limit_c - ambient_c
        if self.steady_rise_k(power_w)[0] <= room:
            return None
        lam, V, b = self._modes()
        z_ss = -b * power_w / lam
        z0 = np.zeros(2) if x0 is None else np.linalg.solve(V, np.asarray(x0, float))
        if V[0] @ z0 >= room:
            return 0.0

        def rise(t):
            return float(V[0] @ (z_ss + (z0 - z_ss) * np.exp(lam * t)))

        lo, hi = 0.0, 1.0
        while rise(hi) < room:
            lo, hi = hi, 2.0 * hi
        for _ in range(100):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if rise(mid) < room else (lo, mid)
        return hi


def _interpolate(t, values, j, level) -> float:
    """Where ``values`` crosses ``level`` between samples j - 1 and j (linear)."""
    if j == 0:
        return float(t[0])
    v0, v1 = values[j - 1], values[j]
    return float(t[j - 1] + (t[j] - t[j - 1]) * (level - v0) / (v1 - v0))


def winding_temperatures(times, torque, motor, ambient_c: float) -> np.ndarray:
    """The six windings' temperatures (C, ``(6, N)``) at the log's ``times`` from its applied
    ``torque`` (``(6, N)``, ``ACTUATORS`` rows), each sample's loss held to the next sample,
    from the ambient at the first sample."""
    times = np.asarray(times, float)
    torque = np.asarray(torque, float)
    out = np.full(torque.shape, float(ambient_c))
    if times.size < 2:
        return out
    network = ThermalNetwork.from_motor(motor)
    power = network.copper_loss_w(np.nan_to_num(torque))
    dts = np.diff(times)
    dt = float(np.median(dts))
    if np.allclose(dts, dt, rtol=1e-6, atol=1e-12):
        out[:, 1:] += network.simulate(power[:, :-1], dt)[:, 0, 1:]
        return out
    x = np.zeros((torque.shape[0], 2))  # an uneven log: one exact step per interval
    for k, step in enumerate(dts):
        x = network.simulate(power[:, k:k + 1], float(step), x0=x)[..., 1]
        out[:, k + 1] += x[:, 0]
    return out


def time_to_thermal_limit(times, winding_c, limit_c: float) -> float | None:
    """The first time any winding (rows of ``winding_c``) reaches ``limit_c`` (linear
    between samples); None when the run ends below it."""
    hot = np.max(np.asarray(winding_c), axis=0) >= limit_c
    if not np.any(hot):
        return None
    j = int(np.argmax(hot))
    return _interpolate(np.asarray(times), np.max(winding_c, axis=0), j, limit_c)


def derate_scale(winding_c: float, config: ThermalConfig) -> float:
    """The envelope's scale at winding temperature ``winding_c`` (module docstring)."""
    start = config.limit_c - config.derate_margin_c
    if winding_c <= start:
        return 1.0
    if winding_c >= config.limit_c:
        return float(config.derate_floor)
    return 1.0 - (1.0 - config.derate_floor) * (winding_c - start) / config.derate_margin_c
