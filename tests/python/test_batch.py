"""Many samples in the lanes of the batched engine (batch=, issue 18): the
results of Emulator.run and verify must be those of one sample at a time,
and of the CLIs run one at a time (--batch 1)."""
import json

import numpy as np
import pytest

from conftest import random_spikes, read_actions_csv, read_json, robot_like_states, run, write_spikes_csv, \
    write_states_csv
from test_nir_events import CHIP_V, FIVE_STEPS, SCALE, _lif_li_graph, _read_float_csv, _write_events_csv


def _same_result(a, b):
    assert np.array_equal(a.counts, b.counts)
    assert np.array_equal(a.trace, b.trace)
    assert a.report == b.report
    if a.readout is None:
        assert b.readout is None and b.readout_trace is None
    else:
        assert np.array_equal(a.readout, b.readout)
        assert np.array_equal(a.readout_trace, b.readout_trace)


def test_batched_run_equals_one_at_a_time_and_loihi_emu(sl, loihi_emu, actor, tmp_path):
    # 150 samples: two full groups of 64 and a partial one; 7 lanes: many groups.
    events = random_spikes(np.random.default_rng(41), 150, 5, 24, rate=0.3)
    emulator = sl.Emulator(actor, timing="functional")
    one = emulator.run(events, batch=1)
    assert one.counts.sum() > 0
    for batch in (64, 7, 4096):
        _same_result(emulator.run(events, batch=batch), one)
    # The CLI one inference at a time: the same counts and report.
    path, spikes = tmp_path / "actor.lnet", tmp_path / "spikes.csv"
    actor.save(path)
    write_spikes_csv(spikes, events)
    out, report = tmp_path / "actions.csv", tmp_path / "report.json"
    run([loihi_emu, "run", path, "--spikes", spikes, "--timing", "functional", "--batch", "1",
         "--out", out, "--report", report, "-q"])
    _, rows = read_actions_csv(out)
    assert np.array_equal(one.counts, [[int(r["count0"]), int(r["count1"])] for r in rows])
    ours = dict(emulator.run(events).report)
    cli = read_json(report)
    assert ours.pop("program") == actor.name and cli.pop("program") == str(path)
    assert ours == cli


def test_ragged_read_out_samples_in_lanes(sl, tmp_path):
    # The LIF -> LI graph whose read-out voltages tests/nir_readout_test.cc
    # works out by hand, among random samples of random lengths.
    program = sl.compile(_lif_li_graph(tmp_path / "li.nir"), timesteps=5)
    rng = np.random.default_rng(42)
    events = random_spikes(rng, 90, 5, 2, rate=0.5)
    lengths = rng.integers(1, 6, size=90)
    events[17], lengths[17] = FIVE_STEPS, 5
    events[60], lengths[60] = FIVE_STEPS, 3
    emulator = sl.Emulator(program, timing="functional")
    batched = emulator.run(events, lengths=lengths, batch=16)
    assert np.array_equal(batched.readout_trace[17], CHIP_V / SCALE)
    assert np.array_equal(batched.readout_trace[60, :3], CHIP_V[:3] / SCALE)
    assert not batched.readout_trace[60, 3:].any()
    _same_result(batched, emulator.run(events, lengths=lengths, batch=1))


def test_loihi_emu_events_in_lanes_write_the_files_of_one_at_a_time(sl, loihi_emu, actor, tmp_path):
    # `loihi-emu run --events --timing functional --batch N` (RunEvents in
    # lanes) against --batch 1 and Emulator.run, on the hand-worked read-out
    # sample among ragged random ones, and on the actor's spiking outputs.
    program = sl.compile(_lif_li_graph(tmp_path / "li.nir"), timesteps=5)
    rng = np.random.default_rng(46)
    events = random_spikes(rng, 40, 5, 2, rate=0.5)
    lengths = rng.integers(1, 6, size=40)
    events[5], lengths[5] = FIVE_STEPS, 5
    lnet, csv = tmp_path / "li.lnet", tmp_path / "ragged.csv"
    program.save(lnet)
    _write_events_csv(csv, [events[n, : lengths[n]] for n in range(40)])
    files = {}
    for batch in ("1", "7", "64"):
        out, trace, report = (tmp_path / f"{name}{batch}" for name in ("out.csv", "trace.csv", "report.json"))
        run([loihi_emu, "run", lnet, "--events", csv, "--timing", "functional", "--batch", batch, "--out", out,
             "--out-trace", trace, "--report", report, "-q"])
        files[batch] = [p.read_bytes() for p in (out, trace, report)]
    assert files["7"] == files["1"] and files["64"] == files["1"]
    readout = [row[1:] for row in _read_float_csv(tmp_path / "out.csv1")]
    assert readout[5] == (CHIP_V[4] / SCALE).tolist()
    assert readout == sl.Emulator(program, timing="functional").run(events, lengths=lengths).readout.tolist()

    spikes = random_spikes(np.random.default_rng(47), 30, 5, 24, rate=0.3)
    lnet, csv = tmp_path / "actor.lnet", tmp_path / "actor.csv"
    actor.save(lnet)
    _write_events_csv(csv, list(spikes))
    for batch in ("1", "16"):
        run([loihi_emu, "run", lnet, "--events", csv, "--timing", "functional", "--batch", batch, "--out",
             tmp_path / f"counts{batch}.csv", "--out-trace", tmp_path / f"spikes{batch}.csv", "-q"])
    for name in ("counts", "spikes"):
        assert (tmp_path / f"{name}16.csv").read_bytes() == (tmp_path / f"{name}1.csv").read_bytes()
    counts = [[int(v) for v in r.split(",")[1:]] for r in (tmp_path / "counts1.csv").read_text().splitlines()[1:]]
    ours = sl.Emulator(actor, timing="functional").run(spikes)
    assert counts == ours.counts.tolist() and ours.counts.sum() > 0


def test_paths_that_run_one_at_a_time_give_the_same_results(sl, actor, tmp_path):
    events = random_spikes(np.random.default_rng(43), 20, 5, 24, rate=0.3)
    # Cycle timing and reset none are not batched: batch= changes nothing.
    for timing, reset in (("cycle", "staggered"), ("functional", "none")):
        emulator = sl.Emulator(actor, timing=timing, reset=reset)
        _same_result(emulator.run(events), emulator.run(events, batch=1))
    # html= records the run one sample at a time; its report is the batched one's.
    emulator = sl.Emulator(actor, timing="functional")
    paged = emulator.run(events, html=tmp_path / "run.html")
    assert (tmp_path / "run.html").stat().st_size > 0
    _same_result(paged, emulator.run(events))
    for bad in (0, 4097):
        with pytest.raises(ValueError, match="batch"):
            emulator.run(events, batch=bad)


def test_batched_verify_equals_one_at_a_time_and_sddpgc(sl, sddpgc, checkpoint, actor, tmp_path):
    states = robot_like_states(np.random.default_rng(44), 140)
    one = sl.verify(actor, checkpoint=checkpoint, states=states, seed=2, batch=1)
    assert one["inferences"] == 140
    for batch in (64, 9):
        assert sl.verify(actor, checkpoint=checkpoint, states=states, seed=2, batch=batch) == one
    path, csv = tmp_path / "actor.lnet", tmp_path / "states.csv"
    actor.save(path)
    write_states_csv(csv, states)
    cli = run([sddpgc, "verify", path, "--checkpoint", *checkpoint, "--states", csv, "--json", "--seed", "2",
               "--batch", "1"], expect_ok=False)
    assert cli.returncode in (0, 2), cli.stderr
    assert json.loads(cli.stdout) == one
    with pytest.raises(ValueError, match="batch"):
        sl.verify(actor, checkpoint=checkpoint, states=states, batch=0)


def test_run_states_equals_loihi_emu_and_act_in_turn(sl, loihi_emu, actor, tmp_path):
    states = robot_like_states(np.random.default_rng(45), 130)
    path, csv = tmp_path / "actor.lnet", tmp_path / "states.csv"
    actor.save(path)
    write_states_csv(csv, states)
    for timing in ("functional", "cycle"):
        out, report = tmp_path / f"{timing}.csv", tmp_path / f"{timing}.json"
        run([loihi_emu, "run", path, "--states", csv, "--seed", "6", "--timing", timing, "--batch", "1",
             "--trace-layers", "--out", out, "--report", report, "-q"])
        header, rows = read_actions_csv(out)
        layer_columns = [h for h in header if h.startswith("layer")]
        result = sl.run_states(actor, states, seed=6, timing=timing, trace_layers=True)
        assert result.lanes == (64 if timing == "functional" else 0)
        assert np.array_equal(result.counts, [[int(r["count0"]), int(r["count1"])] for r in rows])
        assert result.actions.tolist() == [[float(r["left_mps"]), float(r["right_mps"])] for r in rows]
        assert result.layer_spikes.tolist() == [[int(r[c]) for c in layer_columns] for r in rows]
        ours, cli = dict(result.report), read_json(report)
        assert ours.pop("program") == actor.name and cli.pop("program") == str(path)
        assert ours == cli
    # A new Controller acting on each row in turn: the same actions and report.
    batched = sl.run_states(actor, states, seed=6, timing="functional", batch=16)
    assert batched.lanes == 16 and batched.layer_spikes is None
    controller = sl.Controller(actor, seed=6, timing="functional")
    assert batched.actions.tolist() == [list(controller.act(s)) for s in states]
    assert batched.report == controller.report()
    one = sl.run_states(actor, states, seed=6, timing="functional", batch=1)
    assert one.lanes == 0
    assert np.array_equal(one.counts, batched.counts) and np.array_equal(one.actions, batched.actions)
    assert one.report == batched.report
    with pytest.raises(ValueError, match="batch"):
        sl.run_states(actor, states, batch=0)
    with pytest.raises(ValueError, match="states"):
        sl.run_states(actor, np.full((3, 24), 1.5))
