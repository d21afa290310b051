"""An example third-party plugin: a membrane material, a wrinkle model, an approximant and an
integrator.

Installed as a distribution whose entry point in the group ``tensionfield`` names this module,
it adds

* the material ``lame-svk``: the isotropic St. Venant–Kirchhoff membrane in Lamé's parameters
  (``lame_lambda``, ``shear_modulus``, ``thickness``), written from scratch (so that the wrinkle
  models relax it numerically: it is not the built-in ``linear-elastic`` record);
* the wrinkle model ``pipkin``: Pipkin's relaxed energy (taut, wrinkled, slack carrying nothing),
  built on the registered ``slack-extended`` model, looked up by name in the registry (a plugin
  builds on another through the registry, never by importing it), with its own ``[wrinkling]``
  key ``relaxation_tolerance`` for the numerical relaxation;
* the approximant ``example-mls``: moving least squares of degree 1, a ``shape_chunk`` of
  twenty lines on the core's public kernel-approximant hooks (:mod:`.approximant`);
* the integrator ``edge-midpoint``: the three-point edge-midpoint rule on the background
  triangles, exact to degree 2 (:mod:`.integrator`).

Selected from a config by ``[material] type = "lame-svk"``, ``[wrinkling] type = "pipkin"`` and
``[approximant] type = "example-mls"`` and ``[integration] type = "edge-midpoint"``;
``contract_suite.py`` beside this package runs the contract suite on all four.  Everything comes from the public module ``tensionfield.plugin``.
"""

from __future__ import annotations

from typing import ClassVar

import attrs
import numpy as np

from tensionfield.plugin import (ApproximantSpec, ConfigError, IntegratorSpec, MaterialSpec,
                                 MembraneStress, Param, Schema, WrinkleModelSpec, get_registry,
                                 hookimpl, kernel_params, meshfree_companions)

from .approximant import LinearMls
from .integrator import EdgeMidpoint


@attrs.frozen
class LameSVK:
    """``S = H0 [λ̄ tr(E) I + 2 μ E]``, ``λ̄ = 2λμ/(λ + 2μ)`` (plane stress of the 3-D pair)."""

    name: ClassVar[str] = "lame-svk"
    lame_lambda: float = attrs.field(converter=float)
    shear_modulus: float = attrs.field(converter=float)
    thickness: float = attrs.field(default=1.0, converter=float)

    def __attrs_post_init__(self):
        if not self.shear_modulus > 0.0:
            raise ValueError(f"shear_modulus must be > 0, got {self.shear_modulus!r}")
        if not self.lame_lambda > -2.0 * self.shear_modulus / 3.0:
            raise ValueError(f"lame_lambda must be > -2/3 shear_modulus = "
                             f"{-2.0 * self.shear_modulus / 3.0:g} (a positive bulk modulus), "
                             f"got {self.lame_lambda!r}")

    def response(self, green_strain: np.ndarray) -> MembraneStress:
        E = np.asarray(green_strain, dtype=float)
        lam, mu, H0 = self.lame_lambda, self.shear_modulus, self.thickness
        lam_bar = 2.0 * lam * mu / (lam + 2.0 * mu)
        trace = E[:, 0, 0] + E[:, 1, 1]
        identity = np.eye(2)
        S = H0 * (lam_bar * trace[:, None, None] * identity + 2.0 * mu * E)
        moduli = H0 * (lam_bar * np.einsum("ij,kl->ijkl", identity, identity)
                       + mu * (np.einsum("ik,jl->ijkl", identity, identity)
                               + np.einsum("il,jk->ijkl", identity, identity)))
        e33 = -lam / (lam + 2.0 * mu) * trace
        return MembraneStress(0.5 * np.einsum("nij,nij->n", S, E), S,
                              np.broadcast_to(moduli, (len(E), 2, 2, 2, 2)),
                              H0 * np.sqrt(np.maximum(1.0 + 2.0 * e33, 0.0)))


def _pipkin(material, *, kinematics="finite", regularization=0.0, residual_stiffness=0.0,
            smoothing=0.0, relaxation_tolerance=1e-13):
    """The exact relaxed energy of any material: the registered ``slack-extended`` model, with
    this plugin's tolerance for the numerical relaxation (a record declaring the capability
    ``isotropic-svk`` is relaxed in closed form, which needs none)."""
    if residual_stiffness or smoothing:
        raise ConfigError("[wrinkling] type = \"pipkin\" is the exact relaxed energy: remove "
                          "residual_stiffness and smoothing")
    slack_extended = get_registry().get("wrinkle_model", "slack-extended")
    return slack_extended.factory(material, kinematics=kinematics,
                                  regularization=regularization,
                                  relaxation_options={"tolerance": relaxation_tolerance})


@hookimpl
def tensionfield_materials():
    schema = Schema((
        Param("lame_lambda", float, doc="Lamé's first parameter λ, 3-D (stress units)"),
        Param("shear_modulus", float, doc="shear modulus μ (stress units)"),
        Param("thickness", float, 1.0, "reference thickness (length units)", minimum=0.0,
              exclusive_minimum=True),
    ))
    return [MaterialSpec(name="lame-svk", factory=LameSVK, schema=schema,
                         description="isotropic St. Venant-Kirchhoff in Lamé's parameters "
                                     "(example plugin)",
                         example={"lame_lambda": 60.0, "shear_modulus": 40.0})]


@hookimpl
def tensionfield_wrinkle_models():
    schema = Schema((Param("relaxation_tolerance", float, 1e-13, "relative residual at which "
                           "the pointwise relaxation stops", minimum=0.0,
                           exclusive_minimum=True, maximum=1e-6),))
    return [WrinkleModelSpec(name="pipkin", factory=_pipkin, schema=schema,
                             description="Pipkin's relaxed energy, numerically (example "
                                         "plugin)")]


@hookimpl
def tensionfield_approximants():
    # the kernel approximants' shared keys, without degree (the basis is linear)
    params = tuple(p for p in kernel_params("quartic-spline", smooth_window_required=True)
                   if p.name != "degree")
    return [ApproximantSpec(name="example-mls", factory=LinearMls, schema=Schema(params),
                            companions=meshfree_companions,
                            description="moving least squares of degree 1 (example plugin)")]


@hookimpl
def tensionfield_integrators():
    return [IntegratorSpec(name="edge-midpoint", factory=EdgeMidpoint, schema=Schema(()),
                           description="edge-midpoint rule, 3 points per background triangle, "
                                       "exact to degree 2 (example plugin)")]
