"""The registered materials: their config keys (schemas), records and examples."""

from __future__ import annotations

from tensionfield.physics.constitutive import LINEAR_ELASTIC_SCHEMA, LinearElastic
from tensionfield.plugin_framework.registry import MaterialSpec
from tensionfield.problem.schema import Param, Schema

from .isotropic import IsotropicSVK
from .neo_hookean import NeoHookean
from .orthotropic import Orthotropic

_THICKNESS = Param("thickness", float, 1.0, "reference thickness H0 (length units)",
                   minimum=0.0, exclusive_minimum=True)


def _positive(name: str, doc: str) -> Param:
    return Param(name, float, doc=doc, minimum=0.0, exclusive_minimum=True)


ORTHOTROPIC_SCHEMA = Schema((
    _positive("youngs_modulus_1", "Young's modulus E1 along material axis 1 (stress units)"),
    _positive("youngs_modulus_2", "Young's modulus E2 along material axis 2 (stress units)"),
    _positive("shear_modulus_12", "in-plane shear modulus G12 (stress units)"),
    Param("poisson_ratio_12", float, doc="Poisson's ratio ν12 (strain along 2 from stress along "
          "1); ν12² < E1/E2 for a positive definite stiffness"),
    Param("angle_deg", float, 0.0, "angle of material axis 1 from the x axis, reference "
          "configuration (degrees)"),
    _THICKNESS,
))

NEO_HOOKEAN_SCHEMA = Schema((
    _positive("shear_modulus", "shear modulus μ (stress units)"),
    Param("thickness", float, 1.0, "reference thickness H0 (length units); the current one "
          "follows from incompressibility, H = H0 / sqrt(det C)", minimum=0.0,
          exclusive_minimum=True),
))


def _linear_elastic_model(record: IsotropicSVK, kinematics: str) -> LinearElastic:
    """The core's closed-form law (Hooke or St. Venant–Kirchhoff): the fast path."""
    return LinearElastic(record.youngs_modulus, record.poisson_ratio, record.thickness,
                         kinematics=kinematics)


MATERIAL_SPECS = (
    MaterialSpec(name="linear-elastic", factory=IsotropicSVK, schema=LINEAR_ELASTIC_SCHEMA,
                 description="isotropic St. Venant-Kirchhoff plane stress (Hooke under small "
                             "kinematics); wrinkle models relax it in closed form",
                 example={"youngs_modulus": 100.0, "poisson_ratio": 0.3, "thickness": 1.0},
                 model=_linear_elastic_model),
    MaterialSpec(name="orthotropic", factory=Orthotropic, schema=ORTHOTROPIC_SCHEMA,
                 description="orthotropic St. Venant-Kirchhoff plane stress (coated fabrics, "
                             "sails, films with a draw direction)",
                 example={"youngs_modulus_1": 120.0, "youngs_modulus_2": 30.0,
                          "shear_modulus_12": 15.0, "poisson_ratio_12": 0.35,
                          "angle_deg": 25.0, "thickness": 0.8}),
    MaterialSpec(name="neo-hookean", factory=NeoHookean, schema=NEO_HOOKEAN_SCHEMA,
                 description="incompressible neo-Hookean membrane (rubber sheets, balloons)",
                 example={"shear_modulus": 2.0, "thickness": 1.5}),
)
