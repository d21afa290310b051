"""The output: the result dataset, its files and its figures.

results       the result dataset (CF-conventional xarray) and its atomic netCDF writer
export        a result step as a ParaView (VTU) file, and the per-cell views figures share
plotting      figures of a result and of a sweep
index_plot    figures of sensitivity indices: bars with their intervals, a panel per output
sample_plot   figures of a sampled sweep: a quantity against its factors, a point per run
surface       a spatial membrane's deformed surface in a 3-D view (states, rays, β, displacement)
safe_output   output files written whole or not at all, and only where a file belongs

The modules are imported by their full names (``tensionfield.output.results``); the package
re-exports nothing, so that importing one module does not import the others.
"""
