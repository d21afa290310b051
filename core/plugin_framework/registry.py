"""The plugin manager and the typed records plugins return.

Every plugin registers through the entry-point group :data:`ENTRY_POINT_GROUP` (``tensionfield``):
the built-ins, separate packages shipped in the ``tensionfield`` distribution, are declared in its
``pyproject.toml`` exactly as a third-party distribution declares its own, and the core names none
of them.  Duplicate component names and unknown hooks are errors.

>>> reg = get_registry()
>>> "gauss" in reg.names("integrator")
True
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from functools import lru_cache

import attrs
import pluggy

from ..errors import PluginError
from ..problem.schema import Schema
from . import hookspecs

hookimpl = pluggy.HookimplMarker("tensionfield")

ENTRY_POINT_GROUP = "tensionfield"

KINDS = {
    "approximant": "tensionfield_approximants",
    "integrator": "tensionfield_integrators",
    "material": "tensionfield_materials",
    "wrinkle_model": "tensionfield_wrinkle_models",
}
#: how a kind is named in messages and listings
KIND_TITLES = {"approximant": "approximant", "integrator": "integrator", "material": "material",
               "wrinkle_model": "wrinkle model"}


@attrs.frozen
class ComponentSpec:
    """A registered component: its name, how to build it, its config schema, one line about it.

    ``factory(**params)`` (plus the context arguments of the kind, see the subclasses) builds it;
    ``params`` are validated by ``schema`` first.
    """

    name: str
    factory: Callable = attrs.field(repr=False)
    schema: Schema = attrs.field(factory=Schema, repr=False)
    description: str = ""
    kind = "component"


@attrs.frozen
class ApproximantSpec(ComponentSpec):
    """``factory(discretisation, **params) -> Approximant``.

    ``companions(table) -> {"integration": {"type": ..., ...}, "boundary": {"method": ...}}``
    names the integrator and boundary method the approximant is consistent with, for its
    resolved config table; they are the defaults of ``[integration]`` and ``[boundary] method``
    (None: Gauss cells and collocated multipliers, right for interpolating bases).  An optional
    ``"approximant": {key: value}`` entry fills the approximant's keys the config left None
    (a recipe's support sizing, say).  Kernel approximants use
    :func:`tensionfield.discretisation.recipes.meshfree_companions`, or extend it with their own
    keys in their plugin: the core reads a basis's companions from its record only.

    ``curved_reference``: the basis works on a curved reference (a 3-D triangle mesh; its
    approximant's ``curved_reference`` trait); the others are refused there, before they are
    built, with a message naming those that do.
    """

    companions: Callable[[dict], dict] | None = attrs.field(default=None, repr=False)
    curved_reference: bool = False
    kind = "approximant"


@attrs.frozen
class IntegratorSpec(ComponentSpec):
    """``factory(**params) -> Integrator``."""

    kind = "integrator"


@attrs.frozen
class MaterialSpec(ComponentSpec):
    """A membrane material: ``factory(**params)`` builds its record (validating the parameters,
    raising ``ValueError`` with a message that names the parameter, its value and the allowed
    range), which has a ``name``, a reference ``thickness`` and a vectorised
    ``response(green_strain (n, 2, 2)) -> MembraneStress`` (energy, second Piola membrane force
    ``S = ∂W/∂E``, material tangent ``∂S/∂E``, current thickness; see
    :class:`tensionfield.physics.constitutive.MembraneStress`), stress-free at ``E = 0``.

    ``example`` holds typical parameters (the contract suite relaxes every material with every
    wrinkle model at them).  ``model(record, kinematics) -> ConstitutiveModel`` is the material's
    own model without wrinkling (a fast path); None: the generic
    :class:`tensionfield.physics.constitutive.MaterialModel`.
    """

    example: Mapping = attrs.field(factory=dict, repr=False)
    model: Callable | None = attrs.field(default=None, repr=False)
    kind = "material"


@attrs.frozen
class WrinkleModelSpec(ComponentSpec):
    """A wrinkle model: ``factory(material, *, kinematics, regularization, residual_stiffness,
    smoothing, **params) -> ConstitutiveModel`` relaxes the record of any registered material
    (``params``: the model's own ``[wrinkling]`` keys, validated by ``schema``); it raises
    :class:`~tensionfield.errors.ConfigError` for an option it cannot honour for that material.

    Traits the contract suite checks: ``relaxes`` (False: the plain law with the states only
    classified), ``slack_carries_nothing`` (False: slack points keep a uniaxial response that
    may be compressive along the ray).  A trait the output reads: ``uniform_per_cell`` (True:
    the relaxation, and so ``beta1``/``beta2``, is uniform per integration cell; ``plot`` draws
    them per cell instead of as a nodal projection that would smear the jumps between cells).
    """

    relaxes: bool = True
    slack_carries_nothing: bool = True
    uniform_per_cell: bool = False
    kind = "wrinkle_model"


_SPEC_TYPES = {"approximant": ApproximantSpec, "integrator": IntegratorSpec, "material": MaterialSpec,
               "wrinkle_model": WrinkleModelSpec}


@attrs.frozen
class Registered:
    spec: ComponentSpec
    source: str  # the plugin (module or distribution) it came from


class Registry:
    """All components by kind and name, from a loaded plugin manager."""

    def __init__(self, manager: pluggy.PluginManager):
        self._components: dict[str, dict[str, Registered]] = {}
        for kind, hook_name in KINDS.items():
            found: dict[str, Registered] = {}
            hook = getattr(manager.hook, hook_name)
            for impl in hook.get_hookimpls():
                source = _source_of(manager, impl.plugin)
                for spec in impl.function() or ():
                    expected = _SPEC_TYPES[kind]
                    if not isinstance(spec, expected):
                        raise PluginError(f"plugin {source!r}: {hook_name} must return "
                                          f"{expected.__name__} records, got {spec!r}")
                    if spec.name in found:
                        raise PluginError(
                            f"{kind} name {spec.name!r} is registered twice: by "
                            f"{found[spec.name].source!r} and by {source!r}; rename one")
                    found[spec.name] = Registered(spec, source)
            self._components[kind] = dict(sorted(found.items()))

    def names(self, kind: str) -> list[str]:
        return list(self._components[kind])

    def entries(self, kind: str) -> list[Registered]:
        return list(self._components[kind].values())

    def get(self, kind: str, name: str) -> ComponentSpec:
        try:
            return self._components[kind][name].spec
        except KeyError:
            import difflib

            known = self.names(kind)
            near = difflib.get_close_matches(str(name), known, n=1)
            hint = f"; did you mean {near[0]!r}?" if near else ""
            raise PluginError(f"no {KIND_TITLES.get(kind, kind)} named {name!r}{hint} "
                              f"(registered: {', '.join(known) or 'none'})") from None

    def source(self, kind: str, name: str) -> str:
        return self._components[kind][name].source


def _source_of(manager: pluggy.PluginManager, plugin) -> str:
    for dist_plugin, dist in manager.list_plugin_distinfo():
        if dist_plugin is plugin:
            module = getattr(plugin, "__name__", manager.get_name(plugin))
            return f"{module} from {dist.project_name} (entry point)"
    return manager.get_name(plugin) or repr(plugin)


def entry_point_modules(distribution: str | None = None) -> list[str]:
    """The modules registered in :data:`ENTRY_POINT_GROUP`, by every installed distribution or
    by ``distribution`` only (``"tensionfield"``: the built-ins), sorted."""
    from importlib.metadata import entry_points

    return sorted(ep.value.split(":")[0] for ep in entry_points(group=ENTRY_POINT_GROUP)
                  if distribution is None
                  or (ep.dist is not None and ep.dist.name == distribution))


def make_plugin_manager(entry_points: bool = True, extra: tuple = ()) -> pluggy.PluginManager:
    """A manager with the plugins of the entry-point group and ``extra`` plugins.

    ``extra`` holds plugin objects or module names (imported); with ``entry_points=False`` the
    manager holds ``extra`` alone, an isolated registry for tests:
    ``make_plugin_manager(entry_points=False, extra=("my_plugin",))``.
    """
    manager = pluggy.PluginManager("tensionfield")
    manager.add_hookspecs(hookspecs)
    if entry_points:
        try:
            manager.load_setuptools_entrypoints(ENTRY_POINT_GROUP)
        except Exception as exc:  # an installed plugin that fails to import
            raise PluginError(f"a plugin of entry-point group {ENTRY_POINT_GROUP!r} failed to "
                              f"load: {exc}; fix or uninstall it") from exc
    for plugin in extra:
        if isinstance(plugin, str):
            manager.register(importlib.import_module(plugin), name=plugin)
        else:
            manager.register(plugin)
    try:
        manager.check_pending()
    except pluggy.PluginValidationError as exc:
        raise PluginError(f"{exc}; known hooks: {', '.join(KINDS.values())}") from exc
    return manager


@lru_cache(maxsize=1)
def get_registry() -> Registry:
    """The process-wide registry: every plugin of the entry-point group (the built-ins among
    them).  Raises :class:`PluginError` when the ``tensionfield`` distribution's own entry points
    are missing (the sources imported without installing them)."""
    if not entry_point_modules("tensionfield"):
        raise PluginError(f"no plugin of entry-point group {ENTRY_POINT_GROUP!r} comes from the "
                          f"tensionfield distribution: install it (pip install -e .) so that "
                          f"its built-in components register")
    return Registry(make_plugin_manager())
