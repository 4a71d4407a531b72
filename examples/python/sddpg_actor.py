#!/usr/bin/env python3
"""The SDDPG actor on robot states, one control step at a time, with its energy report.

    PYTHONPATH=build/python python3 examples/python/sddpg_actor.py [--states STATES.csv]

Compiles the SDDPG checkpoint (the repository's T = 5 model by default), drives
it through sddpg_loihi.Controller as a robot's 10 Hz loop would, and prints
the wheel commands and the modelled energy and time per inference. STATES.csv
is what `nav-eval --record-states` writes (header p0..p23, probabilities in
[0, 1]); without it the script makes random states.
"""
import argparse
from pathlib import Path

import numpy as np

import sddpg_loihi as sl

MODELS = Path(__file__).resolve().parents[1] / "models"


def read_states(path):
    return np.loadtxt(path, delimiter=",", skiprows=1, dtype=np.float32, ndmin=2)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--weights", default=MODELS / "sddpg_t5_weights.p", type=Path)
    parser.add_argument("--bias", default=MODELS / "sddpg_t5_bias.p", type=Path)
    parser.add_argument("--states", type=Path, help="STATES.csv (p0..p23); default: random")
    parser.add_argument("--count", type=int, default=50, help="random states to make")
    parser.add_argument("--energy-profile", default="davies2018", choices=["sanafe", "davies2018"])
    args = parser.parse_args()

    program = sl.compile(args.weights, args.bias)
    print(program)
    controller = sl.Controller(program, timing="cycle", energy_profile=args.energy_profile)
    if args.states:
        states = read_states(args.states)
    else:
        states = np.random.default_rng(1).random((args.count, controller.num_inputs), dtype=np.float32)
    for k, state in enumerate(states):
        left, right = controller.act(state)
        if k < 5:
            last = controller.last()
            print(f"state {k}: left {left:.3f} m/s, right {right:.3f} m/s "
                  f"(output spikes {last['counts']}, chip {last['chip_energy_uj']:.2f} uJ modelled)")

    report = controller.report()
    energy, time = report["energy_uj_per_inference"], report["time_us_per_inference"]
    print(f"\n{report['inferences']} inferences, T = {report['timesteps_per_inference']}")
    print("energy per inference (dynamic), uJ:")
    for key in ("synaptic_ops", "compartment_updates", "spike_routing", "barrier", "x86_host", "total"):
        print(f"  {key:<22}{energy[key]:10.3f}")
    print(f"  chip: {energy['basis']['chip']}\n  host: {energy['basis']['x86_host']}")
    print(f"time per inference: chip {time['chip']:.1f} us ({time['basis']['chip']}), "
          f"host {time['host']:.1f} us, {report['inferences_per_second']:.0f} inferences/s (modelled)")
    for core in report["per_core"]:
        print(f"  core {core['core']}: {core['energy_uj_per_inference']:.3f} uJ per inference (chip, modelled)")


if __name__ == "__main__":
    main()
