#!/usr/bin/env python3
"""A NIR network on event streams, with the modelled energy of each core.

    PYTHONPATH=build/python python3 examples/python/nir_events.py NET.nir [--plot energy.png]

Compiles a NIR graph (e.g. exported by snnTorch, Norse or Sinabs, or by
`sddpgc export-nir`), spreads it over several cores, runs random event
streams (samples, T, inputs) of 0/1 spikes through sddpg_loihi.Emulator, and
prints (or, with matplotlib, plots) the chip energy per core.
"""
import argparse

import numpy as np

import sddpg_loihi as sl


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("nir", help="the NIR graph (.nir, HDF5)")
    parser.add_argument("--timesteps", type=int, default=10, help="T, steps per sample")
    parser.add_argument("--samples", type=int, default=20)
    parser.add_argument("--rate", type=float, default=0.2, help="spike probability per input and step")
    parser.add_argument("--plot", help="write a bar chart of the energy per core here (needs matplotlib)")
    args = parser.parse_args()

    program = sl.compile(args.nir, timesteps=args.timesteps, placement="spread")
    print(program)
    rng = np.random.default_rng(1)
    events = (rng.random((args.samples, args.timesteps, program.num_inputs)) < args.rate).astype(np.uint8)
    result = sl.Emulator(program, timing="cycle", energy_profile="sanafe").run(events)

    print(f"output spike counts of the first samples:\n{result.counts[:3]}")
    report = result.report
    print(f"energy per sample: {report['energy_uj_per_inference']['total']:.3f} uJ "
          f"({report['energy_uj_per_inference']['basis']['chip']} chip + calibrated host)")
    cores = [c["core"] for c in report["per_core"]]
    energy = [c["energy_uj_per_inference"] for c in report["per_core"]]
    for core, uj in zip(cores, energy):
        print(f"  core {core:3d}: {uj:8.3f} uJ per sample (chip, modelled)")
    if args.plot:
        try:
            import matplotlib

            matplotlib.use("Agg")
            import matplotlib.pyplot as plt
        except ImportError:
            print("matplotlib is not installed (Debian python3-matplotlib): no plot")
            return
        fig, ax = plt.subplots(figsize=(6, 3))
        ax.bar([str(c) for c in cores], energy)
        ax.set_xlabel("core")
        ax.set_ylabel("uJ per sample (modelled)")
        ax.set_title(f"Chip energy per core, profile {report['energy_profile']}")
        fig.tight_layout()
        fig.savefig(args.plot)
        print(f"wrote {args.plot}")


if __name__ == "__main__":
    main()
