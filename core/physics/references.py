"""Closed-form tension-field solutions that results are checked against (VERIFICATION.md).

>>> c, torque = hub_torsion(50.0, 300.0, 0.92, 1002.6)
>>> round(c, 2), round(torque)
(45.96, 78790)
"""

from __future__ import annotations

import numpy as np
import xarray as xr
from scipy.optimize import brentq


def hub_torsion(inner_radius: float, outer_radius: float, angle_deg: float,
                stiffness: float) -> tuple[float, float]:
    """Mansfield's small-rotation solution of an annulus whose hub turns by ``angle_deg``
    (rim fixed, wrinkled everywhere): the radius ``c`` of the circle every tension ray is
    tangent to, and the hub torque.  ``stiffness`` is E·D (force per length)."""
    a, b = float(inner_radius), float(outer_radius)

    def f(c):
        return c * c * (b * b - a * a) / ((a * a - c * c) * (b * b - c * c)) - np.log(
            (b * b - c * c) / (a * a - c * c))

    c = brentq(f, 1e-6 * a, a * (1 - 1e-9))
    torque = 4 * np.pi * stiffness * np.radians(angle_deg) * c * c / np.log(
        (b * b - c * c) / (a * a - c * c))
    return float(c), float(torque)


def ray_tangency_error(ds: xr.Dataset, inner_radius: float, outer_radius: float, c: float,
                       step: int = -1, center=(0.0, 0.0)) -> float:
    """Mean ``|sin φ − c/r|`` over the wrinkled points away from hub and rim (1.2 a < r < 0.9 b),
    with ``φ`` the angle between the tension ray and the radius: 0 when every ray is tangent to
    the circle of radius ``c``."""
    last = ds.isel(step=step)
    X = last.point_position.values - np.asarray(center, float)
    r = np.hypot(X[:, 0], X[:, 1])
    psi = np.arctan2(X[:, 1], X[:, 0])
    zone = (r > 1.2 * inner_radius) & (r < 0.9 * outer_radius) & (last.state.values == 1)
    sin_phi = np.abs(np.sin(last.tension_ray_angle.values[zone] - psi[zone]))
    return float(np.mean(np.abs(sin_phi - c / r[zone])))


def lame_wrinkle_radius(inner_radius: float, outer_radius: float, inner_traction: float,
                        outer_traction: float) -> float:
    """Radius of the wrinkled zone of an annulus pulled radially at both edges (the Lamé
    problem with a tension-field zone at the hole): ``L = q − sqrt(q² − R_out²)`` with
    ``q = T_out R_out² / (T_in R_in)``."""
    q = outer_traction * outer_radius**2 / (inner_traction * inner_radius)
    return float(q - np.sqrt(q**2 - outer_radius**2))


def richardson(values, sizes) -> tuple[float, float]:
    """Extrapolate the last three values of a sequence refined by a constant ratio of ``sizes``
    to zero size; returns the limit and the observed order."""
    f1, f2, f3 = (float(v) for v in values[-3:])
    h1, h2, h3 = (float(h) for h in sizes[-3:])
    ratio = h1 / h2
    if not np.isclose(h2 / h3, ratio, rtol=1e-6):
        raise ValueError("richardson needs a constant refinement ratio")
    order = np.log(abs((f1 - f2) / (f2 - f3))) / np.log(ratio)
    limit = f3 + (f3 - f2) / (ratio**order - 1)
    return float(limit), float(order)
