#!/usr/bin/python3
"""Ours against the peer simulators on the same SAN, the same explicit input
spikes (T = 5), in one run: loihi-emu (functional and cycle timing), our float
reference, plain numpy, Brian2 (numpy target, and C++ standalone), plus the
DDPG actor on the CPU (bench/ddpg_bench) and this core's int8-row roofline
(bench/engine_bench) as an inferences/s ceiling. Writes OUT/peers.md (the
docs/PERFORMANCE.md table) and OUT/peers.json. Run through bench/peers/run,
which installs what it needs.

Every rate is measured on this machine in this run, of the simulation only:
file reading and network construction are excluded for every simulator, and
Brian2 C++ standalone's code generation and compile are measured and shown
apart. Ratios are of rates from the same run.
"""
import argparse
import json
import os
import platform
import re
import subprocess
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import san_common as sc  # noqa: E402


def run(cmd, **kw):
    r = subprocess.run(cmd, capture_output=True, text=True, **kw)
    if r.returncode != 0:
        raise SystemExit(f"failed ({r.returncode}): {' '.join(cmd)}\n{r.stdout}\n{r.stderr}")
    return r.stdout


def wall_rate(text):
    m = re.search(r"wall time: ([0-9.]+) s for (\d+) inferences", text)
    if not m:
        raise SystemExit("no wall time in:\n" + text)
    seconds, n = float(m.group(1)), int(m.group(2))
    return n / seconds


def median(values):
    values = sorted(values)
    mid = len(values) // 2
    return values[mid] if len(values) % 2 else (values[mid - 1] + values[mid]) / 2


def int8_roofline(engine_bench):
    """Median G synaptic ops/s of engine_bench's int8-row roofline kernel."""
    bench = json.loads(run([engine_bench, "--benchmark_filter=Roofline", "--benchmark_repetitions=3",
                            "--benchmark_format=json"]))
    names = sorted({b["name"] for b in bench["benchmarks"]})
    rates = [b["synaptic_ops_per_s"] for b in bench["benchmarks"]
             if "RooflineInt8" in b["name"] and b.get("run_type", "iteration") == "iteration"]
    if not rates:
        raise SystemExit(f"{engine_bench}: no RooflineInt8 benchmark with a synaptic_ops_per_s "
                         f"counter (it ran: {', '.join(names) or 'nothing'})")
    return median(rates)


def agreement(counts, reference):
    same = (counts == reference).all(axis=1)
    return {"identical_fraction": float(same.mean()),
            "differing_inferences": int((~same).sum()),
            "total_abs_count_difference": int(np.abs(counts - reference).sum())}


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--build", default="build")
    p.add_argument("--reference", default=os.path.join(HERE, "../../../shared/reference/sddpg"))
    p.add_argument("--out", default=None, help="default BUILD/peers")
    p.add_argument("--inferences", type=int, default=20000,
                   help="robot states (about 100 per generated episode) to simulate")
    p.add_argument("--brian2-inferences", type=int, default=None,
                   help="Brian2's numpy target is slow; it runs the first N of the same spikes\n"
                        "(default 1000, or all --inferences if fewer)")
    p.add_argument("--standalone-inferences", type=int, default=None,
                   help="Brian2 C++ standalone runs the first N (default: all --inferences)")
    p.add_argument("--seed", type=int, default=1)
    a = p.parse_args()
    if a.inferences < 1:
        p.error(f"--inferences must be at least 1, got {a.inferences}")
    brian2_n = min(1000, a.inferences) if a.brian2_inferences is None else a.brian2_inferences
    standalone_n = a.inferences if a.standalone_inferences is None else a.standalone_inferences
    for name, n in [("--brian2-inferences", brian2_n),
                    ("--standalone-inferences", standalone_n)]:
        if not 1 <= n <= a.inferences:
            p.error(f"{name} must be between 1 and --inferences ({a.inferences}), got {n}")
    build = os.path.abspath(a.build)
    ref = os.path.abspath(a.reference)
    out = os.path.abspath(a.out or os.path.join(build, "peers"))
    os.makedirs(out, exist_ok=True)
    weights, bias = os.path.join(ref, "sddpg_bw_5_weights.p"), os.path.join(ref, "sddpg_bw_5_bias.p")
    world = os.path.join(ref, "training_worlds.world")
    sddpgc = os.path.join(build, "compiler/sddpgc")
    emu = os.path.join(build, "runtime/loihi-emu")
    nav = os.path.join(build, "examples/nav/nav-eval")
    ddpg_bench = os.path.join(build, "bench/ddpg_bench")
    engine_bench = os.path.join(build, "bench/engine_bench")
    for tool in [sddpgc, emu, nav, engine_bench]:
        if not os.access(tool, os.X_OK):
            raise SystemExit(f"{tool}: not built (build the project into --build first)")

    # Realistic inputs: robot states recorded in closed loop (float SAN,
    # generated episodes of the 4 training worlds, enough of them for
    # --inferences at about 100 states each), Poisson-encoded once, here.
    lnet = os.path.join(out, "net.lnet")
    run([sddpgc, "compile", weights, bias, "-o", lnet, "-q"])
    episodes = os.path.join(out, "episodes.csv")
    per_world = max(10, -(-a.inferences // 350))  # 4 worlds x ~100 states, with a margin
    run([nav, "--world", world, "--generate", "all", "--count", str(per_world), "--seed",
         str(a.seed), "--episodes", episodes, "-q"])
    states_path = os.path.join(out, "states.csv")
    run([nav, "--world", world, "--episodes", episodes, "--backend", "float", "--checkpoint",
         weights, bias, "--out", os.path.join(out, "nav"), "--record-states", states_path, "-q"])
    states = np.loadtxt(states_path, delimiter=",", skiprows=1, dtype=np.float64)
    states = states[: a.inferences]
    if states.shape[0] < a.inferences:
        raise SystemExit(f"only {states.shape[0]} states recorded")
    rng = np.random.default_rng(a.seed)
    spikes = (rng.random((states.shape[0], 5, states.shape[1])) < states[:, None, :]).astype(np.uint8)
    spikes_path = os.path.join(out, "spikes.csv")
    sc.write_spikes(spikes_path, spikes)
    small_path = os.path.join(out, "spikes_brian2.csv")
    sc.write_spikes(small_path, spikes[: brian2_n])
    standalone_path = os.path.join(out, "spikes_brian2_standalone.csv")
    sc.write_spikes(standalone_path, spikes[:standalone_n])

    rows = []
    ref_counts_path = os.path.join(out, "reference.csv")
    text = run([emu, "reference", weights, bias, "--spikes", spikes_path, "--out", ref_counts_path])
    reference = sc.read_counts(ref_counts_path)
    rows.append({"simulator": "ours: float reference (loihi-emu reference)",
                 "inferences": len(reference), "inferences_per_second": wall_rate(text),
                 "vs_float_reference": agreement(reference, reference)})
    for timing in ["functional", "cycle"]:
        path = os.path.join(out, f"emulator_{timing}.csv")
        report = os.path.join(out, f"emulator_{timing}.json")
        text = run([emu, "run", lnet, "--spikes", spikes_path, "--timing", timing, "--out", path,
                    "--report", report])
        if timing == "functional":
            with open(report) as f:
                ops_per_inference = json.load(f)["counters_per_inference"]["synaptic_ops"]
        rows.append({"simulator": f"ours: loihi-emu run --timing {timing} (8-bit chip)",
                     "inferences": len(reference), "inferences_per_second": wall_rate(text),
                     "vs_float_reference": agreement(sc.read_counts(path), reference)})
    path = os.path.join(out, "numpy.csv")
    info = json.loads(run([sys.executable, os.path.join(HERE, "numpy_san.py"), "--weights", weights,
                           "--bias", bias, "--spikes", spikes_path, "--out", path]).splitlines()[-1])
    rows.append({"simulator": info["simulator"], "inferences": info["inferences"],
                 "inferences_per_second": info["inferences_per_second"],
                 "vs_float_reference": agreement(sc.read_counts(path), reference)})
    for target, spikes_in, extra in [
            ("numpy", small_path, []),
            ("cpp_standalone", standalone_path,
             ["--standalone-dir", os.path.join(out, "brian2_standalone")])]:
        path = os.path.join(out, f"brian2_{target}.csv")
        info = json.loads(run([sys.executable, os.path.join(HERE, "brian2_san.py"), "--weights",
                               weights, "--bias", bias, "--spikes", spikes_in, "--out", path,
                               "--target", target] + extra).splitlines()[-1])
        rows.append({"simulator": info["simulator"], "inferences": info["inferences"],
                     "inferences_per_second": info["inferences_per_second"],
                     "vs_float_reference": agreement(sc.read_counts(path),
                                                     reference[: info["inferences"]]),
                     "brian2": info})
    if os.path.exists(ddpg_bench):
        bench = json.loads(run([ddpg_bench, "--benchmark_format=json"],
                               env=dict(os.environ, SDDPG_REFERENCE_DIR=ref)))
        for b in bench["benchmarks"]:
            batch = b["name"].split("/")[-1]
            rows.append({"simulator": f"DDPG actor (ddpg.pt, Eigen float32), batch {batch}",
                         "inferences": None, "inferences_per_second": b["inferences_per_s"],
                         "vs_float_reference": None})

    roofline_ops = int8_roofline(engine_bench)
    rows.append({"simulator": "roofline (measured, not a simulator): bench/engine_bench "
                              f"int8 rows into int16, {roofline_ops / 1e9:.1f} G synaptic ops/s / "
                              f"{ops_per_inference:.0f} synaptic ops per inference (loihi-emu "
                              "functional, counted in this run)",
                 "inferences": None, "inferences_per_second": roofline_ops / ops_per_inference,
                 "vs_float_reference": None, "not_a_simulator": True,
                 "roofline_synaptic_ops_per_second": roofline_ops,
                 "synaptic_ops_per_inference": ops_per_inference})

    functional = rows[1]["inferences_per_second"]
    lines = [f"Measured on {platform.node()} ({platform.processor() or platform.machine()}, "
             f"{os.cpu_count()} cores) in one run of `bench/peers/run`, single-thread simulation, "
             f"{len(reference)} inferences (Brian2 numpy target: the first {brian2_n}; "
             f"Brian2 C++ standalone: the first {standalone_n}) of T = 5 explicit input spikes from "
             "closed-loop robot states. inferences/s: measured, simulation only (wall time; Brian2 "
             "C++ standalone: its binary's own Network::run timer, std::clock() CPU time of its "
             "one thread); compile: measured wall time, apart.",
             "",
             "| simulator | inferences | inferences/s (measured, simulation only) | "
             "speed of loihi-emu functional / this (measured ratio) | "
             "code generation + compile (measured, s) | "
             "output counts identical to our float reference |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        agree = r["vs_float_reference"]
        if agree is None:
            agree_text = "n/a (not a simulator)" if r.get("not_a_simulator") else "n/a (not spiking)"
        else:
            agree_text = (f"{100 * agree['identical_fraction']:.2f} % ({agree['differing_inferences']} "
                          f"differ, sum of count differences {agree['total_abs_count_difference']})")
        n = "" if r["inferences"] is None else str(r["inferences"])
        b2info = r.get("brian2", {})
        compile_text = (f"{b2info['codegen_compile_seconds']:.1f} (of it make "
                        f"{b2info['compile_seconds']:.1f})"
                        if "codegen_compile_seconds" in b2info else "")
        lines.append(f"| {r['simulator']} | {n} | {r['inferences_per_second']:.0f} | "
                     f"{functional / r['inferences_per_second']:.2f} | {compile_text} | "
                     f"{agree_text} |")
    table = "\n".join(lines) + "\n"
    with open(os.path.join(out, "peers.md"), "w") as f:
        f.write(table)
    with open(os.path.join(out, "peers.json"), "w") as f:
        json.dump(rows, f, indent=2)
    print(table)


if __name__ == "__main__":
    main()
