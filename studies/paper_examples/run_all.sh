#!/usr/bin/env bash
# Every run recorded in README.md, in the order they were made: one JSON summary per run in
# results/ (summarise.py --json).  Run from anywhere; about 35 minutes on 2 cores in total.
# Each line is one command; the longest single runs are ~3-5 min (noted in README.md).
set -u
cd "$(dirname "$0")"
PY=${PYTHON:-python}
mkdir -p results
run() { tag=$1; shift; "$PY" summarise.py "$@" --json > "results/$tag.json" || { echo "$tag failed"; rm -f "results/$tag.json"; }; }
FEM='{"type": "fem", "order": 2}'
FEM1='{"type": "fem", "order": 1}'

# -- the four examples: ERKM coarse and fine, finite-element cross-checks -------------------------
run ex1_erkm_h50   triangle_apex_load.toml
run ex1_erkm_h25   triangle_apex_load.toml --set nodes.spacing=25
run ex1_fem2_h12.5 triangle_apex_load.toml --approximant "$FEM" --set nodes.spacing=12.5
run ex1_fem1_h12.5 triangle_apex_load.toml --approximant "$FEM1" --set nodes.spacing=12.5
run ex2_erkm_h50   triangle_apex_displacement.toml
run ex2_erkm_h25   triangle_apex_displacement.toml --set nodes.spacing=25
run ex2_fem2_h12.5 triangle_apex_displacement.toml --approximant "$FEM" --set nodes.spacing=12.5  # fails
run ex2_fem1_h12.5 triangle_apex_displacement.toml --approximant "$FEM1" --set nodes.spacing=12.5
run ex3_erkm_h25   square_corner_loads.toml
run ex3_erkm_h12.5 square_corner_loads.toml --set nodes.spacing=12.5
run ex3_fem2_h10   square_corner_loads.toml --approximant "$FEM" --set nodes.spacing=10
run ex4_erkm_h20   annulus_hub_torsion.toml
run ex4_erkm_h10   annulus_hub_torsion.toml --set nodes.spacing=10
run ex4_fem2_h7.5  annulus_hub_torsion.toml --approximant "$FEM" --set nodes.spacing=7.5

# -- what else was tried ---------------------------------------------------------------------------
V10='geometry.vertices=[[0.0,0.0],[1000.0,0.0],[505.0,990.0],[495.0,990.0]]'
T10='load.traction=[{name="apex",on={edge=2},vector=[0.0,10.0]}]'
P10='output.probes=[{name="apex",at=[500.0,990.0]},{name="mid_height",at=[500.0,500.0]},{name="quarter_height",at=[500.0,250.0]}]'
run s_ex1_patch10_erkm_h50 triangle_apex_load.toml --set "$V10" --set "$T10" --set "$P10"
run s_ex1_patch10_erkm_h25 triangle_apex_load.toml --set "$V10" --set "$T10" --set "$P10" --set nodes.spacing=25
run s_ex1_patch10_fem2_h10 triangle_apex_load.toml --set "$V10" --set "$T10" --set "$P10" --approximant "$FEM" --set nodes.spacing=10
run s_ex1_betacontinuous  triangle_apex_load.toml --set 'wrinkling.type="beta-continuous"'
run s_ex1_lagrange        triangle_apex_load.toml --set 'boundary.method="lagrange"'
run s_ex2_lagrange        triangle_apex_displacement.toml --set 'boundary.method="lagrange"'
run s_ex3_lagrange        square_corner_loads.toml --set 'boundary.method="lagrange"'
run s_ex4_lagrange        annulus_hub_torsion.toml --set 'boundary.method="lagrange"'
run s_ex1_vci             triangle_apex_load.toml --set 'integration.correction="vci"'
run s_ex2_vci             triangle_apex_displacement.toml --set 'integration.correction="vci"'  # fails
run s_ex3_vci             square_corner_loads.toml --set 'integration.correction="vci"'
run s_ex4_vci             annulus_hub_torsion.toml --set 'integration.correction="vci"'
run s_ex2_uy_free         triangle_apex_displacement.toml --set 'boundary.displacement=[{name="apex",on={edge=2},value=[2.0,0.0],components=["x"]}]'
run s_ex2_tol1e-8         triangle_apex_displacement.toml --set solver.tolerance=1e-8 --set solver.max_iterations=600
run s_ex1_line_search_on  triangle_apex_load.toml --set solver.line_search=true
for a in 1.0 2.0 3.0 4.0; do run s_ex3_support$a square_corner_loads.toml --set approximant.support=$a; done
run s_ex3_lagrange_h12.5  square_corner_loads.toml --set 'boundary.method="lagrange"' --set nodes.spacing=12.5
run s_ex3_P15             square_corner_loads.toml --scale-load 0.15
run s_ex2_uy_free_fem2    triangle_apex_displacement.toml --set 'boundary.displacement=[{name="apex",on={edge=2},value=[2.0,0.0],components=["x"]}]' --approximant "$FEM" --set nodes.spacing=25
VS='geometry.vertices=[[10.0,0.0],[490.0,0.0],[500.0,10.0],[500.0,490.0],[490.0,500.0],[10.0,500.0],[0.0,490.0],[0.0,10.0]]'
TS='load.traction=[{name="P_bottom_right",on={edge=1},normal=7.0710678118654755},{name="P_top_right",on={edge=3},normal=7.0710678118654755}]'
run s_ex3_chamfer10       square_corner_loads.toml --set "$VS" --set "$TS"

"$PY" make_tables.py
