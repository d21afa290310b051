"""The solution: from a validated config to equilibrium, in load steps.

solver              builds the problem once from the config, then solves it in load steps
settings            the Newton solver's settings: the [solver] keys and its tuning values
scales              the length and stiffness the solver's unknowns are measured in
conditions          the constraint rows, Nitsche terms, loads and pressures of a problem
equilibrium         residual, total potential and tangent at given unknowns; the Newton system
records             what a solve returns and raises (step and attempt records, failures)
newton              the globalised Newton iteration of one increment (line search, trust region)
strategies          the rescues an increment, a step or a run may try, one class each
flat_start          the prestressed start of a flat spatial membrane under pressure
stepping            load stepping: adaptive increments, the secant predictor, cut-backs
arc_length          arc-length control (Crisfield's cylindrical method): paths past limit points
dynamic_relaxation  dynamic relaxation with kinetic damping (explicit, factorisation-free)
linear_solvers      sparse linear solvers for the Newton systems, behind one interface
cholmod             CHOLMOD's sparse Cholesky through whichever binding is installed
orderings           symmetric fill-reducing orderings (banded or minimum degree)
progress            progress on the terminal: one line per converged load step
determinacy         where an equilibrium does not determine the displacements (flat directions)
conditions          what the config's values prescribe: the essential conditions and the loads
adjoint             derivatives of the recorded outputs by the config's numbers, at a solution
curved              what a curved reference (3-D mesh) supports, the rest refused before work

The modules are imported by their full names (``tensionfield.solution.solver``); the package
re-exports nothing, so that importing one module does not import the others.  They import one
another without a cycle, from settings, records and equilibrium up through newton, strategies
stepping and arc_length to solver (tests/test_layout.py checks it).
"""
