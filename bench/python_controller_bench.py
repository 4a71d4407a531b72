#!/usr/bin/env python3
"""Per-call overhead of sddpg_loihi.Controller.act from Python against the C++
runtime::Controller::Act (bench/controller_bench), on the same inputs.

    PYTHONPATH=build/python /usr/bin/python3 bench/python_controller_bench.py [CALLS] [STATES.csv]

Both time one call at a time with a monotonic wall clock (Python:
time.perf_counter_ns around act(); C++: steady_clock around Act()) on the
published SDDPG checkpoint compiled with the default options (T = 5, pack),
functional and cycle timing, and report median, p99 and maximum. Without
STATES.csv the script writes uniform random states (seed 1) to a temporary
file and gives the same file to controller_bench, so both see identical
inputs. Needs a Release build of controller_bench and the module. Run it on
an idle machine: the figures are measured wall clock.
"""
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import sddpg_loihi as sl

ROOT = Path(__file__).resolve().parents[1]
BUILD = Path(os.environ.get("SDDPG_BUILD_DIR", ROOT / "build"))
REFERENCE = Path(os.environ.get("SDDPG_REFERENCE_DIR", ROOT.parent / "shared" / "reference" / "sddpg"))


def percentiles(us):
    us = np.sort(np.asarray(us))
    return us[len(us) // 2], us[int(len(us) * 0.99)], us[-1]


def python_act_us(program, states, timing, calls):
    controller = sl.Controller(program, timing=timing)
    rows = [np.ascontiguousarray(s, dtype=np.float32) for s in states]
    act, clock = controller.act, time.perf_counter_ns
    for row in rows[:100]:
        act(row)  # warm-up
    out = np.empty(calls)
    count = len(rows)
    for i in range(calls):
        row = rows[i % count]
        start = clock()
        act(row)
        out[i] = (clock() - start) * 1e-3
    return percentiles(out)


def cpp_act_us(calls, states_csv):
    binary = BUILD / "bench" / "controller_bench"
    if not binary.is_file():
        sys.exit(f"{binary} not built: cmake --build build --target controller_bench")
    text = subprocess.run([str(binary), str(calls), str(states_csv)], check=True, capture_output=True,
                          text=True, env={**os.environ, "SDDPG_REFERENCE_DIR": str(REFERENCE)}).stdout
    figures = {}
    for line in text.splitlines():
        m = re.search(r"timing (\w+).*median ([\d.]+) us, p99 ([\d.]+) us, max ([\d.]+) us", line)
        if m:
            figures[m.group(1)] = tuple(float(x) for x in m.groups()[1:])
    return figures


def main():
    calls = int(sys.argv[1]) if len(sys.argv) > 1 else 100000
    program = sl.compile(REFERENCE / "sddpg_bw_5_weights.p", REFERENCE / "sddpg_bw_5_bias.p")
    with tempfile.TemporaryDirectory() as tmp:
        if len(sys.argv) > 2:
            states_csv = Path(sys.argv[2])
            states = np.loadtxt(states_csv, delimiter=",", skiprows=1, dtype=np.float32, ndmin=2)
            source = str(states_csv)
        else:
            states = np.random.default_rng(1).random((64, 24), dtype=np.float32)
            states_csv = Path(tmp) / "states.csv"
            header = ",".join(f"p{i}" for i in range(24))
            states_csv.write_text(header + "\n" + "\n".join(",".join(repr(float(v)) for v in s) for s in states) + "\n")
            source = "64 random states (seed 1)"
        cpp = cpp_act_us(calls, states_csv)
    print(f"Controller.act per call, published SDDPG actor T = 5, {source}, {calls} calls each "
          f"(measured wall clock, this machine)")
    for timing in ("functional", "cycle"):
        py = python_act_us(program, states, timing, calls)
        c = cpp[timing]
        print(f"  {timing:<10} C++ median {c[0]:.1f} us, p99 {c[1]:.1f}, max {c[2]:.1f} | Python median "
              f"{py[0]:.1f} us, p99 {py[1]:.1f}, max {py[2]:.1f} | Python overhead at the median "
              f"{py[0] - c[0]:+.1f} us ({100 * (py[0] / c[0] - 1):+.1f} %)")


if __name__ == "__main__":
    main()
