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

Targets: Brian2's runtime code generation (numpy, or cython) runs the
simulation loop in Python; cpp_standalone writes the whole network and loop
as a C++ project (--standalone-dir), compiles it with Brian2's default flags
and runs it. Times are reported apart, all measured on this machine:

  build_seconds        network construction in Python (every target)
  seconds              the simulation: runtime targets, wall time of
                       Network.run; cpp_standalone, the compiled binary's own
                       timer of its Network::run loop (Brian2 2.5's
                       results/last_run_info.txt, device._last_run_time: CPU
                       time by std::clock(), one thread, so wall time on an
                       idle core)
  codegen_compile_seconds  cpp_standalone only: code generation (in
                       Network.run and device.build) plus `make`, wall time
  compile_seconds      cpp_standalone only: the `make` part of it
  binary_seconds       cpp_standalone only: wall time of the whole binary
                       (loading its arrays, the simulation, writing results)

Prints one JSON line with these and the inferences/s of the simulation, and
writes the output spike counts.
"""
import argparse
import json
import os
import shutil
import time

import numpy as np

import san_common as sc


def build_network(b2, weights, biases, spikes):
    """The SAN on SPIKES as a Brian2 Network (see the module docstring)."""
    inferences, timesteps, inputs = spikes.shape
    layers = len(weights)
    epoch = timesteps + layers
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
    return net, monitor, inferences * epoch * b2.ms, epoch


PROJECT_MARK = ".brian2_san_project"


def fresh_project_dir(path):
    """An empty PATH for Brian2's project: created, or emptied only if this
    script made it (its mark file is there), never any other directory."""
    directory = os.path.abspath(path)
    if os.path.exists(directory) and os.listdir(directory):
        if not os.path.isfile(os.path.join(directory, PROJECT_MARK)):
            raise SystemExit(f"{directory}: --standalone-dir exists, is not empty and was not "
                             "made by brian2_san.py; give a new or empty directory")
        shutil.rmtree(directory)
    os.makedirs(directory, exist_ok=True)
    open(os.path.join(directory, PROJECT_MARK), "w").close()
    return directory


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--weights", required=True)
    p.add_argument("--bias", required=True)
    p.add_argument("--spikes", required=True, help="SPIKES.csv")
    p.add_argument("--out", required=True, help="COUNTS.csv: inference,count0,count1")
    p.add_argument("--target", default="numpy", choices=["numpy", "cython", "cpp_standalone"],
                   help="Brian2 runtime code generation target (cython needs python3-dev), or\n"
                        "cpp_standalone: Brian2's C++ standalone device (needs g++ and make)")
    p.add_argument("--standalone-dir", default=None,
                   help="cpp_standalone: the project directory Brian2 writes and compiles;\n"
                        "emptied first, so the compile is from scratch (required for it)")
    p.add_argument("--make-jobs", type=int, default=os.cpu_count() or 1,
                   help="cpp_standalone: parallel jobs of `make` (default: the cores);\n"
                        "the simulation itself runs on one thread")
    a = p.parse_args()
    if a.target == "cpp_standalone" and not a.standalone_dir:
        p.error("--target cpp_standalone needs --standalone-dir")
    if a.make_jobs < 1:
        p.error("--make-jobs must be at least 1")

    import brian2 as b2
    b2.BrianLogger.suppress_hierarchy("brian2")
    standalone = a.target == "cpp_standalone"
    if standalone:
        directory = fresh_project_dir(a.standalone_dir)
        b2.set_device("cpp_standalone", directory=directory, build_on_run=False)
        b2.prefs.devices.cpp_standalone.extra_make_args_unix = ["-j", str(a.make_jobs)]
        b2.prefs.devices.cpp_standalone.openmp_threads = 0
    else:
        b2.prefs.codegen.target = a.target
    b2.prefs.core.default_float_dtype = np.float32

    weights, biases = sc.load_san(a.weights, a.bias)
    spikes = sc.read_spikes(a.spikes, weights[0].shape[1])
    inferences = spikes.shape[0]

    built = time.perf_counter()
    b2.start_scope()
    net, monitor, duration, epoch = build_network(b2, weights, biases, spikes)
    built = time.perf_counter() - built

    info = {"inferences": int(inferences), "build_seconds": built}
    start = time.perf_counter()
    net.run(duration)
    if standalone:
        # Code generation happens in Network.run (code objects) and in
        # build (the project's files); then make, then the binary.
        b2.device.build(directory=directory, compile=True, run=True, clean=True,
                        with_output=False)
        total = time.perf_counter() - start
        if b2.device._last_run_completed_fraction != 1.0:
            raise SystemExit(f"{directory}: the standalone run stopped at "
                             f"{b2.device._last_run_completed_fraction:.3f} of its duration")
        timers = b2.device.timers
        info["seconds"] = b2.device._last_run_time
        info["binary_seconds"] = timers["run_binary"]
        info["compile_seconds"] = timers["compile"]["make"]
        info["codegen_compile_seconds"] = total - timers["run_binary"]
        info["compile_flags"] = " ".join(b2.prefs.codegen.cpp.extra_compile_args_gcc)
        info["timer"] = "Network::run, std::clock() (Brian2 last_run_info.txt)"
    else:
        info["seconds"] = time.perf_counter() - start
        info["timer"] = "Network.run, wall"
    info["inferences_per_second"] = inferences / info["seconds"]

    steps = np.round(np.asarray(monitor.t / b2.ms)).astype(np.int64)
    counts = np.zeros((inferences, weights[-1].shape[0]), np.int64)
    np.add.at(counts, (steps // epoch, np.asarray(monitor.i)), 1)
    sc.write_counts(a.out, counts)
    kind = "C++ standalone, one thread" if standalone else f"{a.target} target"
    info = {"simulator": f"Brian2 {b2.__version__} ({kind}, float32)", **info}
    print(json.dumps(info))


if __name__ == "__main__":
    main()
