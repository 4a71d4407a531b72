"""Program.save / Program.load / bytes / pickle round trips."""
import pickle

import numpy as np
import pytest

from conftest import random_spikes


def test_save_load_round_trip(sl, actor, tmp_path):
    path = tmp_path / "actor.lnet"
    actor.save(path)
    loaded = sl.Program.load(path)
    assert loaded.to_bytes() == actor.to_bytes() == path.read_bytes()
    assert loaded.name == str(path)
    summary, original = loaded.summary(), actor.summary()
    summary.pop("file"), original.pop("file")
    assert summary == original
    events = random_spikes(np.random.default_rng(3), 4, 5, 24)
    a = sl.Emulator(actor, timing="functional").run(events)
    b = sl.Emulator(loaded, timing="functional").run(events)
    assert np.array_equal(a.counts, b.counts) and np.array_equal(a.trace, b.trace)


def test_bytes_and_pickle_round_trip(sl, actor):
    data = actor.to_bytes()
    assert sl.Program.from_bytes(data).to_bytes() == data
    clone = pickle.loads(pickle.dumps(actor))
    assert clone.to_bytes() == data and clone.name == actor.name


def test_save_into_a_missing_directory_raises_and_writes_nothing(actor, tmp_path):
    target = tmp_path / "no" / "such" / "dir" / "n.lnet"
    with pytest.raises(ValueError, match="cannot create output file"):
        actor.save(target)
    assert not target.parent.exists()


def test_load_errors(sl, tmp_path):
    with pytest.raises(FileNotFoundError) as missing:
        sl.Program.load(tmp_path / "missing.lnet")
    assert "missing.lnet" in str(missing.value) and missing.value.status_code == "NotFound"
    junk = tmp_path / "junk.lnet"
    junk.write_bytes(b"not a program at all, just text that is long enough")
    with pytest.raises(ValueError) as bad:
        sl.Program.load(junk)
    assert str(junk) in str(bad.value)
    with pytest.raises(ValueError):
        sl.Program.from_bytes(b"")
