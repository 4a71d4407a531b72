"""sddpg_loihi.compile against `sddpgc compile` on the same inputs."""
import pickle

import numpy as np
import pytest

from conftest import read_json, run

OPTION_SETS = [
    ({}, []),
    ({"timesteps": 10, "placement": "spread"}, ["--timesteps", "10", "--placement", "spread"]),
    (
        {"weight_rounding": "truncate", "sign_mode": "mixed", "synapse_encoding": "dense"},
        ["--weight-rounding", "truncate", "--sign-mode", "mixed", "--synapse-encoding", "dense"],
    ),
    ({"placement": "reference", "reference_decays": True}, ["--placement", "reference", "--reference-decays"]),
    ({"scaling": "per-neuron", "threshold_profiles": 4}, ["--scaling", "per-neuron", "--threshold-profiles", "4"]),
]


@pytest.mark.parametrize("kwargs,flags", OPTION_SETS, ids=lambda v: str(v))
def test_save_writes_the_bytes_sddpgc_compile_writes(sl, sddpgc, checkpoint, tmp_path, kwargs, flags):
    weights, bias = checkpoint
    cli = tmp_path / "cli.lnet"
    run([sddpgc, "compile", weights, bias, "-o", cli, "-q", *flags])
    ours = tmp_path / "py.lnet"
    program = sl.compile(weights, bias, **kwargs)
    program.save(ours)
    assert ours.read_bytes() == cli.read_bytes()
    assert program.to_bytes() == cli.read_bytes()


def test_pair_as_tuple_and_path_objects(sl, checkpoint):
    weights, bias = checkpoint
    assert sl.compile((weights, bias)).to_bytes() == sl.compile(str(weights), str(bias)).to_bytes()


def test_compile_report_is_the_cli_report(sl, sddpgc, checkpoint, tmp_path):
    weights, bias = checkpoint
    run([sddpgc, "compile", weights, bias, "-o", tmp_path / "n.lnet", "-q", "--report", tmp_path / "r.json"])
    assert sl.compile(weights, bias).compile_report == read_json(tmp_path / "r.json")
    assert sl.Program.load(tmp_path / "n.lnet").compile_report is None


def _reference_arrays(checkpoint):
    # The published pickles hold plain lists of numpy arrays; Python's own
    # pickle reads them (trusted data here; the module's reader never runs code).
    weights, bias = checkpoint
    with open(weights, "rb") as f:
        w = pickle.load(f)
    with open(bias, "rb") as f:
        b = pickle.load(f)
    return [np.asarray(x) for x in w], [np.asarray(x) for x in b]


def test_numpy_arrays_compile_to_the_same_program_as_the_pickles(sl, sddpgc, checkpoint, tmp_path):
    w, b = _reference_arrays(checkpoint)
    cli = tmp_path / "cli.lnet"
    run([sddpgc, "compile", *checkpoint, "-o", cli, "-q", "--no-source-provenance"])
    expected = cli.read_bytes()
    pairs = sl.compile(list(zip(w, b)), source_provenance=False)
    assert pairs.to_bytes() == expected
    flat = [a for pair in zip(w, b) for a in pair]
    assert sl.compile(flat, source_provenance=False).to_bytes() == expected
    # Layout and dtype do not matter: Fortran-order float64 copies give the same program.
    converted = [(np.asfortranarray(x, dtype=np.float64), y.astype(np.float64)) for x, y in zip(w, b)]
    assert sl.compile(converted, source_provenance=False).to_bytes() == expected
    # A non-contiguous view (every element of a bigger array) too.
    strided = []
    for x, y in zip(w, b):
        big = np.zeros((x.shape[0], 2 * x.shape[1]), dtype=np.float32)
        big[:, ::2] = x
        strided.append((big[:, ::2], y))
    assert sl.compile(strided, source_provenance=False).to_bytes() == expected


def test_nir_file_compiles_as_sddpgc_compiles_it(sl, sddpgc, checkpoint, tmp_path):
    nir = tmp_path / "actor.nir"
    run([sddpgc, "export-nir", *checkpoint, "-o", nir, "-q"])
    cli = tmp_path / "cli.lnet"
    run([sddpgc, "compile", nir, "-o", cli, "-q", "--placement", "spread"])
    assert sl.compile(nir, placement="spread").to_bytes() == cli.read_bytes()
    assert sl.compile(str(nir), format="nir", placement="spread").to_bytes() == cli.read_bytes()


def test_summary_is_sddpgc_inspect_json(sl, sddpgc, actor, tmp_path):
    path = tmp_path / "n.lnet"
    actor.save(path)
    cli = __import__("json").loads(run([sddpgc, "inspect", path, "--json"]).stdout)
    ours = sl.Program.load(path).summary()
    assert ours == cli
    summary = actor.summary()
    # Hand-checked facts of the SDDPG actor: 24 inputs, 2 outputs, 4 layers
    # 24-256-256-256-2, T = 5, and per-core resources within Loihi's limits.
    assert summary["inputs"] == 24 and summary["outputs"] == 2
    assert [(l["inputs"], l["outputs"]) for l in summary["layers"]] == [
        (24, 256), (256, 256), (256, 256), (256, 2)]
    assert summary["schedule"]["timesteps"] == 5
    assert sum(c["compartments"] for c in summary["cores"]) >= 24 + 256 * 3 + 2
    assert all(c["compartments"] <= 1024 and c["input_axons"] <= 4096 for c in summary["cores"])


def test_program_properties(actor):
    assert (actor.num_inputs, actor.num_outputs, actor.timesteps) == (24, 2, 5)
    assert actor.num_cores == len(actor.summary()["cores"])
    assert actor.epoch_length > actor.timesteps
    assert "24 inputs" in repr(actor)
