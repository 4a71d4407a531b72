"""sddpg_loihi: compile spiking networks for Loihi and emulate them, from numpy.

    import sddpg_loihi as sl
    prog = sl.compile("w.p", "b.p")               # or "net.nir", "actor.pt", [(W, b), ...]
    res = sl.Emulator(prog).run(events)           # events: (samples, T, inputs) 0/1 spikes
    res.counts, res.trace, res.report["energy_uj_per_inference"]
    left, right = sl.Controller(prog).act(state)  # state: (24,) float probabilities
    sl.run_states(prog, states, timing="functional").actions  # states: (n, 24), batched

The same C++ libraries as the sddpgc and loihi-emu command lines, with the same
results and error messages: errors raise ValueError, FileNotFoundError,
PermissionError (a pickle that would run code), NotImplementedError or
RuntimeError; each carries the library's `status_code` name. Energy figures are
modelled (the profile is named in each report), host figures calibrated.
"""

from ._native import (
    Controller,
    Emulator,
    Program,
    RunResult,
    StatesResult,
    __version__,
    compile,
    run_states,
    verify,
)

__all__ = [
    "Controller",
    "Emulator",
    "Program",
    "RunResult",
    "StatesResult",
    "__version__",
    "compile",
    "run_states",
    "verify",
]
