#!/usr/bin/env python3
"""Many inferences from Python, one at a time (batch=1) against the lanes of
the batched engine (the default batch=64), on recorded robot states.

    PYTHONPATH=build/python /usr/bin/python3 bench/python_batch_bench.py STATES.csv [REPEATS]

On the published SDDPG checkpoint compiled with the default options (T = 5),
it times, alternately batch=1 and batch=64, REPEATS times (default 5) each:
  run_states   sl.run_states(program, states, timing="functional"), the
               `loihi-emu run --states --timing functional` loop;
  Emulator.run sl.Emulator(program, timing="functional").run(events) on the
               states' Poisson spikes (numpy, seed 1, p = the state);
  verify       sl.verify(program, checkpoint=..., states=...), whose float
               reference networks run one at a time either way.
Each figure is the median wall clock of one call (time.perf_counter), so it
includes the call's own conversions; it checks the two batches agree. Run it
on an idle machine: the figures are measured wall clock.
"""
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

import sddpg_loihi as sl

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = Path(os.environ.get("SDDPG_REFERENCE_DIR", ROOT.parent / "shared" / "reference" / "sddpg"))


def read_states(path):
    rows = Path(path).read_text().strip().splitlines()[1:]
    return np.array([[float(v) for v in r.split(",")] for r in rows], dtype=np.float32)


def timed(call):
    start = time.perf_counter()
    result = call()
    return time.perf_counter() - start, result


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    states = read_states(sys.argv[1])
    repeats = int(sys.argv[2]) if len(sys.argv) > 2 else 5
    checkpoint = (REFERENCE / "sddpg_bw_5_weights.p", REFERENCE / "sddpg_bw_5_bias.p")
    program = sl.compile(*checkpoint)
    rng = np.random.default_rng(1)
    events = (rng.random((len(states), program.timesteps, program.num_inputs)) < states[:, None, :]).astype(
        np.uint8)
    emulator = sl.Emulator(program, timing="functional")
    cases = {
        "run_states": lambda b: sl.run_states(program, states, timing="functional", batch=b),
        "Emulator.run": lambda b: emulator.run(events, batch=b),
        "verify": lambda b: sl.verify(program, checkpoint=checkpoint, states=states, batch=b),
    }
    n = len(states)
    print(f"{n} recorded states, T = {program.timesteps}; median wall clock of {repeats} calls each "
          "(measured on this machine)")
    for name, call in cases.items():
        one_s, many_s = [], []
        for _ in range(repeats):  # alternately, so that drift hits both alike
            seconds, one = timed(lambda: call(1))
            one_s.append(seconds)
            seconds, many = timed(lambda: call(64))
            many_s.append(seconds)
        one_s, many_s = statistics.median(one_s), statistics.median(many_s)
        if name == "verify":
            assert one == many, "verify reports differ"
        else:
            assert np.array_equal(one.counts, many.counts) and one.report == many.report, name
        print(f"  {name:13s} batch=1 {one_s:7.3f} s ({n / one_s / 1e3:6.1f} k inferences/s)   "
              f"batch=64 {many_s:7.3f} s ({n / many_s / 1e3:6.1f} k inferences/s)   "
              f"{one_s / many_s:4.2f}x")


if __name__ == "__main__":
    main()
