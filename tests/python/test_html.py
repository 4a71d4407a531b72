"""Emulator.run(html=...) writes the page `loihi-emu run --html` writes.

The CLI's page is the reference: on the same program and explicit spikes the
two pages must embed the same data (every per-core figure, the raster, the
critical path) apart from the title, and the totals the page shows must be
the report dict's.
"""
import json
import re
from pathlib import Path

import numpy as np
import pytest

from conftest import random_spikes, read_json, run, write_spikes_csv

DATA_OPEN = '<script type="application/json" id="run-data">'


def _embedded(page_text):
    begin = page_text.index(DATA_OPEN) + len(DATA_OPEN)
    end = page_text.index("</script>", begin)
    return json.loads(page_text[begin:end])


def _without_title(data):
    return {k: v for k, v in data.items() if k != "title"}


@pytest.mark.parametrize("timing", ["cycle", "functional"])
def test_page_embeds_what_the_cli_page_embeds(sl, loihi_emu, actor, tmp_path, timing):
    program_path = tmp_path / "actor.lnet"
    actor.save(program_path)
    events = random_spikes(np.random.default_rng(21), 7, 5, 24, rate=0.3)
    spikes = tmp_path / "spikes.csv"
    write_spikes_csv(spikes, events)
    cli_page, cli_report = tmp_path / "cli.html", tmp_path / "cli.json"
    run([loihi_emu, "run", program_path, "--spikes", spikes, "--out", tmp_path / "a.csv", "--report",
         cli_report, "--html", cli_page, "--html-inferences", "3", "--timing", timing, "-q"])

    page = tmp_path / "py.html"
    result = sl.Emulator(sl.Program.load(program_path), timing=timing).run(
        events, html=page, html_inferences=3)
    assert result.report == read_json(cli_report)

    py_text, cli_text = page.read_text(), cli_page.read_text()
    py_data, cli_data = _embedded(py_text), _embedded(cli_text)
    assert _without_title(py_data) == _without_title(cli_data)
    # The page's script and style are the CLI page's; only the title differs.
    assert "<title>sddpg_loihi.Emulator.run " in py_text
    untitled = re.compile(r"<title>[^<]*</title>|" + re.escape(DATA_OPEN) + r"[^<]*</script>")
    assert untitled.sub("", py_text) == untitled.sub("", cli_text)


def test_page_is_self_contained_and_names_every_core(sl, actor, tmp_path):
    events = random_spikes(np.random.default_rng(22), 4, 5, 24, rate=0.3)
    page = tmp_path / "run.html"
    result = sl.Emulator(actor).run(events, html=str(page))
    text = page.read_text()
    # No address the browser could fetch (the SVG namespace is an identifier,
    # never requested, and the page drops it: html_report.h).
    assert re.findall(r"(?:https?:)?//[\w.-]+\.[a-z]{2,}/", text) == []
    assert "<link" not in text and " src=" not in text
    data = _embedded(text)
    assert len(data["cores"]) == actor.num_cores == len(result.report["per_core"])
    # The recorded samples: all four (fewer than html_inferences' 100).
    assert data["trace"]["recorded"] == 4 and data["trace"]["observed"] == 4


def test_bad_html_arguments_raise_and_write_nothing(sl, actor, tmp_path):
    events = random_spikes(np.random.default_rng(23), 2, 5, 24)
    emulator = sl.Emulator(actor)
    page = tmp_path / "out.html"
    with pytest.raises(ValueError, match="max_inferences|html_inferences|0..100000"):
        emulator.run(events, html=page, html_inferences=-1)
    assert not page.exists()
    missing_dir = tmp_path / "no" / "such" / "dir" / "run.html"
    with pytest.raises((OSError, ValueError, RuntimeError), match="run.html"):
        emulator.run(events, html=missing_dir)
    assert not Path(missing_dir).exists()
