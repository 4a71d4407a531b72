"""Controller.act against `loihi-emu run --states`, and its allocations."""
import itertools
import sys
import tracemalloc

import numpy as np
import pytest

from conftest import read_actions_csv, read_json, robot_like_states, run, write_states_csv


def test_act_equals_loihi_emu_run_states(sl, loihi_emu, actor, tmp_path):
    states = robot_like_states(np.random.default_rng(21), 15)
    path, csv = tmp_path / "actor.lnet", tmp_path / "states.csv"
    actor.save(path)
    write_states_csv(csv, states)
    out, report = tmp_path / "a.csv", tmp_path / "r.json"
    run([loihi_emu, "run", path, "--states", csv, "--seed", "5", "--out", out, "--report", report, "-q"])
    _, rows = read_actions_csv(out)
    controller = sl.Controller(sl.Program.load(path), seed=5)
    for state, row in zip(states, rows):
        left, right = controller.act(state)
        assert (left, right) == (float(row["left_mps"]), float(row["right_mps"]))
        assert controller.last()["counts"] == (int(row["count0"]), int(row["count1"]))
    assert controller.report() == read_json(report)


def test_float64_and_strided_states_act_like_float32(sl, actor):
    states = robot_like_states(np.random.default_rng(22), 5)
    a, b = sl.Controller(actor, seed=3), sl.Controller(actor, seed=3)
    wide = np.zeros((5, 48), np.float64)
    wide[:, ::2] = states
    for k in range(5):
        assert a.act(states[k]) == b.act(wide[k, ::2])
        assert a.last() == b.last()


def test_out_of_range_inputs_are_clamped_and_counted(sl, actor):
    state = np.full(24, 0.5, np.float32)
    state[:3] = [np.nan, -1.0, 7.0]
    controller = sl.Controller(actor)
    controller.act(state)
    assert controller.last()["inputs_clamped"] == 3


def test_act_on_spikes_equals_the_emulator(sl, actor):
    rng = np.random.default_rng(23)
    events = (rng.random((6, 5, 24)) < 0.3).astype(np.uint8)
    counts = sl.Emulator(actor, timing="functional").run(events).counts
    controller = sl.Controller(actor, timing="functional")
    for n in range(6):
        controller.act_on_spikes(events[n])
        assert controller.last()["counts"] == tuple(counts[n])


def test_functional_timing_reports_no_chip_time(sl, loihi_emu, actor, tmp_path):
    # Not a modelled 0: None in last() and in the report, as run_states' report
    # and `loihi-emu run --timing functional` ("not modelled") have it.
    states = robot_like_states(np.random.default_rng(24), 4)
    functional, cycle = sl.Controller(actor, timing="functional"), sl.Controller(actor, timing="cycle")
    chip_us = []
    for state in states:
        assert functional.act(state) == cycle.act(state)
        assert functional.last()["chip_time_us"] is None
        assert functional.last()["chip_energy_uj"] == cycle.last()["chip_energy_uj"] > 0
        chip_us.append(cycle.last()["chip_time_us"])
        assert chip_us[-1] > 0
    assert functional.report()["time_us_per_inference"]["chip"] is None
    assert sl.run_states(actor, states, timing="functional").report == functional.report()
    assert cycle.report()["time_us_per_inference"]["chip"] == pytest.approx(sum(chip_us) / len(chip_us))
    path, csv = tmp_path / "actor.lnet", tmp_path / "states.csv"
    actor.save(path)
    write_states_csv(csv, states)
    printed = run([loihi_emu, "run", path, "--states", csv, "--timing", "functional"]).stdout
    assert "not modelled" in printed


def test_act_allocates_nothing_in_cpp(sl, actor):
    from sddpg_loihi._native import _testing

    controller = sl.Controller(actor, timing="cycle")
    state = np.full(24, 0.3, np.float32)
    as_float64 = state.astype(np.float64)
    controller.act(state)
    # The counter works: reading a program allocates.
    data = actor.to_bytes()
    assert _testing.count_allocations(lambda: sl.Program.from_bytes(data)) > 0
    assert _testing.count_allocations(lambda: [controller.act(state) for _ in range(200)]) == 0
    assert _testing.count_allocations(lambda: [controller.act(as_float64) for _ in range(200)]) == 0


def test_act_allocates_nothing_in_python_beyond_its_result(sl, actor):
    controller = sl.Controller(actor, timing="functional")
    state = np.full(24, 0.3, np.float32)
    for _ in range(10):
        controller.act(state)
    result = controller.act(state)
    result_bytes = sys.getsizeof(result) + sum(sys.getsizeof(x) for x in result)
    tracemalloc.start()
    try:
        base, _ = tracemalloc.get_traced_memory()
        tracemalloc.reset_peak()
        for _ in itertools.repeat(None, 2000):
            controller.act(state)
        current, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert current - base <= 0, "act() keeps Python memory from call to call"
    # At most one result is alive at a time: the peak over 2000 calls stays
    # below two results' bytes (104 each; the rest is interpreter
    # bookkeeping), where any per-call numpy temporary (>= 112 bytes of
    # header alone) or kept reference would exceed it.
    assert peak - base < 2 * result_bytes, (peak - base, result_bytes)
