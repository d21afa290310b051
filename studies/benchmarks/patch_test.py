"""The linear patch test of every approximant under each recipe, measured (README, "Defaults").

A 2 x 1 rectangle, small strain, E = 1000, ν = 0.25: the left edge held by u = ε X (x only,
plus the lower-left corner in y), a uniform traction σ·n on the right edge that the exact field
``u = ε X`` (uniaxial stress σ = 1 along x) carries, free elsewhere.  Printed: the largest nodal
displacement error relative to the largest displacement, per approximant, node layout, spacing
and recipe (defaults, and ``recipe = "shaw-roy-2007"`` for the mesh-free bases).

    python studies/benchmarks/patch_test.py
"""

from __future__ import annotations

import numpy as np

from tensionfield.problem.config import load_config
from tensionfield.solution.solver import build_problem, solve

E, NU, SIGMA = 1000.0, 0.25, 1.0


def exact(X):
    return np.column_stack([SIGMA / E * X[:, 0], -NU * SIGMA / E * X[:, 1]])


def config(approximant, spacing, layout):
    return {
        "geometry": {"kind": "rectangle", "size": [2.0, 1.0]},
        "nodes": {"spacing": spacing, "layout": layout, "seed": 2},
        "approximant": approximant,
        "material": {"type": "linear-elastic", "youngs_modulus": E, "poisson_ratio": NU},
        "analysis": {"kinematics": "small"},
        "boundary": {"displacement": [
            {"on": {"edge": "left"}, "components": ["x"], "value": exact},
            {"on": {"point": [0.0, 0.0]}, "components": ["y"], "value": exact}]},
        "load": {"traction": [{"on": {"edge": "right"}, "vector": [SIGMA, 0.0]}]},
    }


def patch_error(approximant, spacing, layout) -> float:
    problem = build_problem(load_config(config(approximant, spacing, layout)))
    solution = solve(problem)
    u = problem.node_shape.interpolate(solution.steps[-1].coefficients)
    ue = exact(problem.discretisation.nodes)
    return float(np.abs(u - ue).max() / np.abs(ue).max())


CASES = [("fem P1", {"type": "fem", "order": 1}), ("fem P2", {"type": "fem", "order": 2})]
for name in ("erkm", "mls", "rkpm"):
    CASES.append((f"{name} (default)", {"type": name}))
    CASES.append((f"{name} shaw-roy-2007", {"type": name, "recipe": "shaw-roy-2007"}))
CASES.append(("erkm degree 1 shaw-roy-2007", {"type": "erkm", "degree": 1,
                                              "recipe": "shaw-roy-2007"}))

if __name__ == "__main__":
    spacings = (0.2, 0.1, 0.05)
    print(f"{'approximant':32s} {'layout':10s} " + " ".join(f"h={h:<9g}" for h in spacings))
    for label, approximant in CASES:
        for layout in ("grid", "scattered"):
            errors = []
            for h in spacings:
                try:
                    errors.append(f"{patch_error(dict(approximant), h, layout):.2e}")
                except Exception as exc:  # a failing case is a result too
                    errors.append(f"failed ({type(exc).__name__})")
            print(f"{label:32s} {layout:10s} " + " ".join(f"{e:11s}" for e in errors))
