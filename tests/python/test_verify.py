"""sddpg_loihi.verify against `sddpgc verify --json`."""
import json

import numpy as np
import pytest

from conftest import robot_like_states, run, write_states_csv


def test_verify_equals_sddpgc_verify(sl, sddpgc, checkpoint, actor, tmp_path):
    states = robot_like_states(np.random.default_rng(31), 60)
    path, csv = tmp_path / "actor.lnet", tmp_path / "states.csv"
    actor.save(path)
    write_states_csv(csv, states)
    cli = run([sddpgc, "verify", path, "--checkpoint", *checkpoint, "--states", csv, "--json", "--seed", "4"],
              expect_ok=False)
    assert cli.returncode in (0, 2), cli.stderr
    expected = json.loads(cli.stdout)
    ours = sl.verify(sl.Program.load(path), checkpoint=checkpoint, states=states, seed=4)
    assert ours == expected
    assert ours["passed"] == (cli.returncode == 0)
    assert ours["inferences"] == 60


def test_verify_options_and_errors(sl, checkpoint, actor):
    states = robot_like_states(np.random.default_rng(32), 10)
    report = sl.verify(actor, checkpoint=checkpoint, states=states.astype(np.float64), limit=4, worst=2)
    assert report["inferences"] == 4 and len(report["worst"]) <= 2
    with pytest.raises(ValueError, match="states"):
        sl.verify(actor, checkpoint=checkpoint, states=np.full((3, 24), 2.0))
    with pytest.raises(ValueError, match=r"got \(3, 23\)"):
        sl.verify(actor, checkpoint=checkpoint, states=np.zeros((3, 23)))
