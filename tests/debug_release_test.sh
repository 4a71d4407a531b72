#!/usr/bin/env bash
# Debug and Release builds compute the same thing: the same program bytes from
# sddpgc and byte-identical episodes.csv from nav-eval (emulator and float
# backends) for the same episodes and seed (docs/NAVIGATION.md). Run by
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
mkdir -p "$scratch"
# Two episodes per environment: the short rooms and the long env 4 routes.
"$release/examples/nav/nav-eval" --world "$world" --generate all --count 2 --seed 11 \
  --episodes "$scratch/episodes_in.csv" -q
status=0
for build in debug release; do
  dir=$debug
  [ "$build" = release ] && dir=$release
  "$dir/compiler/sddpgc" compile "$weights" "$bias" -o "$scratch/$build.lnet" -q
  "$dir/examples/nav/nav-eval" --world "$world" --episodes "$scratch/episodes_in.csv" \
    --model "$scratch/$build.lnet" --out "$scratch/$build-emu" --seed 5 -q
  "$dir/examples/nav/nav-eval" --world "$world" --episodes "$scratch/episodes_in.csv" \
    --backend float --checkpoint "$weights" "$bias" --out "$scratch/$build-float" --seed 5 -q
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
rows=$(($(wc -l <"$scratch/release-emu/episodes.csv") - 1))
if [ "$rows" -ne 8 ]; then
  echo "debug_release: expected 8 episodes, got $rows" >&2
  status=1
fi
exit "$status"
