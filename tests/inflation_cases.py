"""The inflation of a clamped, initially flat circular membrane of incompressible neo-Hookean
material: the axisymmetric membrane equations (Adkins & Rivlin 1952, "Large elastic
deformations of isotropic materials IX. The deformation of thin shells", *Phil. Trans. R. Soc.
A* 244:505; in the form of Yang & Feng 1970, "On axisymmetrical deformations of nonlinear
membranes", *J. Appl. Mech.* 37:1002) integrated by shooting from the pole, independently of
the code under test.

A material point at reference radius ``R`` of the disk (radius ``a``) moves to radius ``r(R)``
and height ``z(R)``; the principal stretches are the meridional ``λ1 = sqrt(r'² + z'²)`` and the
circumferential ``λ2 = r / R``.  With ``W = μH0/2 (λ1² + λ2² + λ1⁻²λ2⁻² − 3)`` per reference
area the principal tensions (force per deformed length) are ``T1 = W,1 / λ2`` and
``T2 = W,2 / λ1``.  With ``φ`` the angle of the meridian to the plane (``r' = λ1 cos φ``,
``z' = −λ1 sin φ``, the pole above the rim), equilibrium along the meridian and along the normal
under the pressure ``p`` (per deformed area) read

    d(r T1)/dR = T2 r',        dφ/dR = λ1 (p − T2 sin φ / r) / T1,

and, with ``λ2' = (λ1 cos φ − λ2) / R``, the first gives ``λ1'``.  At the pole ``λ1 = λ2 = λ0``
and both curvatures are ``p / (2 T0)``; the series start ``φ = p λ0 R / (2 T0)`` at ``R = 1e-6
a`` leaves an error of its square.  For each pole stretch ``λ0`` the pressure is the one for
which the rim stays where it is clamped, ``λ2(a) = 1`` (the first root from below, by Brent's
method).  Everything is in units of ``a`` and ``μ H0``.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq


def tensions(l1, l2):
    """``(T1, T2, ∂T1/∂λ1, ∂T1/∂λ2)`` over ``μ H0``."""
    t1 = (l1 - 1.0 / (l1**3 * l2**2)) / l2
    t2 = (l2 - 1.0 / (l1**2 * l2**3)) / l1
    dt1_dl1 = (1.0 + 3.0 / (l1**4 * l2**2)) / l2
    dt1_dl2 = -l1 / l2**2 + 3.0 / (l1**3 * l2**4)
    return t1, t2, dt1_dl1, dt1_dl2


def _rates(R, y, p):
    l1, l2, phi, _ = y
    t1, t2, d11, d12 = tensions(l1, l2)
    dl2 = (l1 * np.cos(phi) - l2) / R
    dt1 = (t2 - t1) * l1 * np.cos(phi) / (R * l2)
    dl1 = (dt1 - d12 * dl2) / d11
    dphi = l1 * (p - t2 * np.sin(phi) / (R * l2)) / t1
    return [dl1, dl2, dphi, l1 * np.sin(phi)]


def shoot(stretch: float, pressure: float, start: float = 1e-6):
    """The meridian from the pole of stretch ``λ0`` under ``p a / (μ H0)``: ``(λ1, λ2, φ,
    height)`` at the rim (height: the pole's above the rim)."""
    t0 = tensions(stretch, stretch)[0]
    y0 = [stretch, stretch, pressure * stretch * start / (2.0 * t0), 0.0]
    sol = solve_ivp(_rates, (start, 1.0), y0, args=(pressure,), method="LSODA",
                    rtol=1e-11, atol=1e-13, events=_collapsed)
    return sol.y[:, -1]


def _collapsed(R, y, p):
    """The meridian turned back to the axis (a pressure far too high): shooting stops."""
    return y[1] - 0.05


_collapsed.terminal = True


def inflation(stretch: float) -> tuple[float, float]:
    """``(p a / (μ H0), pole height / a)`` of the inflated disk of pole stretch ``λ0``."""
    def rim(p):
        return shoot(stretch, p)[1] - 1.0

    low, high = 0.0, 0.05
    while rim(high) > 0.0:
        low, high = high, 1.25 * high
        if high > 10.0:
            raise ValueError(f"no pressure keeps the rim of pole stretch {stretch} in place")
    p = brentq(rim, max(low, 1e-9), high, xtol=1e-13, rtol=1e-13)
    return p, float(shoot(stretch, p)[3])
