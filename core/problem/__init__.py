"""The problem definition: the config, and the membrane's domain, nodes, mesh and regions.

config        the TOML config: parsing, ``--set`` overrides and validation of every section
bounds        bounds on every number of a config relative to the problem's scale
schema        declarative config schemas: one ``Param`` per key, messages that name the key
geometry      the ``[geometry]`` and ``[nodes]`` tables: the domain, its nodes and background mesh
domains       plane domains (polygons, rectangles, annuli): point-in-domain tests, distances
memory        the memory a built problem needs, counted from stencils and integration points
meshes        triangle meshes read with meshio, with their physical groups
surfaces      curved references (3-D triangle meshes): the plane chart and the tangent frames
parameters    the config's numbers a result may be differentiated by ([record] derivatives)
regions       boundary regions: the nodes and boundary edges an ``on = {...}`` table selects

The modules are imported by their full names (``tensionfield.problem.config``); the package
re-exports nothing, so that importing one module does not import the others.
"""
