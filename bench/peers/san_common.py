"""Shared by the peer simulators: the SDDPG SAN's weights and the explicit
input spikes, read exactly as loihi-emu reads them.

The checkpoint pickles are loaded with Python's pickle module, as the
reference implementation does; only run this on files you trust (our C++
reader, formats/pickle_*.cc, is the one that is safe on untrusted input).
"""
import csv
import pickle

import numpy as np

V_TH = 0.5
D_C = 0.5
D_V = 0.75


def load_san(weights_path, bias_path):
    """Lists of float32 (out, in) weight matrices and (out,) biases."""
    with open(weights_path, "rb") as f:
        weights = [np.asarray(w, dtype=np.float32) for w in pickle.load(f)]
    with open(bias_path, "rb") as f:
        biases = [np.asarray(b, dtype=np.float32) for b in pickle.load(f)]
    return weights, biases


def read_spikes(path, inputs=24):
    """SPIKES.csv (header inference,t,i0..) -> uint8 array (inferences, T, inputs)."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    if header[:2] != ["inference", "t"] or len(header) != inputs + 2:
        raise SystemExit(f"{path}: header must be inference,t,i0..i{inputs - 1}")
    data = np.array(body, dtype=np.int64)
    inferences = int(data[:, 0].max()) + 1
    timesteps = int(data[:, 1].max())
    spikes = np.zeros((inferences, timesteps, inputs), dtype=np.uint8)
    spikes[data[:, 0], data[:, 1] - 1] = data[:, 2:]
    return spikes


def write_spikes(path, spikes):
    inferences, timesteps, inputs = spikes.shape
    with open(path, "w", newline="") as f:
        f.write("inference,t," + ",".join(f"i{i}" for i in range(inputs)) + "\n")
        for n in range(inferences):
            for t in range(timesteps):
                f.write(f"{n},{t + 1}," + ",".join(str(int(v)) for v in spikes[n, t]) + "\n")


def read_counts(path):
    """ACTIONS.csv -> int array (inferences, 2) of output spike counts."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return np.array([[int(r["count0"]), int(r["count1"])] for r in rows], dtype=np.int64)


def write_counts(path, counts):
    with open(path, "w", newline="") as f:
        f.write("inference,count0,count1\n")
        for n, (a, b) in enumerate(counts):
            f.write(f"{n},{int(a)},{int(b)}\n")
