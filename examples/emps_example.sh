#!/usr/bin/env bash
# The EMPS example end to end, on the bundled real log (examples/data/emps/):
#  1. the linear-axis physical model on the full record with the benchmark's preprocessing,
#     --preset idim-ls (reproduces the published IDIM-LS fit: M 95.11, Fv 203.5, Fc 20.39, offset
#     -3.16, 4.08 %);
#  2. the physical model, PGNN-OP and the default PGNN (lambda = 0) trained on the first 70 % of
#     the record, early-stopped on the next 15 %, and evaluated on the last 15 % held out as one
#     contiguous block (--split block);
#  3. out/emps/report.json combining the runs (pgnn compare), and the figures.
# Usage: bash examples/emps_example.sh [path/to/pgnn] [output dir]   (make demo: build/examples/pgnn out/emps)
set -euo pipefail
PGNN=${1:-build/examples/pgnn}
OUT=${2:-out/emps}
HERE=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
DATA="$HERE/data/emps/emps_train.csv"
mkdir -p "$OUT"

# The benchmark's preprocessing: force = gtau * u (gtau = 35.15065188248547 N/V); q_meas filtered by a
# 4th-order Butterworth at 100 Hz forward and backward; 50 samples dropped at each edge; decimation by
# 10 through Matlab decimate()'s anti-alias filter, applied in parallel to the input and to the model's
# columns, sign(qd) included (docs/preprocessing.md). Exact sign in the Coulomb term (--v-eps 0, the default).
COMMON=(--data "$DATA" --time t --position q_meas --reference q_ref --input u --position-unit m
        --input-scale 35.15065188248547 --filter-order 4 --cutoff 100 --edge-samples 50 --decimate 10
        --features measured --model linear-axis)
BLOCK=(--split block --train 0.7 --validation 0.15 --test 0.15)
TRAIN=(--hidden 30,30 --learning-rate 1e-3 --batch-size 256 --patience 20 --max-iterations 30000 --seed 1)

echo "== 1. physical model on the full record (IDIM-LS reproduction)"
"$PGNN" fit "${COMMON[@]}" --preset idim-ls --method physical --train 1 --validation 0 --test 0 \
  --out "$OUT/physical_full.json" --plot "$OUT/plots/physical_full"

echo "== 2. held-out block: physical model, PGNN-OP (lambda 0.1), default PGNN (lambda 0)"
"$PGNN" fit "${COMMON[@]}" "${BLOCK[@]}" --method physical --out "$OUT/physical_block.json"
"$PGNN" fit "${COMMON[@]}" "${BLOCK[@]}" "${TRAIN[@]}" --method pgnn-op --lambda 0.1 \
  --out "$OUT/pgnn_op.json" --plot "$OUT/plots/pgnn_op"
"$PGNN" fit "${COMMON[@]}" "${BLOCK[@]}" "${TRAIN[@]}" --method pgnn-ls \
  --out "$OUT/pgnn_ls.json" --plot "$OUT/plots/pgnn_ls"

echo "== 3. summary"
"$PGNN" compare --baseline physical_full --out "$OUT/report.json" \
  --runs "physical_full=$OUT/physical_full.report.json,physical=$OUT/physical_block.report.json,pgnn-op=$OUT/pgnn_op.report.json,pgnn-ls=$OUT/pgnn_ls.report.json"
echo "EMPS example: wrote $OUT/report.json and the figures in $OUT/plots"
