"""Emulator.run against `loihi-emu run --spikes` on the same explicit spikes."""
import os
import signal
import threading
import time

import numpy as np
import pytest

from conftest import random_spikes, read_actions_csv, read_json, run, write_spikes_csv


def _cli_run(loihi_emu, program_path, events, tmp_path, *flags):
    spikes = tmp_path / "spikes.csv"
    write_spikes_csv(spikes, events)
    out, report = tmp_path / "actions.csv", tmp_path / "report.json"
    run([loihi_emu, "run", program_path, "--spikes", spikes, "--out", out, "--report", report, "-q", *flags])
    _, rows = read_actions_csv(out)
    counts = np.array([[int(r["count0"]), int(r["count1"])] for r in rows])
    return counts, read_json(report)


@pytest.mark.parametrize(
    "timing,profile,reset",
    [("cycle", "sanafe", "staggered"), ("functional", "davies2018", "staggered"), ("cycle", "davies2018", "none")],
)
def test_counts_and_report_equal_loihi_emu(sl, loihi_emu, actor, tmp_path, timing, profile, reset):
    path = tmp_path / "actor.lnet"
    actor.save(path)
    events = random_spikes(np.random.default_rng(7), 12, 5, 24, rate=0.3)
    cli_counts, cli_report = _cli_run(
        loihi_emu, path, events, tmp_path, "--timing", timing, "--energy-profile", profile, "--reset", reset)
    result = sl.Emulator(sl.Program.load(path), timing=timing, energy_profile=profile, reset=reset).run(events)
    assert result.counts.shape == (12, 2) and result.counts.dtype == np.int32
    assert np.array_equal(result.counts, cli_counts)
    assert result.report == cli_report  # every figure, per_core included; the program path too
    assert len(result.report["per_core"]) == actor.num_cores


def test_trace_holds_the_output_spikes_of_each_window_step(sl, actor):
    events = random_spikes(np.random.default_rng(8), 6, 5, 24, rate=0.4)
    result = sl.Emulator(actor, timing="functional").run(events)
    assert result.trace.shape == (6, 5, 2) and result.trace.dtype == np.uint8
    assert set(np.unique(result.trace)) <= {0, 1}
    assert np.array_equal(result.trace.sum(axis=1), result.counts)


def test_each_run_starts_from_the_loaded_chip(sl, actor):
    events = random_spikes(np.random.default_rng(9), 5, 5, 24)
    emulator = sl.Emulator(actor)
    first, second = emulator.run(events), emulator.run(events)
    assert np.array_equal(first.counts, second.counts)
    assert first.report == second.report
    # And a run of a prefix gives that prefix's counts (staggered reset: no
    # state is carried from one inference to the next).
    assert np.array_equal(emulator.run(events[:2]).counts, first.counts[:2])


def test_input_dtypes_and_layouts_give_the_same_result(sl, actor):
    events = random_spikes(np.random.default_rng(10), 4, 5, 24)
    emulator = sl.Emulator(actor, timing="functional")
    expected = emulator.run(events).counts
    for variant in (events.astype(bool), events.astype(np.int64), events.astype(np.int8),
                    np.asfortranarray(events), events.astype(np.int32)[:, :, :].copy(order="F"),
                    memoryview(events)):
        assert np.array_equal(emulator.run(variant).counts, expected)
    padded = np.zeros((4, 5, 48), dtype=np.uint8)
    padded[:, :, ::2] = events
    assert np.array_equal(emulator.run(padded[:, :, ::2]).counts, expected)


def test_zero_samples(sl, actor):
    result = sl.Emulator(actor).run(np.zeros((0, 5, 24), dtype=np.uint8))
    assert result.counts.shape == (0, 2) and result.report["inferences"] == 0


def test_a_network_that_is_not_the_sddpg_actor(sl, loihi_emu, tmp_path):
    # 10 inputs -> 16 -> 3 outputs: a generic program. The CLI reads the first
    # two output counts (its ACTIONS.csv has two) and the same report.
    rng = np.random.default_rng(11)
    layers = [(rng.normal(0, 0.6, (16, 10)).astype(np.float32), rng.normal(0, 0.1, 16).astype(np.float32)),
              (rng.normal(0, 0.6, (3, 16)).astype(np.float32), np.zeros(3, np.float32))]
    program = sl.compile(layers, timesteps=8)
    assert (program.num_inputs, program.num_outputs, program.timesteps) == (10, 3, 8)
    events = random_spikes(rng, 20, 8, 10, rate=0.5)
    result = sl.Emulator(program).run(events)
    assert result.counts.shape == (20, 3) and result.trace.shape == (20, 8, 3)
    assert result.counts.sum() > 0, "the test network should spike"
    path = tmp_path / "net.lnet"
    program.save(path)
    cli_counts, cli_report = _cli_run(loihi_emu, path, events, tmp_path)
    assert np.array_equal(result.counts[:, :2], cli_counts)
    ours = dict(result.report)
    assert ours.pop("program") == program.name and cli_report.pop("program") == str(path)
    assert ours == cli_report


def test_one_output_network_runs(sl):
    # The C++ Controller needs two wheels; the Emulator runs any program.
    program = sl.compile([(np.full((1, 4), 2.0, np.float32), np.zeros(1, np.float32))])
    events = np.zeros((3, 5, 4), np.uint8)
    events[1] = 1
    counts = sl.Emulator(program).run(events).counts
    assert counts.shape == (3, 1)
    assert counts[0, 0] == 0 and counts[2, 0] == 0 and counts[1, 0] > 0


def test_ctrl_c_interrupts_between_samples(sl, actor):
    events = random_spikes(np.random.default_rng(12), 200000, 5, 24)
    emulator = sl.Emulator(actor, timing="cycle")
    timer = threading.Timer(0.3, lambda: os.kill(os.getpid(), signal.SIGINT))
    started = time.monotonic()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            emulator.run(events)
    finally:
        timer.cancel()
    # 200 000 cycle-timed inferences take minutes; the interrupt came at 0.3 s.
    assert time.monotonic() - started < 30


def test_the_gil_is_released_while_running(sl, actor):
    events = random_spikes(np.random.default_rng(13), 3000, 5, 24)
    emulator = sl.Emulator(actor, timing="cycle")
    worker = threading.Thread(target=emulator.run, args=(events,))
    ticks = 0
    worker.start()
    while worker.is_alive():
        ticks += 1
        time.sleep(0.001)
    worker.join()
    # With the GIL held for the whole run this thread could not tick at all
    # until the run ended.
    assert ticks > 10
