"""Pure, vectorised numerical kernels shared by the approximant plugins."""
