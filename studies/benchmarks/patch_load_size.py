"""The linear patch of issue 28 at every load size, for every basis: corrections and error.

A 2 x 1 rectangle, h = 0.1, E = 1e6, ν = 0.3, small kinematics, no wrinkling; ``x`` held on the
left edge, ``y`` on the bottom one, a traction (ε E, 0) on the right edge, so that the exact
answer is ``u = ε (x, −ν y)``, at strains ε = 1e-12, 1e-9, 1e-6, 1e-3, 1e-1.  Printed per basis
and strain: the linear solves of the run and the largest nodal error relative to the largest
displacement (or the failure).  Run it under the interpreter of each tree to compare, e.g. a
baseline installed in a venv of its own (``git archive``, ``pip install .``):

    python studies/benchmarks/patch_load_size.py
    /tmp/old/.venv/bin/python studies/benchmarks/patch_load_size.py

Measured 2026-12-24 on 2 cores: 0418f1c fails P1 and P2 at 1e-12, 1e-9 and 1e-6 and MLS and
RKPM at 1e-12 and 1e-9 (ERKM did not finish within 900 s), 2-3 solves elsewhere; 77ce6e3
and later: one solve at every strain for every basis, errors 2e-15 to 3e-14.
"""

import sys, numpy as np
from tensionfield.problem.config import load_config
from tensionfield.solution.solver import build_problem, solve
BASES = {"P1": {"type": "fem", "order": 1}, "P2": {"type": "fem", "order": 2},
         "MLS": {"type": "mls"}, "RKPM": {"type": "rkpm"}, "ERKM": {"type": "erkm"}}
E = 1e6
for name, basis in BASES.items():
    row = []
    for strain in (1e-12, 1e-9, 1e-6, 1e-3, 1e-1):
        raw = {"geometry": {"kind": "rectangle", "size": [2.0, 1.0]}, "nodes": {"spacing": 0.1},
               "approximant": basis,
               "material": {"type": "linear-elastic", "youngs_modulus": E, "poisson_ratio": 0.3},
               "analysis": {"kinematics": "small"},
               "boundary": {"fixed": [{"on": {"edge": "left"}, "components": ["x"]},
                                      {"on": {"edge": "bottom"}, "components": ["y"]}]},
               "load": {"traction": [{"on": {"edge": "right"}, "vector": [strain * E, 0.0]}]}}
        try:
            sol = solve(build_problem(load_config(raw)))
            p = sol.problem; st = sol.steps[-1]
            x = p.discretisation.nodes
            u = p.node_shape.interpolate(st.coefficients)
            exact = strain * np.stack([x[:, 0], -0.3 * x[:, 1]], axis=1)
            err = np.abs(u - exact).max() / (2 * strain)
            row.append(f"{sum(s.iterations for s in sol.steps)} it, {err:.0e}")
        except Exception as exc:
            row.append(f"failed ({type(exc).__name__})")
    print(f"| {name} | " + " | ".join(row) + " |", flush=True)
