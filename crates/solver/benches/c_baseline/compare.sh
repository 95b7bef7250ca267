#!/usr/bin/env bash
# Issue 2's speed target, measured fairly on a shared machine: the solver (`wheelvib bench`)
# and the C dense 22x22 baseline run alternately, ROUNDS times, and each pair is compared by
# the median of its per-window (solver) and per-round (C) rates, so a busy neighbour slows
# both sides of a pair alike.
#   crates/solver/benches/c_baseline/compare.sh [ROUNDS] [WHEELVIB]
# WHEELVIB defaults to target/release/wheelvib (build it with `cargo build --release`).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
rounds="${1:-5}"
wheelvib="${2:-${CARGO_TARGET_DIR:-$here/../../../../target}/release/wheelvib}"
dense="$(mktemp -t wheelvib-dense.XXXXXX)"
trap 'rm -f "$dense"' EXIT
gcc -O3 -march=native "$here/dense.c" -lm -o "$dense"
ratios=()
for r in $(seq "$rounds"); do
  ours=$("$wheelvib" bench --no-pipeline --json --solver-s 100 |
    python3 -c 'import json,sys; print(json.load(sys.stdin)["solver_window_median_samples_per_s"])')
  c=$("$dense" | sed -n 's/.*median round \([0-9.]*\).*/\1/p')
  ratio=$(python3 -c "print(f'{$ours / ($c * 1e6):.2f}')")
  ratios+=("$ratio")
  printf 'round %d: solver %.2f M samples/s, C %.2f M samples/s (medians): %s x\n' \
    "$r" "$(python3 -c "print($ours / 1e6)")" "$c" "$ratio"
done
python3 -c "import statistics,sys; r=[float(x) for x in sys.argv[1:]]; print(f'median ratio {statistics.median(r):.2f} x (min {min(r):.2f}, max {max(r):.2f}) over {len(r)} pairs')" "${ratios[@]}"
