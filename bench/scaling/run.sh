#!/usr/bin/env bash
# Strong scaling matrix of issue 16 (docs/PERFORMANCE.md "Scaling"): the
# full-chip and the 8-chip synthetic programs at ~10 % activity, on 1 and 2
# threads and 1 and 2 MPI ranks. Run on an idle machine (timings are
# measured wall clock); about 4 minutes on 2 idle cores.
#   bench/scaling/run.sh [BUILD_DIR]    -> bench/scaling/results.jsonl + a table
set -euo pipefail
cd "$(dirname "$0")/../.."
BUILD=${1:-build}
BENCH=$BUILD/bench/scaling_bench
OUT=bench/scaling/results.jsonl
MPIRUN=(mpirun --oversubscribe --allow-run-as-root)
: >"$OUT"
for chips in 1 8; do
  steps=$([ "$chips" = 1 ] && echo 400 || echo 100)
  for timing in functional cycle; do
    "$BENCH" --chips "$chips" --threads 1 --steps "$steps" --timing "$timing" >>"$OUT"
    "$BENCH" --chips "$chips" --threads 2 --steps "$steps" --timing "$timing" >>"$OUT"
    if command -v mpirun >/dev/null; then
      "${MPIRUN[@]}" -np 2 "$BENCH" --chips "$chips" --threads 1 --steps "$steps" \
        --timing "$timing" >>"$OUT"
    fi
  done
done
# The full chip at a lower activity on one thread, so that bench/scaling/model.py
# can tell the per-compartment cost from the per-spike cost.
for timing in functional cycle; do
  "$BENCH" --chips 1 --threads 1 --steps 400 --timing "$timing" --weight-min -40 >>"$OUT"
done
python3 - "$OUT" <<'PY'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
base = {}
for r in rows:  # the first 1 x 1 row of each program and timing (10.8 % activity)
    if r["threads"] == 1 and r["ranks"] == 1:
        base.setdefault((r["chips"], r["timing"]), r["steps_per_s_measured"])
print("| chips | timing | threads x ranks | firing | steps/s (measured) | speed-up | efficiency "
      "| exchanged B/step | gathered B/step | engine MiB/rank | peak RSS MiB/rank |")
print("|---|---|---|---|---|---|---|---|---|---|---|")
for r in rows:
    n = r["threads"] * r["ranks"]
    s = r["steps_per_s_measured"] / base[(r["chips"], r["timing"])]
    pr = r["per_rank"]
    print(f'| {r["chips"]} | {r["timing"]} | {r["threads"]} x {r["ranks"]} | '
          f'{100 * r["firing_fraction"]:.1f} % | '
          f'{r["steps_per_s_measured"]:.1f} | {s:.2f} | {s / n:.2f} | '
          f'{r["exchange_bytes_per_step"]:.0f} | {r["gather_bytes_per_step"]:.0f} | '
          f'{max(p["engine_MiB"] for p in pr):.1f} | {max(p["peak_rss_MiB"] for p in pr):.1f} |')
PY
echo
python3 bench/scaling/model.py "$OUT"
