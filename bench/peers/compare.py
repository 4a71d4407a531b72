#!/usr/bin/python3
"""Ours against the peer simulators on the same SAN, the same explicit input
spikes (T = 5), in one run: loihi-emu (functional and cycle timing), our float
reference, plain numpy and Brian2, plus the DDPG actor on the CPU
(bench/ddpg_bench). Writes OUT/peers.md (the docs/PERFORMANCE.md table) and
OUT/peers.json. Run through bench/peers/run, which installs what it needs.

Every rate is measured wall time of the simulation on this machine; file
reading and network construction are excluded for every simulator.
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
    p.add_argument("--inferences", type=int, default=2000)
    p.add_argument("--brian2-inferences", type=int, default=1000,
                   help="Brian2 is slow; it runs the first N of the same spikes")
    p.add_argument("--seed", type=int, default=1)
    a = p.parse_args()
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

    # Realistic inputs: robot states recorded in closed loop (float SAN, 40
    # generated training-world episodes), Poisson-encoded once, here.
    lnet = os.path.join(out, "net.lnet")
    run([sddpgc, "compile", weights, bias, "-o", lnet, "-q"])
    episodes = os.path.join(out, "episodes.csv")
    run([nav, "--world", world, "--generate", "all", "--count", "10", "--seed", str(a.seed),
         "--episodes", episodes, "-q"])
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
    sc.write_spikes(small_path, spikes[: a.brian2_inferences])

    rows = []
    ref_counts_path = os.path.join(out, "reference.csv")
    text = run([emu, "reference", weights, bias, "--spikes", spikes_path, "--out", ref_counts_path])
    reference = sc.read_counts(ref_counts_path)
    rows.append({"simulator": "ours: float reference (loihi-emu reference)",
                 "inferences": len(reference), "inferences_per_second": wall_rate(text),
                 "vs_float_reference": agreement(reference, reference)})
    for timing in ["functional", "cycle"]:
        path = os.path.join(out, f"emulator_{timing}.csv")
        text = run([emu, "run", lnet, "--spikes", spikes_path, "--timing", timing, "--out", path])
        rows.append({"simulator": f"ours: loihi-emu run --timing {timing} (8-bit chip)",
                     "inferences": len(reference), "inferences_per_second": wall_rate(text),
                     "vs_float_reference": agreement(sc.read_counts(path), reference)})
    path = os.path.join(out, "numpy.csv")
    info = json.loads(run([sys.executable, os.path.join(HERE, "numpy_san.py"), "--weights", weights,
                           "--bias", bias, "--spikes", spikes_path, "--out", path]).splitlines()[-1])
    rows.append({"simulator": info["simulator"], "inferences": info["inferences"],
                 "inferences_per_second": info["inferences_per_second"],
                 "vs_float_reference": agreement(sc.read_counts(path), reference)})
    path = os.path.join(out, "brian2.csv")
    info = json.loads(run([sys.executable, os.path.join(HERE, "brian2_san.py"), "--weights", weights,
                           "--bias", bias, "--spikes", small_path, "--out", path]).splitlines()[-1])
    rows.append({"simulator": info["simulator"], "inferences": info["inferences"],
                 "inferences_per_second": info["inferences_per_second"],
                 "vs_float_reference": agreement(sc.read_counts(path),
                                                 reference[: info["inferences"]])})
    if os.path.exists(ddpg_bench):
        bench = json.loads(run([ddpg_bench, "--benchmark_format=json"],
                               env=dict(os.environ, SDDPG_REFERENCE_DIR=ref)))
        for b in bench["benchmarks"]:
            batch = b["name"].split("/")[-1]
            rows.append({"simulator": f"DDPG actor (ddpg.pt, Eigen float32), batch {batch}",
                         "inferences": None, "inferences_per_second": b["inferences_per_s"],
                         "vs_float_reference": None})

    functional = rows[1]["inferences_per_second"]
    lines = [f"Measured on {platform.node()} ({platform.processor() or platform.machine()}, "
             f"{os.cpu_count()} cores), single thread, {len(reference)} inferences "
             f"(Brian2: first {a.brian2_inferences}) of T = 5 explicit input spikes from "
             "closed-loop robot states; `bench/peers/run`.",
             "",
             "| simulator | inferences | inferences/s (measured) | speed of loihi-emu functional / this "
             "| output counts identical to our float reference |",
             "|---|---|---|---|---|"]
    for r in rows:
        agree = r["vs_float_reference"]
        agree_text = "n/a (not spiking)" if agree is None else (
            f"{100 * agree['identical_fraction']:.2f} % ({agree['differing_inferences']} differ, "
            f"sum of count differences {agree['total_abs_count_difference']})")
        n = "" if r["inferences"] is None else str(r["inferences"])
        lines.append(f"| {r['simulator']} | {n} | {r['inferences_per_second']:.0f} | "
                     f"{functional / r['inferences_per_second']:.2f} | {agree_text} |")
    table = "\n".join(lines) + "\n"
    with open(os.path.join(out, "peers.md"), "w") as f:
        f.write(table)
    with open(os.path.join(out, "peers.json"), "w") as f:
        json.dump(rows, f, indent=2)
    print(table)


if __name__ == "__main__":
    main()
