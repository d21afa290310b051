"""Everything a plugin author imports, in one public module (``docs/plugins.md`` tells how).

A plugin is a module implementing some of the hooks (``tensionfield_approximants``,
``tensionfield_integrators``, ``tensionfield_materials``, ``tensionfield_wrinkle_models``), each
returning records (:class:`ApproximantSpec`, :class:`IntegratorSpec`, :class:`MaterialSpec`,
:class:`WrinkleModelSpec`), registered by its distribution in the entry-point group
:data:`ENTRY_POINT_GROUP`.  The names here are kept stable; the modules they come from are not
part of the interface.

>>> from tensionfield.plugin import MaterialSpec, hookimpl
>>> @hookimpl
... def tensionfield_materials():
...     return []
>>> "MaterialContract" in __all__, "MaterialContract" in globals()   # imported on first use
(True, False)

The contract suite (``ApproximantContract``, ``IntegratorContract``, ``ConstitutiveContract``,
``MaterialContract``, ``WrinkleModelContract``, from :mod:`tensionfield.testing`) needs pytest
and is imported only when one of them is asked for.
"""

from __future__ import annotations

from .discretisation.approximant import Approximant, ShapeFunctions
from .discretisation.integration import BoundaryRule, Integrator, QuadratureRule
from .discretisation.meshfree import KernelApproximant, KernelData, kernel_params
from .discretisation.nodes import Discretisation
from .discretisation.recipes import RECIPES, meshfree_companions
from .errors import (ApproximationError, ConfigError, PluginError, SolverError,
                     TensionfieldError)
from .physics.constitutive import (FOLD_RULES, SLACK, TAUT, WRINKLED, CellTangent,
                                   ConstitutiveModel, LinearisedMaterial, MaterialModel,
                                   MaterialResponse, MembraneStress, OutputField,
                                   constant_moduli_response, first_piola, green_strain,
                                   isotropic_tensor, plane_stress_moduli, small_strain,
                                   symmetric_eigen)
from .physics.material_protocol import (CAPABILITIES, ISOTROPIC_SVK, MembraneMaterial,
                                        SmoothedWrinkleModel, WrinkleModel, has_capability)
from .physics.relaxation import (RelaxationError, RelaxationResult, classify_states,
                                 numerical_relaxation, unrelaxed_response)
from .plugin_framework.registry import (ENTRY_POINT_GROUP, ApproximantSpec, ComponentSpec,
                                        IntegratorSpec, MaterialSpec, Registry, WrinkleModelSpec,
                                        get_registry, hookimpl, make_plugin_manager)
from .problem.schema import Param, Schema

#: the contract suite's test classes and the module that holds each (imported on first use)
_CONTRACTS = {"ApproximantContract": "contract", "IntegratorContract": "contract",
              "ConstitutiveContract": "contract", "MaterialContract": "membranes",
              "WrinkleModelContract": "membranes"}

__all__ = [
    # registration
    "hookimpl", "ENTRY_POINT_GROUP", "ComponentSpec", "ApproximantSpec", "IntegratorSpec",
    "MaterialSpec", "WrinkleModelSpec", "Param", "Schema", "Registry", "get_registry",
    "make_plugin_manager",
    # approximants
    "Approximant", "ShapeFunctions", "Discretisation", "KernelApproximant", "KernelData",
    "kernel_params", "meshfree_companions", "RECIPES",
    # integrators
    "Integrator", "QuadratureRule", "BoundaryRule",
    # materials and wrinkle models
    "MembraneMaterial", "MembraneStress", "CAPABILITIES", "ISOTROPIC_SVK", "has_capability",
    "ConstitutiveModel", "MaterialResponse", "OutputField", "CellTangent", "MaterialModel",
    "LinearisedMaterial", "WrinkleModel", "SmoothedWrinkleModel", "FOLD_RULES", "TAUT",
    "WRINKLED", "SLACK", "green_strain", "small_strain", "first_piola", "symmetric_eigen",
    "constant_moduli_response", "isotropic_tensor", "plane_stress_moduli",
    "numerical_relaxation", "unrelaxed_response", "classify_states", "RelaxationResult",
    "RelaxationError",
    # errors
    "TensionfieldError", "ConfigError", "ApproximationError", "PluginError", "SolverError",
    # the contract suite
    *_CONTRACTS,
]


def __getattr__(name: str):
    if name in _CONTRACTS:
        import importlib

        try:
            module = importlib.import_module(f"tensionfield.testing.{_CONTRACTS[name]}")
        except ImportError as exc:
            raise ImportError(f"tensionfield.plugin.{name} is the contract suite, which needs "
                              f"pytest: pip install pytest ({exc})") from exc
        return getattr(module, name)
    raise AttributeError(f"module 'tensionfield.plugin' has no attribute {name!r}")
