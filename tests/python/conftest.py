"""Shared fixtures of the sddpg_loihi tests: the CLIs they compare against,
the published SDDPG checkpoint, and CSV writers for the CLIs' inputs.

Outside CI a missing prerequisite (a CLI not built, the reference data not
present) skips the test that needs it; with CI=true it fails, so CI never
passes by skipping.
"""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

SOURCE_DIR = Path(os.environ.get("SDDPG_SOURCE_DIR", Path(__file__).resolve().parents[2]))
BUILD_DIR = Path(os.environ.get("SDDPG_BUILD_DIR", SOURCE_DIR / "build"))
REFERENCE_DIR = Path(
    os.environ.get("SDDPG_REFERENCE_DIR", SOURCE_DIR.parent / "shared" / "reference" / "sddpg")
)
IN_CI = os.environ.get("CI") == "true"


def require(condition, what):
    if condition:
        return
    if IN_CI:
        pytest.fail(f"missing prerequisite: {what} (CI=true: failing instead of skipping)")
    pytest.skip(f"missing prerequisite: {what}")


def _tool(name, subdir):
    path = BUILD_DIR / subdir / name
    require(path.is_file(), f"{path} (build the {name} target)")
    return path


@pytest.fixture(scope="session")
def sddpgc():
    return _tool("sddpgc", "compiler")


@pytest.fixture(scope="session")
def loihi_emu():
    return _tool("loihi-emu", "runtime")


@pytest.fixture(scope="session")
def checkpoint():
    """The published SDDPG checkpoint (weights, bias) pickle pair, T = 5."""
    weights = REFERENCE_DIR / "sddpg_bw_5_weights.p"
    bias = REFERENCE_DIR / "sddpg_bw_5_bias.p"
    require(weights.is_file() and bias.is_file(), f"the SDDPG checkpoint in {REFERENCE_DIR}")
    return weights, bias


@pytest.fixture(scope="session")
def sl():
    import sddpg_loihi

    return sddpg_loihi


@pytest.fixture(scope="session")
def actor(sl, checkpoint):
    """The published checkpoint compiled with the default options."""
    return sl.compile(*checkpoint)


def run(cmd, expect_ok=True):
    """Runs a CLI; returns the CompletedProcess (text)."""
    result = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=600)
    if expect_ok and result.returncode != 0:
        raise AssertionError(f"{cmd} exited {result.returncode}: {result.stderr}")
    return result


def cli_error(result, command):
    """The message a CLI printed after '<command>: error: '."""
    assert result.returncode != 0, result
    prefix = f"{command}: error: "
    line = result.stderr.strip().splitlines()[-1]
    assert line.startswith(prefix), result.stderr
    return line[len(prefix):]


def write_spikes_csv(path, events):
    """SPIKES.csv for loihi-emu run --spikes: inference,t,i0..; t = 1..T."""
    samples, timesteps, inputs = events.shape
    lines = ["inference,t," + ",".join(f"i{i}" for i in range(inputs))]
    for n in range(samples):
        for t in range(timesteps):
            lines.append(f"{n},{t + 1}," + ",".join(str(int(v)) for v in events[n, t]))
    Path(path).write_text("\n".join(lines) + "\n")


def write_states_csv(path, states):
    """STATES.csv (header p0..): float32 values written so they read back exactly."""
    lines = [",".join(f"p{i}" for i in range(states.shape[1]))]
    for row in np.asarray(states, dtype=np.float32):
        lines.append(",".join(repr(float(v)) for v in row))
    Path(path).write_text("\n".join(lines) + "\n")


def read_actions_csv(path):
    rows = Path(path).read_text().strip().splitlines()
    header = rows[0].split(",")
    return header, [dict(zip(header, r.split(","))) for r in rows[1:]]


def read_json(path):
    return json.loads(Path(path).read_text())


def random_spikes(rng, samples, timesteps, inputs, rate=0.25):
    return (rng.random((samples, timesteps, inputs)) < rate).astype(np.uint8)


def robot_like_states(rng, count, inputs=24):
    """Input probabilities in [0, 1] with two decimals, as the host quantizes them."""
    return np.round(rng.random((count, inputs)), 2).astype(np.float32)


sys.path.insert(0, str(Path(__file__).parent))
