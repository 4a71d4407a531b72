#!/usr/bin/python3
"""The SDDPG SAN (spec/SDDPG.md 1) in Brian2, on the explicit spikes of
SPIKES.csv: a peer simulator, and an independent check of our float
reference (the same equations written by someone else's machinery).

Brian2 delivers a spike emitted at step s to its targets' update at step
s + 1, so the float model's "all layers in one timestep" becomes a pipeline:
layer k (0-based) updates only in its window, local steps k+1 .. k+T of each
inference's epoch of T + L steps (L layers), and holds c = v = 0 outside it.
Its bias is added only inside the window. Because every layer starts its
window from zero and sees exactly the T steps of spikes the float model
gives it, the spike counts are those of the float model; only the float
summation order differs (float32 here, as in our reference).

Prints one JSON line: inferences/s of the simulation (network construction
excluded; reported separately) and writes the output spike counts.
"""
import argparse
import json
import time

import numpy as np

import san_common as sc


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--weights", required=True)
    p.add_argument("--bias", required=True)
    p.add_argument("--spikes", required=True, help="SPIKES.csv")
    p.add_argument("--out", required=True, help="COUNTS.csv: inference,count0,count1")
    p.add_argument("--target", default="numpy", choices=["numpy", "cython"],
                   help="Brian2 code generation target (cython needs python3-dev)")
    a = p.parse_args()

    import brian2 as b2
    b2.prefs.codegen.target = a.target
    b2.prefs.core.default_float_dtype = np.float32
    b2.BrianLogger.suppress_hierarchy("brian2")

    weights, biases = sc.load_san(a.weights, a.bias)
    spikes = sc.read_spikes(a.spikes, weights[0].shape[1])
    inferences, timesteps, inputs = spikes.shape
    layers = len(weights)
    epoch = timesteps + layers

    built = time.perf_counter()
    b2.start_scope()
    b2.defaultclock.dt = 1 * b2.ms
    n_idx, t_idx, i_idx = np.nonzero(spikes)
    source = b2.SpikeGeneratorGroup(inputs, i_idx, (n_idx * epoch + t_idx) * b2.ms)
    groups, synapses = [], []
    previous = source
    for k, (w, b) in enumerate(zip(weights, biases)):
        g = b2.NeuronGroup(
            w.shape[0],
            """c : 1
               v : 1
               o : 1
               I : 1
               bias : 1 (constant)""",
            threshold="v > v_th", reset="o = 1",
            namespace={"v_th": sc.V_TH})
        g.bias = b
        # The window test uses the integer step number: t / dt is exact in ms.
        g.run_regularly(
            f"""step = int(t / dt + 0.5) % {epoch}
                active = int(step >= {k + 1}) * int(step <= {k + timesteps})
                c = active * ({sc.D_C} * c + I + bias)
                v = active * ({sc.D_V} * v * (1 - o) + c)
                o = 0
                I = 0""",
            when="groups")
        s = b2.Synapses(previous, g, "w : 1", on_pre="I_post += w")
        post, pre = np.nonzero(np.ones_like(w))
        s.connect(i=pre, j=post)
        s.w = w[post, pre]
        groups.append(g)
        synapses.append(s)
        previous = g
    monitor = b2.SpikeMonitor(groups[-1])
    net = b2.Network(source, *groups, *synapses, monitor)
    built = time.perf_counter() - built

    start = time.perf_counter()
    net.run(inferences * epoch * b2.ms)
    seconds = time.perf_counter() - start

    steps = np.round(np.asarray(monitor.t / b2.ms)).astype(np.int64)
    counts = np.zeros((inferences, weights[-1].shape[0]), np.int64)
    np.add.at(counts, (steps // epoch, np.asarray(monitor.i)), 1)
    sc.write_counts(a.out, counts)
    print(json.dumps({"simulator": f"Brian2 {b2.__version__} ({a.target} target, float32)",
                      "inferences": int(inferences), "seconds": seconds,
                      "build_seconds": built, "inferences_per_second": inferences / seconds}))


if __name__ == "__main__":
    main()
