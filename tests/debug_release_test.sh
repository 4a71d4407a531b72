#!/usr/bin/env bash
# Debug and Release builds compute the same thing: the same program bytes from
# sddpgc, byte-identical episodes.csv from nav-eval (emulator and float
# backends) for the same episodes and seed (docs/NAVIGATION.md), and the same
# ACTIONS.csv / REPORT.json from `loihi-emu run` (the batched engine, its
# default) and the same report from `sddpgc verify` on 200 states. Run by
# .ci/run's debug-release step; needs ../shared/reference/sddpg.
# Usage: tests/debug_release_test.sh DEBUG_BUILD_DIR RELEASE_BUILD_DIR SCRATCH_DIR
set -euo pipefail
debug=$1
release=$2
scratch=$3
reference=${SDDPG_REFERENCE_DIR:-$(dirname "$0")/../../shared/reference/sddpg}
world=$reference/training_worlds.world
weights=$reference/sddpg_bw_5_weights.p
bias=$reference/sddpg_bw_5_bias.p
for file in "$world" "$weights" "$bias"; do
  if [ ! -f "$file" ]; then
    echo "debug_release: reference data not found at $file (set SDDPG_REFERENCE_DIR)" >&2
    exit 1
  fi
done
rm -rf "$scratch"
mkdir -p "$scratch" "$scratch"/{debug,release}-{run,verify}
# Two episodes per environment: the short rooms and the long env 4 routes.
"$release/examples/nav/nav-eval" --world "$world" --generate all --count 2 --seed 11 \
  --episodes "$scratch/episodes_in.csv" -q
# 200 states, 24 input probabilities in steps of 1/100 (a fixed LCG).
awk 'BEGIN { printf "p0"; for (i = 1; i < 24; ++i) printf ",p%d", i; print ""; x = 7;
  for (n = 0; n < 200; ++n) {
    for (i = 0; i < 24; ++i) {
      x = (x * 1103515245 + 12345) % 2147483648
      printf "%s%.2f", (i ? "," : ""), (x % 101) / 100
    }
    print ""
  } }' >"$scratch/states.csv"
status=0
for build in debug release; do
  dir=$debug
  [ "$build" = release ] && dir=$release
  dir=$(cd "$dir" && pwd)
  "$dir/compiler/sddpgc" compile "$weights" "$bias" -o "$scratch/$build.lnet" -q
  "$dir/examples/nav/nav-eval" --world "$world" --episodes "$scratch/episodes_in.csv" \
    --model "$scratch/$build.lnet" --out "$scratch/$build-emu" --seed 5 -q
  "$dir/examples/nav/nav-eval" --world "$world" --episodes "$scratch/episodes_in.csv" \
    --backend float --checkpoint "$weights" "$bias" --out "$scratch/$build-float" --seed 5 -q
  # Run from the build's own folder on a same-named copy: REPORT.json
  # records the program's path.
  cp "$scratch/$build.lnet" "$scratch/$build-run/program.lnet"
  (cd "$scratch/$build-run" && "$dir/runtime/loihi-emu" run program.lnet --states ../states.csv \
    --seed 5 --timing functional --out actions.csv --report report.json -q)
  # verify exits 2 when a criterion fails (random states are harder than a
  # robot's; the report is written all the same), 1 on bad input; anything
  # but 0 and 2 is a fault.
  rc=0
  "$dir/compiler/sddpgc" verify "$scratch/$build.lnet" --checkpoint "$weights" "$bias" \
    --states "$scratch/states.csv" --json >"$scratch/$build-verify/verify.json" || rc=$?
  if [ "$rc" -ne 0 ] && [ "$rc" -ne 2 ]; then
    echo "debug_release: $build sddpgc verify exited $rc" >&2
    status=1
  fi
done
compare() {
  if cmp -s "$1" "$2"; then
    echo "debug_release: same: $(basename "$(dirname "$1")")/$(basename "$1")"
  else
    echo "debug_release: DIFFERENT: $1 and $2" >&2
    diff "$1" "$2" | head -n 20 >&2 || true
    status=1
  fi
}
compare "$scratch/debug.lnet" "$scratch/release.lnet"
compare "$scratch/debug-emu/episodes.csv" "$scratch/release-emu/episodes.csv"
compare "$scratch/debug-float/episodes.csv" "$scratch/release-float/episodes.csv"
compare "$scratch/debug-run/actions.csv" "$scratch/release-run/actions.csv"
compare "$scratch/debug-run/report.json" "$scratch/release-run/report.json"
compare "$scratch/debug-verify/verify.json" "$scratch/release-verify/verify.json"
rows=$(($(wc -l <"$scratch/release-emu/episodes.csv") - 1))
if [ "$rows" -ne 8 ]; then
  echo "debug_release: expected 8 episodes, got $rows" >&2
  status=1
fi
exit "$status"
