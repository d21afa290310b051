"""The plugin framework: hook specifications, the registry, the core's own components.

hookspecs     the hook specifications: how plugins contribute components
registry      the plugin manager, the typed records hooks return (``ApproximantSpec``, ...)
builtin       the core's own plugin: the Gauss and nodal integrators

The modules are imported by their full names (``tensionfield.plugin_framework.registry``); the
package re-exports nothing, so that importing one module does not import the others.
"""
