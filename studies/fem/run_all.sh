#!/usr/bin/env bash
# Regenerates every CSV under docs/reference/ (one run at a time, one thread), then prints
# the tables of docs/reference/README.md. Run from the repository root:
#   bash studies/fem/run_all.sh [PYTHON]
# PYTHON defaults to .venv-fem/bin/python. Total: about 50 minutes of one core.
set -euo pipefail
PY=${1:-.venv-fem/bin/python}
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1
R=docs/reference
C=$R/convergence
mkdir -p "$R/diag" "$C"
fem() { "$PY" studies/fem/disc_fem.py "$@"; }
EL=(--material elastic)
H0=(--material j2 --sigma-y 0.4e6 --hardening 0)
H1=(--material j2 --sigma-y 0.4e6 --hardening 1e6)
H3=(--material j2 --sigma-y 0.4e6 --hardening 3e6)

# Reference results: finest mesh (level 3), 340 increments, mean-dilatation B-bar.
fem "${EL[@]}" --kinematics small   --out $R/disc_fem_elastic_small.csv    --diag $R/diag/disc_fem_elastic_small_diag.csv
fem "${EL[@]}" --kinematics updated --out $R/disc_fem_elastic_updated.csv  --diag $R/diag/disc_fem_elastic_updated_diag.csv
fem "${H0[@]}" --kinematics updated --out $R/disc_fem_j2_H0_updated.csv    --diag $R/diag/disc_fem_j2_H0_updated_diag.csv
fem "${H1[@]}" --kinematics updated --out $R/disc_fem_j2_H1MPa_updated.csv --diag $R/diag/disc_fem_j2_H1MPa_updated_diag.csv
fem "${H3[@]}" --kinematics updated --out $R/disc_fem_j2_H3MPa_updated.csv --diag $R/diag/disc_fem_j2_H3MPa_updated_diag.csv
fem "${H1[@]}" --kinematics small   --out $R/disc_fem_j2_H1MPa_small.csv   --diag $R/diag/disc_fem_j2_H1MPa_small_diag.csv

# Mesh convergence (levels 1 and 2; level 3 is the reference above).
for lv in 1 2; do
  fem "${EL[@]}" --kinematics updated --level $lv --out $C/disc_fem_elastic_updated_level$lv.csv
  fem "${H0[@]}" --kinematics updated --level $lv --out $C/disc_fem_j2_H0_updated_level$lv.csv
  fem "${H1[@]}" --kinematics updated --level $lv --out $C/disc_fem_j2_H1MPa_updated_level$lv.csv
done
# Locking: the same runs with sym grad du at every point instead of the B-bar.
fem "${EL[@]}" --kinematics small --volumetric standard --out $C/disc_fem_elastic_small_standard.csv
fem "${H0[@]}" --kinematics updated --level 2 --volumetric standard --out $C/disc_fem_j2_H0_updated_level2_standard.csv
# Increment size (level 2): 170 and 680 increments against the default 340.
fem "${H1[@]}" --kinematics updated --level 2 --steps 170 --out $C/disc_fem_j2_H1MPa_updated_level2_steps170.csv
fem "${H1[@]}" --kinematics updated --level 2 --steps 680 --out $C/disc_fem_j2_H1MPa_updated_level2_steps680.csv
# Stress rotation (polar rotation of each increment), level 2, against updated level 2.
fem "${EL[@]}" --kinematics rotated --level 2 --out $C/disc_fem_elastic_rotated_level2.csv
fem "${H1[@]}" --kinematics rotated --level 2 --out $C/disc_fem_j2_H1MPa_rotated_level2.csv

fem --report $R
