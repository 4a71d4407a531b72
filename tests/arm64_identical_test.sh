#!/usr/bin/env bash
# The same inputs through the x86 `loihi-emu run` (X86_BUILD) and through
# runtime_replay (REPLAY...: the arm64 binary under qemu-aarch64, or the
# native one), compared byte for byte: ACTIONS.csv (counts, wheel speeds,
# per-layer spikes) and REPORT.json (every counter, modelled energy and chip
# time). The programs are the SDDPG reference actor (published checkpoint,
# two placements and roundings) and the project's own T = 5 actor, compiled by
# the x86 sddpgc; the inputs are robot states nav-eval records on generated
# episodes, and explicit spikes. Options cover both timing modes, both energy
# profiles, every reset policy, full-precision rates and action noise.
#
# Usage: tests/arm64_identical_test.sh X86_BUILD WORK_DIR REPLAY [ARGS...]
#   e.g. ... build build-arm64/tests/arm64_identical \
#            qemu-aarch64 -L /usr/aarch64-linux-gnu build-arm64/tests/runtime_replay
# Exit 0 when every pair is identical, 1 on any difference or failure, 77
# (CTest: skipped) when the reference data is missing outside CI.
set -euo pipefail
[ $# -ge 3 ] || { echo "usage: $0 X86_BUILD WORK_DIR REPLAY [ARGS...]" >&2; exit 1; }
x86=$(cd "$1" && pwd)
work=$2
shift 2
replay=("$@")
root=$(cd "$(dirname "$0")/.." && pwd)
ref=${SDDPG_REFERENCE_DIR:-$root/../shared/reference/sddpg}
if [ ! -f "$ref/sddpg_bw_5_weights.p" ]; then
  echo "arm64_identical: no SDDPG reference data at $ref" >&2
  [ "${CI:-}" = true ] && exit 1
  exit 77
fi
sddpgc=$x86/compiler/sddpgc
emu=$x86/runtime/loihi-emu
nav=$x86/examples/nav/nav-eval
for tool in "$sddpgc" "$emu" "$nav"; do
  [ -x "$tool" ] || { echo "arm64_identical: $tool missing (build the x86 tools first)" >&2; exit 1; }
done
pub=("$ref/sddpg_bw_5_weights.p" "$ref/sddpg_bw_5_bias.p")
own=("$root/examples/models/sddpg_t5_weights.p" "$root/examples/models/sddpg_t5_bias.p")

rm -rf "$work"
mkdir -p "$work"
cd "$work"
"$sddpgc" compile "${pub[@]}" -o pub_pack_round.lnet --placement pack --weight-rounding round \
  --timesteps 5 --no-source-provenance >/dev/null
"$sddpgc" compile "${pub[@]}" -o pub_reference_truncate.lnet --placement reference \
  --weight-rounding truncate --timesteps 5 --no-source-provenance >/dev/null
"$sddpgc" compile "${own[@]}" -o own.lnet --timesteps 5 --no-source-provenance >/dev/null
# Recorded robot states: the own actor driving 2 generated episodes per
# environment; the first 300 states keep the qemu runs short.
"$nav" --world "$ref/training_worlds.world" --generate all --count 2 --seed 7 \
  --episodes episodes.csv -q
"$nav" --world "$ref/training_worlds.world" --episodes episodes.csv --backend emulator \
  --model own.lnet --seed 3 --out nav --record-states recorded.csv -q
head -n 301 recorded.csv >states.csv
# Explicit spikes: 40 inferences x T = 5 steps x 24 inputs, a fixed LCG.
awk 'BEGIN {
  printf "inference,t"; for (i = 0; i < 24; i++) printf ",i%d", i; printf "\n";
  x = 12345;
  for (n = 0; n < 40; n++) for (t = 1; t <= 5; t++) {
    printf "%d,%d", n, t;
    for (i = 0; i < 24; i++) { x = (x * 69069 + 1) % 4294967296; printf ",%d", int(x / 65536) % 3 == 0 }
    printf "\n";
  } }' >spikes.csv
states=$(($(wc -l <states.csv) - 1))
[ "$states" -eq 300 ] || { echo "arm64_identical: expected 300 recorded states, got $states" >&2; exit 1; }

runs=(
  "pub_pack_round.lnet --states states.csv --seed 5 --timing cycle --energy-profile davies2018 --trace-layers"
  "pub_pack_round.lnet --states states.csv --seed 5 --timing functional --energy-profile sanafe --trace-layers"
  "pub_reference_truncate.lnet --states states.csv --seed 9 --timing cycle --energy-profile sanafe --reset none --full-precision-rates"
  "own.lnet --states states.csv --seed 3 --timing cycle --reset epoch --action-noise 0.05"
  "own.lnet --spikes spikes.csv --timing cycle --energy-profile sanafe --trace-layers"
)
failed=0
for i in "${!runs[@]}"; do
  read -r -a args <<<"${runs[$i]}"
  "$emu" run "${args[@]}" --out "x86_$i.csv" --report "x86_$i.json" -q
  "${replay[@]}" "${args[@]}" --out "replay_$i.csv" --report "replay_$i.json" -q
  rows=$(($(wc -l <"x86_$i.csv") - 1))
  # An empty or header-only file would compare equal without showing anything.
  if [ "$rows" -lt 40 ] || ! grep -q '"synaptic_ops"\|synaptic' "x86_$i.json"; then
    echo "arm64_identical: run $i: x86 output too small ($rows rows) or without counters" >&2
    failed=1
    continue
  fi
  for ext in csv json; do
    if cmp "x86_$i.$ext" "replay_$i.$ext"; then
      echo "identical: run $i ($rows inferences) $ext $(sha256sum <"x86_$i.$ext" | cut -c1-16): ${runs[$i]}"
    else
      echo "DIFFERENT: run $i $ext: ${runs[$i]}" >&2
      diff "x86_$i.$ext" "replay_$i.$ext" | head -n 10 >&2 || true
      failed=1
    fi
  done
done
[ "$failed" -eq 0 ] && echo "arm64_identical: ${#runs[@]} runs, ACTIONS.csv and REPORT.json identical"
exit "$failed"
