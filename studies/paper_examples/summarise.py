"""Run the paper-example configs and print the quantities recorded in README.md.

    python studies/paper_examples/summarise.py CONFIG [--set section.key=value ...] [--scale-load F]
        [--out result.nc] [--json]

Prints, for the last load step: Newton iterations (linear solves) and cut-backs per step, the
area fractions (taut / wrinkled / slack), β1 and β2 at the integration points (and of the
projected nodal fields), β1 away from the singular patches (load / displacement / support
patches named in SINGULAR below), the probe displacements, the reactions and their sum, and the
wall time.  For the annulus it adds the hub torque and the tension-ray angles against the
small-rotation tension-field solution (Mansfield: rays tangent to a circle of radius c).

``--scale-load F`` multiplies every traction of the config by F (used for example 3, whose load the
paper does not give).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

import tensionfield as tf
from tensionfield.physics.references import hub_torsion
from tensionfield.problem.config import apply_overrides, load_config, read_toml
from tensionfield.solution.newton import IncrementFailed

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from provenance import provenance  # noqa: E402  (studies/provenance.py: the record's stamp)

#: centres of the patches where the load or the prescribed motion concentrates (per config stem)
SINGULAR = {
    "triangle_apex_load": [(500.0, 950.0)],
    "triangle_apex_displacement": [(500.0, 950.0)],
    "square_corner_loads": [(487.5, 12.5), (487.5, 487.5), (12.5, 12.5), (12.5, 487.5)],
    "annulus_hub_torsion": [],
}
EXCLUSION_RADII = (50.0, 100.0)


def summarise(ds, stem: str, wall: float) -> dict:
    last = ds.isel(step=-1)
    out = {"config": stem, "wall_s": round(wall, 1), "nodes": int(ds.sizes["node"]),
           "points": int(ds.sizes["point"]),
           "iterations": [int(k) for k in ds.iterations.values],
           "cutbacks": [int(k) for k in ds.cutbacks.values],
           "residual": float(last.residual_norm)}
    cfg = json.loads(ds.attrs["tensionfield_config"])
    if "residual_stiffness" in ds:
        # 0: the exact relaxed energy; else the solver regularised the run (its note says why)
        out["residual_stiffness"] = float(ds.residual_stiffness.max())
        out["solver_notes"] = ds.attrs.get("solver_notes", "")
    out["spacing"] = cfg["nodes"].get("spacing")
    out["approximant"] = {k: cfg["approximant"][k] for k in ("type", "degree", "order", "support")
                          if k in cfg["approximant"]}
    out["a_min"] = json.loads(ds.attrs["approximant"]).get("a_min")
    f = last.area_fraction.values
    out["fractions"] = {"taut": float(f[0]), "wrinkled": float(f[1]), "slack": float(f[2])}
    b1, b2 = last.beta1.values, last.beta2.values
    nb1, nb2 = last.nodal_beta1.values, last.nodal_beta2.values
    out["beta1_max"] = float(b1.max())
    out["beta1_max_at"] = [round(float(v), 1) for v in last.point_position.values[int(b1.argmax())]]
    out["nodal_beta1_max"] = float(nb1.max())
    out["beta2_max"] = float(b2.max())
    out["nodal_beta2_min"] = float(nb2.min())
    out["nodal_beta2_max"] = float(nb2.max())
    X = last.point_position.values
    Xn = last.reference_position.values
    for radius in EXCLUSION_RADII:
        keep = np.ones(len(X), bool)
        keep_n = np.ones(len(Xn), bool)
        for c in SINGULAR.get(stem, []):
            keep &= np.hypot(*(X - c).T) > radius
            keep_n &= np.hypot(*(Xn - c).T) > radius
        out[f"beta1_max_r>{radius:g}"] = float(b1[keep].max())
        out[f"nodal_beta1_max_r>{radius:g}"] = float(nb1[keep_n].max())
        out[f"beta2_max_r>{radius:g}"] = float(b2[keep].max())
        out[f"nodal_beta2_min_r>{radius:g}"] = float(nb2[keep_n].min())
    out["probes"] = {str(p): [float(v) for v in last.probe_displacement.sel(probe=p).values]
                     for p in ds.probe.values}
    out["reactions"] = {str(c): [float(v) for v in last.reaction.sel(constraint=c).values]
                        for c in ds.constraint.values}
    out["reaction_sum"] = [float(v) for v in last.reaction.sum("constraint").values]
    out["moments"] = {str(c): float(last.reaction_moment.sel(constraint=c))
                      for c in ds.constraint.values}
    if stem == "triangle_apex_displacement":
        # the paper: left side taut, right side wrinkled and slack
        left = X[:, 0] < 500.0
        w = last.point_weight.values
        out["mean_beta1_left"] = float(np.sum(w[left] * b1[left]) / np.sum(w[left]))
        out["mean_beta1_right"] = float(np.sum(w[~left] * b1[~left]) / np.sum(w[~left]))
        out["slack_fraction_right"] = float(np.sum(w[~left] * (last.state.values[~left] == 2))
                                            / np.sum(w))
    if stem == "annulus_hub_torsion":
        geo, mat = cfg["geometry"], cfg["material"]
        rot = cfg["boundary"]["rotation"][0]
        a, b = geo["inner_radius"], geo["outer_radius"]
        c, torque = hub_torsion(a, b, rot["angle_deg"], mat["youngs_modulus"] * mat["thickness"])
        r = np.hypot(X[:, 0], X[:, 1])
        psi = np.arctan2(X[:, 1], X[:, 0])
        zone = (r > 1.2 * a) & (r < 0.9 * b)
        sin_phi = np.abs(np.sin(last.tension_ray_angle.values[zone] - psi[zone]))
        out["torque_hub"] = out["moments"].get("hub")
        out["torque_mansfield"] = torque
        out["torque_error"] = out["torque_hub"] / torque - 1.0
        out["ray_error_mean_|sin(phi)-c/r|"] = float(np.mean(np.abs(sin_phi - c / r[zone])))
        out["mansfield_c"] = c
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("config", help="a TOML config, or (with --from-nc) a result file")
    parser.add_argument("--from-nc", action="store_true",
                        help="summarise an existing result file (its config stem is taken from "
                             "the file name up to the last '_')")
    parser.add_argument("--set", action="append", default=[])
    parser.add_argument("--scale-load", type=float, default=1.0)
    parser.add_argument("--approximant", help="replace the [approximant] table, as JSON, e.g. "
                        "'{\"type\": \"fem\", \"order\": 2}' (a cross-check run)")
    parser.add_argument("--defaults", choices=("solver", "all"),
                        help="what a user gets by omission: 'solver' drops the config's [solver] "
                             "settings but its steps; 'all' also its boundary method, its "
                             "[integration] and the approximant's options (each basis at its "
                             "defaults)")
    parser.add_argument("--out", help="also write the result (netCDF)")
    parser.add_argument("--json", action="store_true", help="print one JSON line only")
    args = parser.parse_args(argv)
    path = Path(args.config)
    if args.from_nc:
        import xarray as xr
        with xr.open_dataset(path) as ds:
            out = summarise(ds.load(), path.stem.rsplit("_", 1)[0], float("nan"))
        print(json.dumps(out) if args.json else "\n".join(f"{k}: {v}" for k, v in out.items()))
        return 0
    raw = apply_overrides(read_toml(path), args.set)
    for t in raw.get("load", {}).get("traction", []):
        for key in ("vector", "normal"):
            if key in t:
                t[key] = ([args.scale_load * v for v in t[key]] if isinstance(t[key], list)
                          else args.scale_load * t[key])
    if args.approximant:
        raw["approximant"] = json.loads(args.approximant)
    if args.defaults:
        solver = raw.get("solver", {})
        raw["solver"] = {k: solver[k] for k in ("steps", "load_factors") if k in solver}
    if args.defaults == "all":
        raw.pop("integration", None)
        raw.get("boundary", {}).pop("method", None)
        if not args.approximant:    # a given --approximant is the basis as meant (FEM order)
            raw["approximant"] = {"type": raw["approximant"]["type"]}
    config = load_config(raw, base_dir=path.resolve().parent)
    start = time.perf_counter()
    try:
        ds = tf.run(config, output=args.out)
    except IncrementFailed as exc:
        # a failure is a result too (the defaults study records which bases fail)
        out = {"config": path.stem, "failed": str(exc),
               "wall_s": round(time.perf_counter() - start, 1)}
    else:
        out = summarise(ds, path.stem, time.perf_counter() - start)
    out["provenance"] = provenance()
    out["set"] = args.set + ([f"approximant={args.approximant}"] if args.approximant else [])
    out["scale_load"] = args.scale_load
    out["defaults"] = args.defaults
    if args.json:
        print(json.dumps(out))
    else:
        for k, v in out.items():
            print(f"{k}: {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
