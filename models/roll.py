"""Zero dynamics of the non-actuated roll motion (paper section 3.2, eq. 24-27; design §3.3).

Linearised about phi = 0, theta = 0 (eq. 25), with ``K_p(U) = K_p U`` the speed-dependent
roll damping and ``K_pdot`` the roll added mass:

    (I_x - K_pdot) p_dot = K_p(U) p - (z_G W - z_B B) phi,   phi_dot = p

    A(U) = [[K_p(U) / (I_x - K_pdot), -(z_G W - z_B B) / (I_x - K_pdot)], [1, 0]]   (eq. 26)

With z_G = 0 the stiffness term is the paper's z_B B. With the paper's values
(B = 14391.27 N, K_p = -2050.3 |U|, K_pdot = -645.85, I_x = 458.48) A is eq. 27:
[[-1.8566 |U|, -0.1955], [1, 0]]. I_x is the inertia about the body origin: the inertia about the CG plus m (y_G^2 + z_G^2).

A set without a linear roll damping K_p (REMUS 100: Prestero's roll damping is the
quadratic K_p|p| p, whose slope at p = 0 is zero) has K_p(U) = 0 in the linearisation;
its verdict is then at best "marginally stable" at every speed.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ParameterError, number_text
from .parameters import VehicleParameters

#: Real parts within this distance of 0 count as on the imaginary axis (1/s).
MARGINAL_TOLERANCE = 1e-12
#: Buoyancy that the paper uses for its eq. 27 (N): (1462 + 5) kg * 9.81 m/s^2.
PAPER_BUOYANCY_EXCESS_MASS = 5.0


@dataclass(frozen=True)
class RollEigenvalues:
    """Eigenvalues of A(U) at one speed and the verdict there."""

    U: float                 #: forward speed (m/s)
    values: tuple[complex, complex]
    verdict: str             #: "asymptotically stable", "marginally stable" or "unstable"


def roll_matrix(p: VehicleParameters, U: float) -> np.ndarray:
    """A(U) of eq. 26 for parameter set ``p`` at forward speed U (m/s)."""
    K_p = p.linear.get("K_p", 0.0)
    K_pdot = p.added_mass.get("K_pdot", 0.0)
    I_x = float(np.asarray(p.I_g)[0, 0]) + p.m * (p.r_G[1] ** 2 + p.r_G[2] ** 2)
    inertia = I_x - K_pdot
    if not inertia > 0:
        raise ParameterError(f"{p.name}: I_x - K_pdot = {number_text(inertia)} must be positive")
    stiffness = p.r_G[2] * p.W - p.r_B[2] * p.B
    # "+ 0.0" turns the -0.0 of K_p * 0 into 0.0
    return np.array([[K_p * abs(U) / inertia + 0.0, -stiffness / inertia],
                     [1.0, 0.0]])


def verdict(values: np.ndarray) -> str:
    """Lyapunov's linearisation verdict from the eigenvalues of A."""
    re = np.real(values)
    if np.all(re < -MARGINAL_TOLERANCE):
        return "asymptotically stable"
    if np.all(re <= MARGINAL_TOLERANCE):
        return "marginally stable"
    return "unstable"


def eigenvalue_locus(p: VehicleParameters, speeds: np.ndarray) -> list[RollEigenvalues]:
    """Eigenvalues of A(U) over the given speeds (the paper's Fig. 3)."""
    out = []
    for U in speeds:
        vals = np.linalg.eigvals(roll_matrix(p, float(U)))
        vals = vals[np.lexsort((np.imag(vals), np.real(vals)))]
        out.append(RollEigenvalues(U=float(U), values=(complex(vals[0]), complex(vals[1])),
                                   verdict=verdict(vals)))
    return out


def is_stable(locus: list[RollEigenvalues]) -> bool:
    """True if no eigenvalue of the locus lies in the open right half-plane.

    The paper's verdict: asymptotically stable at every U > 0, marginally stable at U = 0.
    """
    return all(item.verdict != "unstable" for item in locus)


#: Speeds of the roll analysis (m/s): the paper's Fig. 3 range in 0.1 m/s steps.
ROLL_SPEEDS = np.round(np.linspace(0.0, 1.5, 16), 10)


def roll_report(p: VehicleParameters, speeds: np.ndarray = ROLL_SPEEDS) -> tuple[dict, list[RollEigenvalues]]:
    """A(U) at rest and at 1.5 m/s, the eigenvalue locus and the verdict, as plain data."""
    locus = eigenvalue_locus(p, speeds)
    return {
        "vehicle": p.name,
        "buoyancy_N": p.B,
        "A_U0": roll_matrix(p, 0.0).tolist(),
        "A_U1.5": roll_matrix(p, 1.5).tolist(),
        "eigenvalues": [{"U": item.U, "values": [[v.real, v.imag] for v in item.values],
                         "verdict": item.verdict} for item in locus],
        "stable": is_stable(locus),
    }, locus

