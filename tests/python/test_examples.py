"""The examples in examples/python run and print their reports."""
import subprocess
import sys

import pytest

from conftest import SOURCE_DIR, run, robot_like_states, write_states_csv

EXAMPLES = SOURCE_DIR / "examples" / "python"


def _python(*args):
    return run([sys.executable, *args])


def test_sddpg_actor_example(tmp_path):
    import numpy as np

    states = tmp_path / "states.csv"
    write_states_csv(states, robot_like_states(np.random.default_rng(41), 8))
    out = _python(EXAMPLES / "sddpg_actor.py", "--states", states).stdout
    assert "8 inferences, T = 5" in out
    assert "uJ" in out and "modelled" in out and "core " in out


def test_nir_events_example(sddpgc, checkpoint, tmp_path):
    nir = tmp_path / "actor.nir"
    run([sddpgc, "export-nir", *checkpoint, "-o", nir, "-q"])
    plot = tmp_path / "energy.png"
    out = _python(EXAMPLES / "nir_events.py", nir, "--samples", "4", "--timesteps", "5", "--plot", plot).stdout
    assert "uJ per sample (chip, modelled)" in out
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        assert "no plot" in out
    else:
        assert plot.is_file() and plot.stat().st_size > 0
