"""The reproducing kernel particle method (RKPM) approximant of Liu et al. (1995)."""

from __future__ import annotations

from typing import ClassVar

from tensionfield.discretisation.kernels.windows import SMOOTH_WINDOWS, WINDOWS
from tensionfield.discretisation.meshfree import KernelApproximant, KernelData
from tensionfield.errors import ConfigError

from .corrected_kernel import corrected_kernel, direct_gradients, implicit_shape_functions

#: the ways of forming first derivatives
GRADIENT_MODES = ("direct", "implicit")


class RkpmApproximant(KernelApproximant):
    """Corrected-kernel shape functions ``Psi_i = H(0)^T M^{-1}(x) H_i phi_i``.

    Parameters
    ----------
    discretisation : tensionfield.discretisation.nodes.Discretisation
    degree : int
        complete polynomial degree reproduced (values and gradients)
    support, support_radius, support_sizing, chunk_size, backend
        as for :class:`tensionfield.discretisation.meshfree.KernelApproximant` (window radii per
        node by default; the monomials use the one ``monomial_scale``)
    window : str
        window name; must be one of ``SMOOTH_WINDOWS`` when ``gradients == "direct"``
    gradients : {"direct", "implicit"}
        ``"direct"`` differentiates the corrected kernel (window, basis and moment matrix);
        ``"implicit"`` uses the synchronised derivative kernels of Li & Liu / Chen et al. (2004),
        which reproduce derivatives of polynomials and never differentiate the window.

    Raises
    ------
    ConfigError
        for an unknown gradient mode or window, a non-smooth window with direct gradients, or
        implicit gradients of degree 0
    ApproximationError
        for a support below ``a_min`` (from the base class)
    """

    name: ClassVar[str] = "rkpm"
    interpolating: ClassVar[bool] = False
    max_derivative_order: ClassVar[int] = 1
    needs_window_gradient: ClassVar[bool] = True

    def __init__(self, discretisation, degree: int = 1, support: float = 2.0,
                 support_radius: float | None = None, window: str = "quartic-spline",
                 chunk_size: int = 512, gradients: str = "direct", backend: str = "auto",
                 support_sizing: str | None = None, recipe: str = "consistent"):
        if gradients not in GRADIENT_MODES:
            modes = ", ".join(map(repr, GRADIENT_MODES))
            raise ConfigError(f"rkpm: gradients must be one of {modes}, got {gradients!r}")
        if window not in WINDOWS:
            raise ConfigError(f"rkpm: unknown window {window!r}; use one of "
                              f"{', '.join(map(repr, WINDOWS))}")
        if gradients == "direct" and window not in SMOOTH_WINDOWS:
            raise ConfigError(
                f"rkpm: gradients = 'direct' differentiates the window, and window = {window!r} "
                f"has no continuous gradient; use a smooth window "
                f"({', '.join(map(repr, SMOOTH_WINDOWS))}) or gradients = 'implicit'")
        if gradients == "implicit" and degree < 1:
            raise ConfigError("rkpm: gradients = 'implicit' reproduces derivatives of the basis "
                              "polynomials, which are all zero at degree 0; use degree >= 1")
        super().__init__(discretisation, degree=degree, support=support,
                         support_radius=support_radius, window=window, chunk_size=chunk_size,
                         backend=backend, support_sizing=support_sizing, recipe=recipe)
        self.gradient_mode = gradients
        # implicit gradients never differentiate the window: skip computing its gradient
        self.needs_window_gradient = gradients == "direct"

    def shape_chunk(self, data: KernelData, derivatives: int) -> tuple:
        degree, radius = self.reproduces_degree, data.monomial_scale
        if self.gradient_mode == "implicit":
            values, gradients = implicit_shape_functions(data, degree, radius, derivatives)
            return values, gradients, None
        values, coefficients, fitted = corrected_kernel(data, degree)
        if derivatives < 1:
            return values, None, None
        return values, direct_gradients(data, degree, radius, coefficients, fitted), None

    def describe(self) -> dict:
        """Traits as plain data, with the window and the gradient mode."""
        return {**super().describe(), "window": self.window_name,
                "gradients": self.gradient_mode}
