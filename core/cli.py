"""The ``tensionfield`` command: run, check, plugins, sweep, sensitivity, plot, export.

Errors a user can cause print one message (no traceback) and exit with status 2; no output file
is left behind.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from .errors import TensionfieldError

EXIT_USER_ERROR = 2


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="tensionfield", description=__doc__.splitlines()[0])
    from . import __version__

    parser.add_argument("--version", action="version", version=f"tensionfield {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="solve a config and write the result (netCDF)")
    run.add_argument("config", help="TOML config file")
    run.add_argument("-o", "--output", help="result file (default: [output] file)")
    run.add_argument("-q", "--quiet", action="store_true",
                     help="no progress lines (they are shown only on a terminal anyway)")
    run.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                     help="override a config value (TOML syntax); repeatable")
    check = sub.add_parser("check", help="validate a config without solving")
    check.add_argument("config")
    check.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    sub.add_parser("plugins", help="list registered components by kind")
    sweep = sub.add_parser("sweep", help="run a parameter sweep in parallel (dask) into one "
                                         "netCDF dataset; rerun to resume")
    sweep.add_argument("sweep", help="sweep file (TOML: base, [axes], [record])")
    sweep.add_argument("-o", "--output", help="combined dataset (default: SWEEP.nc beside the "
                                              "sweep file); case files go to OUTPUT_cases/")
    sweep.add_argument("--workers", type=int, default=None,
                       help="worker processes of the local cluster (default: one per core)")
    sweep.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="use an existing dask cluster, e.g. tcp://10.0.0.5:8786")
    sweep.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                       help="override a value of the base config for every case; repeatable")
    sweep.add_argument("--retry-failed", action="store_true",
                       help="run failed cases again (finished ones are always kept)")
    sweep.add_argument("--rerun-stale", action="store_true",
                       help="recompute finished cases that another version of the code computed")
    sensitivity = sub.add_parser("sensitivity", help="sensitivity indices of a sampled sweep "
                                                     "(Sobol', Morris, RBD-FAST) per output")
    sensitivity.add_argument("sweep", help="the dataset of a sweep run with a [design]")
    sensitivity.add_argument("-o", "--output", help="indices dataset (netCDF; default: "
                                                    "SWEEP_indices.nc beside the sweep)")
    sensitivity.add_argument("--max-failed", type=float, default=None, metavar="FRACTION",
                             help="largest fraction of the estimator's blocks that failed "
                                  "cases may invalidate (default 0.05)")
    sensitivity.add_argument("--confidence", type=float, default=None, metavar="LEVEL",
                             help="level of the bootstrap intervals (default 0.95)")
    sensitivity.add_argument("--resamples", type=int, default=None,
                             help="bootstrap resamples (default 1000)")
    sensitivity.add_argument("--seed", type=int, default=None,
                             help="seed of the bootstrap (default: the design's seed + 1)")
    plot = sub.add_parser("plot", help="draw a result (state map, rays, β, displacement, "
                                       "stress), a sweep (a quantity against an axis) or "
                                       "sensitivity indices (bars, a panel per output)")
    plot.add_argument("result", help="result, sweep or indices dataset (netCDF)")
    plot.add_argument("--field", default=None,
                      help="result: state|beta1|beta2|rays|displacement|stress; sweep: a "
                           "recorded quantity, e.g. probe_displacement; indices: the outputs "
                           "to draw, comma-separated (default: all)")
    plot.add_argument("-o", "--output", required=True, help="figure file (.png, .pdf, .svg)")
    plot.add_argument("--step", type=int, default=-1, help="load step (default: the last)")
    plot.add_argument("--component", help="displacement: magnitude|x|y|z; stress: "
                                          "major|minor|xx|yy|xy")
    plot.add_argument("--deformed", action="store_true", default=None,
                      help="draw on the deformed shape")
    plot.add_argument("--scale", type=float, help="displacement magnification (default: auto)")
    plot.add_argument("--view", choices=("plan", "3d"), default="plan",
                      help="result: plan (default) or 3d, the deformed surface in a 3-D view at "
                           "true scale (state|rays|beta1|beta2|displacement)")
    plot.add_argument("--x", help="sweep: the axis along x")
    plot.add_argument("--hue", help="sweep: one line per value of this axis")
    plot.add_argument("--against", metavar="PARAM",
                      help="sampled sweep: the factor (config key) to draw against, a point per "
                           "run (default: a panel per factor)")
    plot.add_argument("--select", action="append", default=[], metavar="DIM=VALUE",
                      help="sweep: fix another dimension, e.g. probe=centre; repeatable")
    export = sub.add_parser("export", help="write a result as a VTU file for ParaView")
    export.add_argument("result", help="result dataset (netCDF)")
    export.add_argument("-o", "--output", required=True, help="VTU file")
    export.add_argument("--step", type=int, default=-1, help="load step (default: the last)")
    export.add_argument("--deformed", action="store_true",
                        help="points at the deformed positions X + u, the tension rays on the "
                             "deformed surface (default: the reference, for Warp By Vector)")
    return parser


def _open_result(path: str):
    import xarray as xr

    from .problem.schema import shown

    if not Path(path).exists():
        raise TensionfieldError(f"result file {shown(path)} does not exist")
    if not Path(path).is_file():
        raise TensionfieldError(f"result file {shown(path)} is not a regular file; give a "
                                f"result written by tensionfield run or sweep")
    try:
        with xr.open_dataset(path, engine="netcdf4") as ds:
            return ds.load()
    except PermissionError:
        raise TensionfieldError(f"result file {shown(path)} cannot be read (permission "
                                f"denied)") from None
    except (OSError, ValueError, RuntimeError):
        raise TensionfieldError(f"{shown(path)} is not a netCDF dataset (the file tensionfield "
                                f"run or sweep writes), or it is damaged; give a result "
                                f"file") from None


def _selection(items: list[str]) -> dict:
    out = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep:
            raise TensionfieldError(f"--select {item!r}: use DIM=VALUE, e.g. probe=centre")
        try:
            out[key] = float(text)
        except ValueError:
            out[key] = text
    return out


def _checked_result(args):
    """The result to draw or export, after checking the output path (not the result itself,
    no directory or device); a failed run's result is drawn with a warning."""
    from .output.safe_output import output_target

    from .output.export import check_result
    from .output.plotting import is_sweep
    from .problem.schema import shown

    from .output.index_plot import is_indices

    output_target(args.output, inputs=[args.result], what="output")
    ds = _open_result(args.result)
    if not is_sweep(ds) and not is_indices(ds):
        check_result(ds, shown(args.result))
    if ds.attrs.get("status") == "failed":
        print(f"warning: {args.result} holds the converged steps of a failed run "
              f"({ds.attrs.get('error', 'no message')[:200]})", file=sys.stderr)
    return ds


def _cmd_plot(args) -> int:
    from .output.index_plot import is_indices, plot_indices
    from .output.plotting import is_sweep, plot_result, plot_sweep
    from .output.sample_plot import is_sampled, plot_samples

    ds = _checked_result(args)
    if is_indices(ds):
        chosen = None if args.field is None else [o.strip() for o in args.field.split(",")]
        print(f"wrote {plot_indices(ds, args.output, chosen)}")
        return 0
    if args.field is None:
        raise TensionfieldError(f"give --field: for a {'sweep' if is_sweep(ds) else 'result'} "
                                f"the quantity to draw (e.g. --field "
                                f"{'probe_displacement' if is_sweep(ds) else 'state'})")
    if is_sweep(ds) and (is_sampled(ds) or args.against):
        path = plot_samples(ds, args.field, args.output, against=args.against, hue=args.hue,
                            select=_selection(args.select))
    elif is_sweep(ds):
        path = plot_sweep(ds, args.field, args.output, x=args.x, hue=args.hue,
                          select=_selection(args.select))
    elif args.view == "3d":
        from .output.surface import plot_surface

        path = plot_surface(ds, args.field, args.output, step=args.step,
                            component=args.component)
    else:
        path = plot_result(ds, args.field, args.output, step=args.step, deformed=args.deformed,
                           scale=args.scale, component=args.component)
    print(f"wrote {path}")
    return 0


def _cmd_export(args) -> int:
    from .output.export import export_vtu

    path = export_vtu(_checked_result(args), args.output, step=args.step,
                      deformed=args.deformed)
    print(f"wrote {path}")
    return 0


def _cmd_plugins(_args) -> int:
    from .plugin_framework.registry import KIND_TITLES, KINDS, get_registry

    registry = get_registry()
    notes = {"material": "  ([material] type; every wrinkle model relaxes every material)",
             "wrinkle_model": "  ([wrinkling] type)"}
    for kind in KINDS:
        print(f"{KIND_TITLES[kind]}s:{notes.get(kind, '')}")
        for entry in registry.entries(kind):
            print(f"  {entry.spec.name:<20} {entry.spec.description}  [{entry.source}]")
    return 0


def _announce_size(config) -> None:
    """An estimate of a large job's nodes and memory, before anything is built."""
    from .problem.geometry import LARGE_JOB_NODES, estimated_nodes, memory_estimate

    nodes = estimated_nodes(config["geometry"], config["nodes"])
    if nodes is not None and nodes >= LARGE_JOB_NODES:
        print(f"note: a large job: about {nodes:.3g} nodes, needing at least "
              f"{memory_estimate(nodes)} of memory", file=sys.stderr)


def _cmd_check(args) -> int:
    from .problem.config import load_config
    from .solution.solver import build_problem

    from .output.safe_output import config_output, failed_path, input_files, output_target

    config = load_config(args.config, args.set)
    # what run would refuse before any work: the [output] file (outside the config's folder, a
    # directory, a device, read-only, an input) and its .failed twin
    output = output_target(config_output(config), inputs=input_files(config),
                           what="[output] file")
    output_target(failed_path(output), inputs=input_files(config),
                  what="the failed-run file of [output] file")
    _announce_size(config)
    problem = build_problem(config)
    disc, info = problem.discretisation, problem.approximant.describe()
    a_min = "n/a" if info["a_min"] is None else f"{info['a_min']:.6g}"
    print(f"{args.config}: valid; {disc.n_nodes} nodes, {len(disc.triangles)} cells, "
          f"{info['name']} with {info['n_dofs']} dofs, support radius "
          f"{info['support_radius']:.6g}, a_min {a_min}")
    return 0


def _cmd_run(args) -> int:
    from .problem.config import load_config
    from .solution.records import IncrementFailed
    from .output.results import to_dataset, write_dataset
    from .solution.progress import StepProgress
    from .solution.solver import build_problem, method_summary, solve

    from .output.safe_output import config_output, failed_path, input_files, output_target

    start = time.perf_counter()
    config = load_config(args.config, args.set)
    # the output and the NAME.failed.nc of a failed run are checked before any work: not a
    # directory, device, FIFO or socket, not read-only, in a writable folder that exists, not
    # an input (the config, its mesh; a symlink is written through)
    inputs = input_files(config)
    output = output_target(config_output(config, args.output), inputs=inputs, what="output")
    output_target(failed_path(output), inputs=inputs, what="the failed-run file of the output")
    _announce_size(config)
    try:
        problem = build_problem(config)
        with StepProgress(problem.rule, enabled=False if args.quiet else None) as progress:
            solution = solve(problem, progress)
    except IncrementFailed as exc:
        # keep what converged: the file holds the converged steps, marked as incomplete
        # (to a file of its own: an existing complete result at the output is never replaced
        # by a partial one)
        if exc.solution is not None:
            ds = to_dataset(exc.solution)
            ds.attrs["status"] = "failed"
            ds.attrs["error"] = str(exc)
            partial = failed_path(output)
            write_dataset(ds, partial)
            print(f"wrote the {len(exc.solution.steps)} converged step(s) to {partial}"
                  + (f" ({output} is left as it was)" if output.exists() else ""),
                  file=sys.stderr)
        raise
    ds = to_dataset(solution)
    write_dataset(ds, output)
    last = solution.steps[-1]
    umax = float(abs(ds.displacement.isel(step=-1)).max())
    print(f"wrote {output}: {ds.sizes['node']} nodes, {ds.sizes['point']} integration points, "
          f"{len(solution.steps)} step(s), {last.iterations} iteration(s) in the last, "
          f"relative residual {last.residual_history[-1]:.2e}")
    print(f"  method: {method_summary(solution.problem)}")
    print(f"  max |displacement component| = {umax:.6g} {ds.displacement.attrs['units']}")
    print("  Newton iterations per step: " + ", ".join(str(int(k)) for k in ds.iterations.values)
          + (f" ({int(ds.cutbacks.sum())} cut-backs)" if int(ds.cutbacks.sum()) else ""))
    print(f"  linear solves: {ds.attrs.get('factorisations', 'not recorded')}")
    names = ds.strategy.attrs["flag_meanings"].split()
    print("  strategy per step: " + ", ".join(names[int(k)] for k in ds.strategy.values))
    if "area_fraction" in ds:
        f = ds.area_fraction.isel(step=-1).values
        print(f"  area fractions: taut {f[0]:.3f}, wrinkled {f[1]:.3f}, slack {f[2]:.3f}; "
              f"beta1 max {float(ds.beta1.isel(step=-1).max()):.4g}, beta2 max "
              f"{float(ds.beta2.isel(step=-1).max()):.4g}")
    if "derivative" in ds:
        meanings = ds.derivative_flag.attrs["flag_meanings"].split()
        flagged = [f"{o} ({meanings[int(f)]})" for o, f in
                   zip(ds.output.values, ds.derivative_flag.values) if int(f) != 0]
        print(f"  derivatives: {ds.sizes['output']} outputs by {ds.sizes['parameter']} "
              f"parameter(s), {ds.derivative.attrs['adjoint_solves']} adjoint solve(s), "
              f"`derivative(output, parameter)`"
              + (f"; flagged: {', '.join(flagged)}" if flagged else ""))
    if "displacement_determined" in ds:
        flag = ds.displacement_determined.isel(step=-1)
        free = int((flag == 0).sum())
        if int((flag == -1).sum()):
            print("  whether the answer determines the displacements could not be judged (the "
                  "tangent's null-space filter failed): `displacement_determined` is -1")
        elif free:
            print(f"  displacement not determined at {free} of {ds.sizes['node']} nodes: the "
                  f"relaxed energy is flat there (a slack zone, or wrinkles following one), so "
                  f"another equilibrium with the same stresses, reactions and energy moves "
                  f"them; `displacement_determined` marks them ([wrinkling] "
                  f"residual_stiffness > 0 selects one answer, at the price of a changed one)")
    if "area_ratio" in ds:
        folded = int(((ds.area_ratio.isel(step=-1) <= 0) & (ds.point_weight > 0)).sum())
        if folded:
            print(f"  folded over at {folded} of {ds.sizes['point']} integration points "
                  f"(det F <= 0, `area_ratio`): the in-plane map turns the membrane over "
                  f"there, at no cost in a relaxed state")
    for name in ds.constraint.values:
        r = ds.reaction.isel(step=-1).sel(constraint=name).values
        m = float(ds.reaction_moment.isel(step=-1).sel(constraint=name))
        print(f"  reaction {name}: ({', '.join(f'{v:.6g}' for v in r)}) "
              f"{ds.reaction.attrs['units']}, "
              f"moment {m:.6g} {ds.reaction_moment.attrs['units']}")
    for name in ds.probe.values:
        p = ds.probe_displacement.isel(step=-1).sel(probe=name).values
        print(f"  probe {name}: u = ({', '.join(f'{v:.6g}' for v in p)})")
    print("  time: " + ", ".join(f"{k} {v:.2f}s" for k, v in solution.timings.items())
          + f"; total {time.perf_counter() - start:.2f}s")
    if "solver_notes" in ds.attrs:
        print(f"note: {ds.attrs['solver_notes']}", file=sys.stderr)
    if "regularisation_effect" in ds.attrs:
        print(f"note: regularised answer: {ds.attrs['regularisation_effect']}", file=sys.stderr)
    return 0


def _cmd_sweep(args) -> int:
    from .sweeps import load_sweep, run_sweep
    from .sweeps.runner import check_case_folder, check_cluster, sweep_inputs

    from .output.safe_output import output_target

    given = args.output if args.output is not None else Path(args.sweep).with_suffix(".nc")
    output = output_target(given, inputs=[args.sweep], what="output")
    check_cluster(args.workers, args.scheduler)
    sweep = load_sweep(args.sweep, args.set)
    output_target(given, inputs=sweep_inputs(sweep), what="output")
    check_case_folder(output, inputs=sweep_inputs(sweep))
    ds = run_sweep(sweep, output, workers=args.workers, scheduler=args.scheduler,
                   retry_failed=args.retry_failed, rerun_stale=args.rerun_stale)
    for index in zip(*(ds.status.values == 1).nonzero()):
        where = ", ".join(f"{d}={ds[d].values[i]}" for d, i in zip(ds.status.dims, index))
        print(f"  failed: {where}: {ds.error.values[index]}", file=sys.stderr)
    return 0


def _cmd_sensitivity(args) -> int:
    from .output.safe_output import output_target
    from .sweeps import sensitivity as sa

    given = args.output if args.output is not None else \
        Path(args.sweep).with_name(Path(args.sweep).stem + "_indices.nc")
    output = output_target(given, inputs=[args.sweep], what="output")
    ds = _open_result(args.sweep)
    options = {k: v for k, v in (("max_failed", args.max_failed),
                                 ("conf_level", args.confidence),
                                 ("resamples", args.resamples), ("seed", args.seed))
               if v is not None}
    failed = [int(k) for k in (ds.status.values == 1).nonzero()[0]] if "status" in ds else []
    for k in failed[:10]:
        print(f"  failed: sample {k}: {str(ds.error.values[k])[:200]}", file=sys.stderr)
    indices = sa.sensitivity_indices(ds, name=args.sweep, **options)
    sa.write_indices(indices, output)
    for line in sa.summary_lines(indices):
        print(line)
    print(f"wrote {output}")
    return 0


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    handler = {"run": _cmd_run, "check": _cmd_check, "plugins": _cmd_plugins,
               "sweep": _cmd_sweep, "plot": _cmd_plot, "export": _cmd_export,
               "sensitivity": _cmd_sensitivity}[args.command]
    try:
        return handler(args)
    except TensionfieldError as exc:
        print(f"tensionfield {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        print("tensionfield: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away (``tensionfield plugins | head``): stop quietly, as the
        # standard tools do; point stdout at devnull so the interpreter's final flush is silent
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1


if __name__ == "__main__":
    sys.exit(main())
