#!/usr/bin/env python3
"""The Pohoiki Beach / Pohoiki Springs model of docs/PERFORMANCE.md "Scaling".

Fits the per-compartment, per-spike, per-core and per-byte costs to the rows
bench/scaling/run.sh measured (bench/scaling/results.jsonl, one JSON line per
scaling_bench run), then models memory per rank and steps/s for 64 and 768
chips at 10 % activity on N machines. Every assumption that is not a
measurement is a named constant below and is printed with the tables.

    python3 bench/scaling/model.py [RESULTS.jsonl [MEMORY.jsonl]]

RESULTS.jsonl defaults to bench/scaling/results.jsonl; MEMORY.jsonl (rows for
the memory fit only, e.g. bench/scaling/memory.jsonl: short runs, whose
memory does not depend on how busy the machine is) defaults to RESULTS.jsonl.

Fits (least squares; "measured" = a row of results.jsonl):
  compute   1/steps_per_s of the 1 thread x 1 rank functional rows
            = a * compartments + b * spikes_per_step      (a, b >= 0)
  timing    1/steps_per_s(cycle) - 1/steps_per_s(functional), 1 x 1 rows,
            = c * cores  (the cycle-level model runs on rank 0 only)
  gather    the engine's format, 112 B per core + 4 B per spike per step,
            checked against gather_bytes_per_step of the 1 x 2 rows
  memory    engine_MiB of rank 0: 1 x 1 rows = whole + owned per chip,
            1 x 2 rows = whole + owned / 2 (the owned part is what a rank
            builds only for its own cores); peak_rss_MiB - engine_MiB of the
            1 x 1 rows per chip = the rest (the Program every rank reads, the
            allocator's slack).
Rows older than the compartments / spikes_per_step fields fall back to the
synthetic program's 1000 neurons per core (127 024 per chip) and
firing_fraction * compartments.
"""
import json
import math
import sys

# --- Assumptions (not measured here) -------------------------------------
ACTIVITY = 0.10               # fraction of compartments spiking per step
THREADS_PER_MACHINE = 16      # cores per machine, one rank per machine
LINK_BYTES_PER_S = 1.25e9     # 10 GbE per machine link, full duplex
LATENCY_S = 20e-6             # per collective stage (MPI over 10 GbE/TCP)
MESSAGES_PER_SPIKE = 2        # messages each spike sends to other cores
# Fraction of a spike's messages that leave its rank: uniform placement,
# (N - 1) / N. The synthetic chain sends far fewer (only at chip bounds).
BYTES_PER_MESSAGE = 4         # the exchange's message index (engine format)
COLLECTIVES_PER_STEP = {"broadcast": 2, "exchange": 2, "gather": 3}
MACHINES = [1, 4, 16, 64]
SYSTEMS = [("Pohoiki Beach", 64), ("Pohoiki Springs", 768)]
NEURONS_PER_CORE_FALLBACK = 1000  # MultiChipShape default, for old rows
# The engine's per-step gather to rank 0 (engine_distribution.cc), not assumed.
GATHER_BYTES_PER_CORE = 14 * 8    # kNumCounters uint64 counters
GATHER_BYTES_PER_SPIKE = 4


def load(path):
    rows = [json.loads(line) for line in open(path) if line.strip()]
    for r in rows:
        if "compartments" not in r:
            r["compartments"] = (r["cores"] - 2) * NEURONS_PER_CORE_FALLBACK + 26
        if "spikes_per_step" not in r:
            r["spikes_per_step"] = r["firing_fraction"] * r["compartments"]
    return rows


def lstsq2(xs, ys):
    """y = p*x0 + q*x1 through the origin, clamped to p, q >= 0."""
    s00 = sum(x[0] * x[0] for x in xs)
    s01 = sum(x[0] * x[1] for x in xs)
    s11 = sum(x[1] * x[1] for x in xs)
    t0 = sum(x[0] * y for x, y in zip(xs, ys))
    t1 = sum(x[1] * y for x, y in zip(xs, ys))
    det = s00 * s11 - s01 * s01
    if abs(det) > 1e-12 * max(s00 * s11, 1e-300):
        p = (t0 * s11 - t1 * s01) / det
        q = (s00 * t1 - s01 * t0) / det
        if p >= 0 and q >= 0:
            return p, q, "fitted"
    # Collinear rows (one activity level) or a negative coefficient: the
    # better of the two one-term fits.
    fits = []
    if s00 > 0:
        fits.append((t0 / s00, 0.0))
    if s11 > 0:
        fits.append((0.0, t1 / s11))
    def err(f):
        return sum((f[0] * x[0] + f[1] * x[1] - y) ** 2 for x, y in zip(xs, ys))
    p, q = min(fits, key=err)
    return p, q, "one term only (the rows do not separate the two)"


def pick(rows, **want):
    return [r for r in rows if all(r[k] == v for k, v in want.items())]


def fit(rows, memory_rows):
    f = {}
    base = pick(rows, threads=1, ranks=1, timing="functional")
    p, q, how = lstsq2([(r["compartments"], r["spikes_per_step"]) for r in base],
                       [1.0 / r["steps_per_s_measured"] for r in base])
    f["s_per_compartment_step"], f["s_per_spike"], f["compute_fit"] = p, q, how
    f["compute_rows"] = len(base)
    cyc = []
    for r in pick(rows, threads=1, ranks=1, timing="cycle"):
        for b in base:
            if b["chips"] == r["chips"] and abs(b["firing_fraction"] - r["firing_fraction"]) < 0.01:
                cyc.append((r["cores"], 1.0 / r["steps_per_s_measured"] -
                            1.0 / b["steps_per_s_measured"]))
                break
    f["s_per_core_timing"] = (sum(c * t for c, t in cyc) / sum(c * c for c, _ in cyc)
                              if cyc else 0.0)
    f["timing_rows"] = ", ".join(f"{t / c * 1e6:.1f} us/core at {c} cores" for c, t in cyc)
    # The gather's format is the engine's (engine_distribution.cc): per step
    # each rank sends its count (4 B), its spikes (4 B each) and its cores'
    # counters (8 B each). The measured bytes check it.
    two = pick(rows, threads=1, ranks=2, timing="functional")
    f["gather_bytes_per_core"] = GATHER_BYTES_PER_CORE
    f["gather_bytes_per_spike"] = GATHER_BYTES_PER_SPIKE
    ratios = [r["gather_bytes_per_step"] /
              (GATHER_BYTES_PER_CORE * r["cores"] + GATHER_BYTES_PER_SPIKE * r["spikes_per_step"] +
               4 * r["ranks"]) for r in two]
    f["gather_fit"] = ("engine format; measured / predicted " +
                       ", ".join(f"{x:.3f}" for x in ratios)) if ratios else "engine format"
    eff = [r for r in pick(rows, threads=2, ranks=1, timing="functional") if r["chips"] > 1]
    base8 = {r["chips"]: r for r in base}
    f["thread_efficiency"] = min(
        1.0, min(r["steps_per_s_measured"] / base8[r["chips"]]["steps_per_s_measured"] / 2
                 for r in eff)) if eff else 0.75
    # Memory per chip: whole (every rank) and owned (divided by the ranks).
    whole, owned, rest = [], [], []
    for one in pick(memory_rows, threads=1, ranks=1, timing="functional"):
        rest.append((one["per_rank"][0]["peak_rss_MiB"] - one["per_rank"][0]["engine_MiB"]) /
                    one["chips"])
        for two_r in pick(memory_rows, threads=1, ranks=2, timing="functional",
                          chips=one["chips"]):
            e1 = one["per_rank"][0]["engine_MiB"] / one["chips"]
            e2 = max(p["engine_MiB"] for p in two_r["per_rank"]) / one["chips"]
            o = max(0.0, 2 * (e1 - e2))
            owned.append(o)
            whole.append(e1 - o)
    f["MiB_per_chip_owned"] = max(owned) if owned else 0.0
    f["MiB_per_chip_whole"] = max(whole) if whole else 0.0
    f["MiB_per_chip_rest"] = max(rest) if rest else 0.0
    f["compartments_per_chip"] = max(r["compartments"] / r["chips"] for r in base)
    f["cores_per_chip"] = 128
    return f


def model(f, chips, n):
    comp = f["compartments_per_chip"] * chips
    cores = f["cores_per_chip"] * chips
    spikes = ACTIVITY * comp
    stages = math.ceil(math.log2(n)) if n > 1 else 0
    compute = (f["s_per_compartment_step"] * comp + f["s_per_spike"] * spikes) / (
        n * THREADS_PER_MACHINE * f["thread_efficiency"])
    if n == 1:
        exchange = gather = gather_out = command = 0.0
        sent_per_rank = 0.0
    else:
        leaving = MESSAGES_PER_SPIKE * spikes * (n - 1) / n
        sent_per_rank = (leaving * BYTES_PER_MESSAGE + 4 * THREADS_PER_MACHINE * (n - 1)) / n
        exchange = COLLECTIVES_PER_STEP["exchange"] * stages * LATENCY_S + \
            sent_per_rank / LINK_BYTES_PER_S
        gathered = (f["gather_bytes_per_core"] * cores + f["gather_bytes_per_spike"] * spikes) \
            * (n - 1) / n  # rank 0's own part stays in memory; the rest is incast on its link
        latency = COLLECTIVES_PER_STEP["gather"] * stages * LATENCY_S
        gather = latency + gathered / LINK_BYTES_PER_S
        gather_out = latency  # output-port spikes only: a few bytes a step
        command = COLLECTIVES_PER_STEP["broadcast"] * stages * LATENCY_S
    timing = f["s_per_core_timing"] * cores  # rank 0, serial
    owned = f["MiB_per_chip_owned"] * chips / n
    whole = f["MiB_per_chip_whole"] * chips
    rest = f["MiB_per_chip_rest"] * chips
    today = compute + exchange + gather + command
    return {
        "compute_ms": compute * 1e3, "exchange_ms": exchange * 1e3,
        "exchange_MB_per_rank": sent_per_rank / 1e6, "gather_ms": gather * 1e3,
        "timing_ms": timing * 1e3,
        "steps_per_s_functional": 1 / today,
        "steps_per_s_cycle": 1 / (today + timing),
        "steps_per_s_outputs_only": 1 / (compute + exchange + gather_out + command),
        "engine_GiB_per_rank": (owned + whole) / 1024,
        "peak_GiB_per_rank": (owned + whole + rest) / 1024,
    }


def main():
    path = sys.argv[1] if len(sys.argv) > 1 else "bench/scaling/results.jsonl"
    memory_path = sys.argv[2] if len(sys.argv) > 2 else path
    f = fit(load(path), load(memory_path))
    print(f"fit from {path} ({f['compute_rows']} compute rows; compute: {f['compute_fit']}; "
          f"gather: {f['gather_fit']}); memory from {memory_path}")
    print(f"  compute   {f['s_per_compartment_step'] * 1e9:.2f} ns per compartment-step + "
          f"{f['s_per_spike'] * 1e9:.1f} ns per spike (one thread, measured)")
    print(f"  timing    {f['s_per_core_timing'] * 1e6:.2f} us per core-step on rank 0 "
          f"(cycle-level model, measured; rows: {f['timing_rows']})")
    print(f"  gather    {f['gather_bytes_per_core']:.0f} B per core + "
          f"{f['gather_bytes_per_spike']:.0f} B per spike per step")
    print(f"  threads   efficiency {f['thread_efficiency']:.2f} (2 threads, 8 chips, measured; "
          f"assumed to hold for {THREADS_PER_MACHINE})")
    print(f"  memory    {f['MiB_per_chip_whole']:.1f} MiB per chip on every rank + "
          f"{f['MiB_per_chip_owned']:.1f} MiB per chip divided over the ranks (engine) + "
          f"{f['MiB_per_chip_rest']:.1f} MiB per chip of Program and slack (measured)")
    print(f"assumed: activity {ACTIVITY:.0%}, {THREADS_PER_MACHINE} threads and one rank per "
          f"machine, link {LINK_BYTES_PER_S / 1e9:.2f} GB/s, {LATENCY_S * 1e6:.0f} us per "
          f"collective stage (log2 N stages), {MESSAGES_PER_SPIKE} messages per spike of which "
          f"(N-1)/N leave the rank, {BYTES_PER_MESSAGE} B per message, collectives per step "
          f"{COLLECTIVES_PER_STEP}")
    print()
    print("| system | machines | compute ms | exchange ms (MB/rank) | gather to rank 0 ms | "
          "cycle timing ms (rank 0) | steps/s functional | steps/s cycle | "
          "steps/s gathering outputs only | engine GiB/rank | peak GiB/rank |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for name, chips in SYSTEMS:
        for i, n in enumerate(MACHINES):
            m = model(f, chips, n)
            label = (f"{name} ({chips} chips, "
                     f"{f['compartments_per_chip'] * chips / 1e6:.1f} M compartments)") if i == 0 else ""
            print(f"| {label} | {n} | {m['compute_ms']:.2f} | {m['exchange_ms']:.2f} "
                  f"({m['exchange_MB_per_rank']:.2f}) | {m['gather_ms']:.2f} | "
                  f"{m['timing_ms']:.1f} | {m['steps_per_s_functional']:.0f} | "
                  f"{m['steps_per_s_cycle']:.1f} | {m['steps_per_s_outputs_only']:.0f} | "
                  f"{m['engine_GiB_per_rank']:.2f} | {m['peak_GiB_per_rank']:.2f} |")


if __name__ == "__main__":
    main()
