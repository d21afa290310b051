"""Pure, vectorised numerical kernels shared by the kernel approximants and their plugins.

monomials     complete monomial bases in two variables and their derivatives
windows       compactly supported radial window functions ``phi(r)``
neighbours    neighbour search (a cell list of the nodes), returned as padded arrays
support       minimum supports: the smallest window radii with invertible moment matrices
compiled      the compiled (numba) loops of the neighbour search and the kernel data
threads       how many threads those loops run on, and whether chunks may run side by side
"""
