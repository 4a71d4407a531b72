#!/usr/bin/python3
"""The SDDPG SAN (spec/SDDPG.md 1) in plain numpy, float32, all inferences of
SPIKES.csv as one batch: the simplest peer of our float reference.

  c(t) = d_c c(t-1) + W o_prev(t) + b
  v(t) = d_v v(t-1) (1 - o(t-1)) + c(t)
  o(t) = v(t) > V_th, every layer in the same timestep.

Prints one JSON line with the inferences/s of the simulation itself (file
reading excluded) and writes the output spike counts.
"""
import argparse
import json
import time

import numpy as np

import san_common as sc


def simulate(weights, biases, spikes):
    inferences, timesteps, _ = spikes.shape
    layers = len(weights)
    c = [np.zeros((inferences, w.shape[0]), np.float32) for w in weights]
    v = [np.zeros_like(x) for x in c]
    o = [np.zeros_like(x) for x in c]
    counts = [np.zeros_like(x, dtype=np.int64) for x in c]
    d_c, d_v, v_th = np.float32(sc.D_C), np.float32(sc.D_V), np.float32(sc.V_TH)
    for t in range(timesteps):
        previous = spikes[:, t, :].astype(np.float32)
        for k in range(layers):
            c[k] = d_c * c[k] + previous @ weights[k].T + biases[k]
            v[k] = d_v * v[k] * (np.float32(1) - o[k]) + c[k]
            o[k] = (v[k] > v_th).astype(np.float32)
            counts[k] += o[k].astype(np.int64)
            previous = o[k]
    return counts


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--weights", required=True)
    p.add_argument("--bias", required=True)
    p.add_argument("--spikes", required=True, help="SPIKES.csv")
    p.add_argument("--out", required=True, help="COUNTS.csv: inference,count0,count1")
    p.add_argument("--repeat", type=int, default=3, help="timed repetitions (best is reported)")
    a = p.parse_args()
    weights, biases = sc.load_san(a.weights, a.bias)
    spikes = sc.read_spikes(a.spikes, weights[0].shape[1])
    best = float("inf")
    for _ in range(a.repeat):
        start = time.perf_counter()
        counts = simulate(weights, biases, spikes)
        best = min(best, time.perf_counter() - start)
    sc.write_counts(a.out, counts[-1])
    print(json.dumps({"simulator": "numpy " + np.__version__ + " (float32, batched)",
                      "inferences": int(spikes.shape[0]), "seconds": best,
                      "inferences_per_second": spikes.shape[0] / best}))


if __name__ == "__main__":
    main()
