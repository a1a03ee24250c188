"""The closed loop's modes: Phi on the quotient by the neutral span, labelled.

The neutral directions (:mod:`~diablo_drake.analysis.neutral`) span a Phi-invariant
subspace; the rest of the spectrum is that of Phi on the quotient space, and there every
mode must lie strictly inside the unit circle (``STABILITY_MARGIN``). A mode that does not
is named (:meth:`ModalAnalysis.verdict`: label and largest state components), never
hidden in a bare verdict.

Mode labels come from participation factors ``p_i = conj(w_i) v_i / (w^H v)`` (left and
right eigenvectors) in physical coordinates (:func:`~diablo_drake.analysis.linearization.
physical_coordinates`); ``sagittal`` is the share of a mode on the coordinates that are
symmetric under the robot's left/right mirror.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np

from diablo_drake.analysis.linearization import (
    ClosedLoopError,
    ClosedLoopLinearization,
    physical_coordinates,
)
from diablo_drake.analysis.neutral import NeutralMode, RejectedCandidate, neutral_analysis

#: Eigenvalues of the deflated closed loop must have |lambda| <= 1 - STABILITY_MARGIN.
STABILITY_MARGIN = 1e-9


# --------------------------------------------------------------------------------------------
# Modes
# --------------------------------------------------------------------------------------------
@dc.dataclass
class Mode:
    eigenvalue: complex
    continuous: complex  # log(lambda) / dt, rad/s
    label: str
    sagittal: float  # share of the mode on mirror-symmetric coordinates
    participation: dict  # group -> share (summing to 1)
    #: the right eigenvector's largest entries (state name -> entry, the largest 1 in
    #: magnitude), in the raw state
    components: dict = dc.field(default_factory=dict)

    @property
    def magnitude(self) -> float:
        return abs(self.eigenvalue)

    def as_dict(self) -> dict:
        return {"re": float(self.eigenvalue.real), "im": float(self.eigenvalue.imag),
                "magnitude": float(self.magnitude),
                "continuous_rad_s": [float(self.continuous.real), float(self.continuous.imag)],
                "label": self.label, "sagittal_share": float(self.sagittal)}

    def describe(self) -> str:
        """One line: |lambda|, s, the label and the largest state components."""
        s = self.continuous
        parts = ", ".join(f"{name} {value:+.2f}" for name, value in self.components.items())
        return (f"|lambda| {self.magnitude:.6f} (s = {s.real:+.4f}{s.imag:+.4f}j rad/s) "
                f"{self.label!r}" + (f": largest states {parts}" if parts else ""))


#: How many of a mode's largest state components it names.
COMPONENT_COUNT = 4


@dc.dataclass
class ModalAnalysis:
    modes: list[Mode]  # the non-neutral modes, largest |lambda| first
    neutral: list[NeutralMode]
    neutral_eigenvalues: np.ndarray  # Phi on the neutral subspace
    invariance_error: float  # |Q_perp' Phi Q_N| / |Phi|: 0 if the neutral span is invariant
    #: the structural candidates Phi does not keep (see analysis/neutral.py)
    rejected: list[RejectedCandidate] = dc.field(default_factory=list)

    @property
    def spectral_radius(self) -> float:
        return max(m.magnitude for m in self.modes)

    @property
    def stable(self) -> bool:
        return bool(self.spectral_radius < 1.0 - STABILITY_MARGIN)

    @property
    def unaccounted(self) -> list[Mode]:
        """The modes with |lambda| >= 1 - STABILITY_MARGIN that no neutral direction
        accounts for: what makes the loop not stable."""
        return [m for m in self.modes if m.magnitude >= 1.0 - STABILITY_MARGIN]

    def verdict(self) -> str:
        """``stable``, or ``NOT stable`` with every unaccounted mode named."""
        if self.stable:
            return "stable"
        bad = self.unaccounted
        return (f"NOT stable: {len(bad)} mode(s) with |lambda| >= 1 not accounted for: "
                + "; ".join(m.describe() for m in bad))


def _continuous(z: complex, dt: float) -> complex:
    return complex(np.log(complex(z)) / dt) if z != 0 else complex(-np.inf)


def _label(shares: dict) -> str:
    ranked = sorted(shares.items(), key=lambda kv: -kv[1])
    top = [name for name, share in ranked[:3] if share >= 0.15] or [ranked[0][0]]
    return " + ".join(top)


def _components(v: np.ndarray, names: list[str]) -> dict:
    k = int(np.argmax(np.abs(v)))
    v = v * (abs(v[k]) / v[k])  # the largest entry real and positive
    v = v / abs(v[k])
    return {names[i]: float(v[i].real) for i in np.argsort(-np.abs(v))[:COMPONENT_COUNT]
            if abs(v[i]) > 1e-3}


def modal_analysis(built, lin: ClosedLoopLinearization) -> ModalAnalysis:
    """Deflate the neutral directions, then label every other mode by participation."""
    import scipy.linalg

    n = len(lin.x_star)
    found = neutral_analysis(built, lin)
    neutral = found.neutral
    N = np.column_stack([m.vector for m in neutral])
    Q, _ = np.linalg.qr(np.column_stack([N, np.eye(n)]))
    m = N.shape[1]
    if np.linalg.matrix_rank(N) != m:
        raise ClosedLoopError("the neutral directions are not independent")
    QN, Qp = Q[:, :m], Q[:, m:]
    A11, A12, A21, A22 = QN.T @ lin.Phi @ QN, QN.T @ lin.Phi @ Qp, Qp.T @ lin.Phi @ QN, \
        Qp.T @ lin.Phi @ Qp
    invariance = float(np.linalg.norm(A21) / np.linalg.norm(lin.Phi))
    coords = physical_coordinates(built, lin)
    Tinv_T = np.linalg.inv(coords.T).T
    lam, U, Y = scipy.linalg.eig(A22, left=True, right=True)
    modes = []
    for k, z in enumerate(lam):
        y, u = Y[:, k], U[:, k]
        try:  # right eigenvector of Phi: Qp y + QN c, (A11 - z) c = -A12 y
            c = np.linalg.solve(A11 - z * np.eye(m), -A12 @ y)
        except np.linalg.LinAlgError:
            c = np.zeros(m)
        vector = Qp @ y + QN @ c
        right = coords.T @ vector
        left = Tinv_T @ (Qp @ u)  # left eigenvectors of Phi are orthogonal to the neutral span
        p = np.abs(np.conj(left) * right)
        p = p / p.sum()
        shares: dict[str, float] = {}
        for g, share in zip(coords.groups, p, strict=True):
            shares[g] = shares.get(g, 0.0) + float(share)
        signed = p[coords.parity != 0]
        sym = float(p[coords.parity > 0].sum() / signed.sum()) if signed.sum() > 0 else 0.5
        modes.append(Mode(complex(z), _continuous(z, lin.dt_s), _label(shares), sym, shares,
                          _components(vector, lin.state_names)))
    modes.sort(key=lambda mode: (-mode.magnitude, -mode.eigenvalue.imag))
    return ModalAnalysis(modes, neutral, np.linalg.eigvals(A11), invariance, found.rejected)
