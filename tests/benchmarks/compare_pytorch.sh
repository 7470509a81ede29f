#!/bin/sh
# Side by side: pgnn (the bench_* programs of a build) and PyTorch (Debian python3-torch, Debian's own
# /usr/bin/python3, one thread, float64) on the same network, loss, optimizer, batch and data.
#   tests/benchmarks/compare_pytorch.sh [BUILD_DIR] [--quick] [--budget-s=SECONDS] [--seeds K [--seeds-only]]
# BUILD_DIR (default: build) must hold tests/benchmarks/bench_realtime and bench_training,
# built in Release (the benchmarks are always -O3 -march=native).
# --seeds K (K > 1) adds the lambda = 0 time-to-early-stop comparison over seeds 1..K (the seed
# sets the initial weights and the minibatch shuffle on both sides): per-seed validation losses and
# times, medians, the ratio of the median times, and a check that both sides compute the same
# validation loss. --seeds-only runs just that (no latency, step or default early-stop runs, so not
# the lambda = 0.1 PyTorch run capped at --budget-s), e.g.
#   tests/benchmarks/compare_pytorch.sh build --seeds 10 --seeds-only
set -eu
here=$(cd "$(dirname "$0")" && pwd)
build=build
case "${1:-}" in
  ""|--*) ;;
  *) build=$1; shift ;;
esac
py=/usr/bin/python3
if [ ! -x "$py" ]; then
  echo "compare_pytorch: $py (Debian's python3, with python3-torch) not found; nothing compared."
  exit 0
fi
exec "$py" "$here/compare_pytorch.py" --bin-dir "$build/tests/benchmarks" "$@"
