"""The moving-least-squares (MLS) approximant, the comparison method of the paper's Table 2."""

from __future__ import annotations

from typing import ClassVar

from tensionfield.discretisation.kernels.windows import SMOOTH_WINDOWS
from tensionfield.discretisation.meshfree import KernelApproximant, KernelData
from tensionfield.errors import ConfigError

from .moving_least_squares import mls_shape_functions


class MlsApproximant(KernelApproximant):
    """Lancaster–Salkauskas MLS shape functions with full first derivatives.

    Parameters
    ----------
    discretisation : tensionfield.discretisation.nodes.Discretisation
    degree : int
        complete polynomial degree of the basis (reproduced by values and gradients)
    support, support_radius, support_sizing, chunk_size, backend
        as for :class:`tensionfield.discretisation.meshfree.KernelApproximant` (window radii per
        node by default; the monomials use the one ``monomial_scale``)
    window : str
        one of ``SMOOTH_WINDOWS``: the derivatives differentiate the window

    Raises
    ------
    ConfigError
        for a window without a continuous gradient
    ApproximationError
        for a support below ``a_min`` (from the base class)
    """

    name: ClassVar[str] = "mls"
    interpolating: ClassVar[bool] = False
    max_derivative_order: ClassVar[int] = 1
    needs_window_gradient: ClassVar[bool] = True

    def __init__(self, discretisation, degree: int = 1, support: float = 2.0,
                 support_radius: float | None = None, window: str = "quartic-spline",
                 chunk_size: int = 512, backend: str = "auto",
                 support_sizing: str | None = None, recipe: str = "consistent"):
        if window not in SMOOTH_WINDOWS:
            raise ConfigError(
                f"mls: window = {window!r} has no continuous gradient, and MLS derivatives "
                f"differentiate the window; use one of {', '.join(map(repr, SMOOTH_WINDOWS))}")
        super().__init__(discretisation, degree=degree, support=support,
                         support_radius=support_radius, window=window, chunk_size=chunk_size,
                         backend=backend, support_sizing=support_sizing, recipe=recipe)

    def shape_chunk(self, data: KernelData, derivatives: int) -> tuple:
        values, gradients = mls_shape_functions(data, self.reproduces_degree,
                                                data.monomial_scale, derivatives)
        return values, gradients, None

    def describe(self) -> dict:
        """Traits as plain data, with the window."""
        return {**super().describe(), "window": self.window_name}
