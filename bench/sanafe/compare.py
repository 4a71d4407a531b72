#!/usr/bin/env python3
"""Re-runs our side of the SANA-FE peer comparison (docs/FIDELITY.md,
"Peer comparison: SANA-FE on the same SAN").

SANA-FE's figures are a peer's measurements, kept with their setup in
../shared/reference/sanafe/README.md (read, never copied). Ours: the published
T = 5 actor compiled as the reference deployment (--placement reference
--weight-rounding truncate --reference-decays), with sparse and with the
default (auto) synapse encoding, run by loihi-emu on closed-loop robot states
with the sanafe profile and cycle timing, for each reset policy. Chip energy
and chip time only (SANA-FE models no host). Prints a Markdown table.

  bench/sanafe/compare.py --build build --states robot_states.csv
"""
import argparse
import json
import os
import subprocess
import sys

# ../shared/reference/sanafe/README.md (uJ total, synaptic, neuron, network; chip us)
SANAFE = {
    "staggered": (12.25, 11.25, 0.62, 0.38, 434),
    "epoch": (16.46, None, None, None, 618),
    "none": (18.22, None, None, None, 685),
}


def run(cmd):
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"failed: {' '.join(cmd)}\n{r.stderr}")
    return r.stdout


def pct(ours, theirs):
    return "" if theirs is None else f" ({100.0 * (ours - theirs) / theirs:+.1f} %)"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--build", default="build")
    ap.add_argument("--states", required=True, help="closed-loop STATES.csv (nav-eval --record-states)")
    ap.add_argument("--reference", default=os.environ.get("SDDPG_REFERENCE_DIR",
                                                          "../shared/reference/sddpg"))
    ap.add_argument("--out", default=None, help="work directory (default BUILD/sanafe)")
    a = ap.parse_args()
    out = a.out or os.path.join(a.build, "sanafe")
    os.makedirs(out, exist_ok=True)
    sddpgc = os.path.join(a.build, "compiler", "sddpgc")
    emu = os.path.join(a.build, "runtime", "loihi-emu")
    pickles = [os.path.join(a.reference, "sddpg_bw_5_weights.p"),
               os.path.join(a.reference, "sddpg_bw_5_bias.p")]
    programs = {}
    for enc in ("sparse", "auto"):
        programs[enc] = os.path.join(out, f"reference_{enc}.lnet")
        run([sddpgc, "compile", *pickles, "--placement", "reference", "--weight-rounding",
             "truncate", "--reference-decays", "--synapse-encoding", enc, "-o", programs[enc], "-q"])
    print("| reset policy | | total uJ | synapses | neurons | network | chip us | spikes per layer |")
    print("|---|---|---|---|---|---|---|---|")
    for reset in ("staggered", "none", "epoch"):
        ref = SANAFE[reset]
        cells = [f"{v:.2f}" if v is not None else "" for v in ref[:4]]
        print(f"| {reset} | SANA-FE | {cells[0]} | {cells[1]} | {cells[2]} | {cells[3]} | {ref[4]} | |")
        for enc in ("sparse", "auto"):
            report = os.path.join(out, f"{reset}_{enc}.json")
            actions = os.path.join(out, f"{reset}_{enc}.csv")
            run([emu, "run", programs[enc], "--states", a.states, "--energy-profile", "sanafe",
                 "--timing", "cycle", "--reset", reset, "--report", report, "--out", actions,
                 "--trace-layers", "-q"])
            r = json.load(open(report))
            e = r["energy_uj_per_inference"]
            chip_us = r["time_us_per_inference"]["chip"]
            layers = []
            with open(actions) as f:
                header = f.readline().strip().split(",")
                idx = [i for i, h in enumerate(header) if h.startswith("layer")]
                sums = [0.0] * len(idx)
                n = 0
                for line in f:
                    v = line.strip().split(",")
                    for k, i in enumerate(idx):
                        sums[k] += float(v[i])
                    n += 1
                layers = [s / max(n, 1) for s in sums]
            label = "ours, sparse lists" if enc == "sparse" else "ours, default encoding"
            print(f"| {reset} | {label} | {e['chip']:.2f}{pct(e['chip'], ref[0])} | "
                  f"{e['synaptic_ops']:.2f}{pct(e['synaptic_ops'], ref[1])} | "
                  f"{e['compartment_updates']:.2f}{pct(e['compartment_updates'], ref[2])} | "
                  f"{e['spike_routing']:.2f}{pct(e['spike_routing'], ref[3])} | "
                  f"{chip_us:.0f}{pct(chip_us, ref[4])} | "
                  + " / ".join(f"{x:.1f}" for x in layers) + " |")


if __name__ == "__main__":
    main()
