#!/usr/bin/env bash
# The paper's examples at the solver's defaults (issue 9): each example as configured but with
# its [solver] settings dropped (steps kept), and example 2 with every basis at its defaults
# (approximant type only, its integrator and boundary method, the default solver).  One JSON
# summary per run in results/defaults_*.json (summarise.py --json); tables: make_tables.py.
set -u
cd "$(dirname "$0")"
PY=${PYTHON:-python}
mkdir -p results
run() { tag=$1; shift; "$PY" summarise.py "$@" --json > "results/$tag.json" || { echo "$tag failed"; rm -f "results/$tag.json"; }; }

run defaults_ex1_erkm_h50 triangle_apex_load.toml --defaults solver
run defaults_ex2_erkm_h50 triangle_apex_displacement.toml --defaults solver
run defaults_ex3_erkm_h25 square_corner_loads.toml --defaults solver
run defaults_ex4_erkm_h20 annulus_hub_torsion.toml --defaults solver
for basis in '{"type": "fem", "order": 1}' '{"type": "fem", "order": 2}' '{"type": "mls"}' '{"type": "rkpm"}' '{"type": "erkm"}'; do
  name=$(echo "$basis" | "$PY" -c 'import json,sys; a=json.load(sys.stdin); print(a["type"] + str(a.get("order", "")))')
  run "defaults_ex2_${name}_h25" triangle_apex_displacement.toml --defaults all --approximant "$basis" --set nodes.spacing=25
done
