"""The HTML report in headless Firefox (Debian firefox-esr), as
tests/html_browser_test.cc checks it in Chromium: the page loads from disk
with no console message, makes no network request, has one core element per
program core, and shows the JSON report's totals.

Firefox is driven over WebDriver BiDi, which it serves itself when started
with --remote-debugging-port (no geckodriver): a minimal client on Debian's
python3-websocket sends session.new, subscribes to the console log and the
network events, navigates to the file and reads the DOM with script.evaluate.
Skipped with a message where Firefox or python3-websocket is absent; with
CI=true that is a failure (scripts/test installs both).
"""
import json
import math
import os
import re
import shutil
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import SOURCE_DIR, read_json, require, robot_like_states, run, write_states_csv

FIGURES = [  # element id, REPORT.json field, digits shown
    ("energy-total-uj", ("energy_uj_per_inference", "total"), 3),
    ("energy-chip-uj", ("energy_uj_per_inference", "chip"), 3),
    ("energy-synaptic_ops-uj", ("energy_uj_per_inference", "synaptic_ops"), 3),
    ("energy-compartment_updates-uj", ("energy_uj_per_inference", "compartment_updates"), 3),
    ("energy-spike_routing-uj", ("energy_uj_per_inference", "spike_routing"), 3),
    ("energy-barrier-uj", ("energy_uj_per_inference", "barrier"), 3),
    ("energy-x86_host-uj", ("energy_uj_per_inference", "x86_host"), 3),
    ("time-chip-us", ("time_us_per_inference", "chip"), 1),
    ("time-host-us", ("time_us_per_inference", "host"), 1),
    ("time-total-us", ("time_us_per_inference", "total"), 1),
    ("count-synaptic_ops", ("counters_per_inference", "synaptic_ops"), 0),
    ("count-spikes", ("counters_per_inference", "spikes"), 1),
]

# What the page's script built, read back in one call.
READ_PAGE = """JSON.stringify({
  status: document.getElementById('render-status')?.textContent ?? null,
  errors: document.getElementById('js-errors')?.textContent ?? null,
  cores: Array.from(document.querySelectorAll('.core.used'), e => e.dataset.coreId),
  coreCount: document.getElementById('core-count')?.textContent ?? null,
  figures: Object.fromEntries(%s.map(id => {
    const e = document.getElementById(id);
    return [id, e ? [e.dataset.value ?? null, e.textContent] : null];
  })),
  spikesDrawn: document.querySelector('[data-spikes-drawn]')?.dataset.spikesDrawn ?? null,
})""" % json.dumps([f[0] for f in FIGURES])

# Background traffic Firefox would start on its own is switched off, and any
# that is left goes to a closed loopback proxy: nothing leaves the machine.
PREFS = {
    "network.proxy.type": 1,
    "network.proxy.http": "127.0.0.1",
    "network.proxy.http_port": 9,
    "network.proxy.ssl": "127.0.0.1",
    "network.proxy.ssl_port": 9,
    "network.proxy.allow_hijacking_localhost": False,
    "network.captive-portal-service.enabled": False,
    "network.connectivity-service.enabled": False,
    "app.update.enabled": False,
    "browser.safebrowsing.malware.enabled": False,
    "browser.safebrowsing.phishing.enabled": False,
    "datareporting.policy.dataSubmissionEnabled": False,
    "toolkit.telemetry.enabled": False,
    "browser.shell.checkDefaultBrowser": False,
}


def _firefox():
    return os.environ.get("SDDPG_FIREFOX") or shutil.which("firefox-esr") or shutil.which("firefox")


class Bidi:
    """WebDriver BiDi over one websocket: commands by id, events kept."""

    def __init__(self, url):
        import websocket  # Debian python3-websocket

        # No Origin header: the remote agent refuses one it was not told to allow.
        self.ws = websocket.create_connection(url, timeout=60, suppress_origin=True)
        self.next_id = 0
        self.events = []

    def call(self, method, **params):
        self.next_id += 1
        self.ws.send(json.dumps({"id": self.next_id, "method": method, "params": params}))
        while True:
            message = json.loads(self.ws.recv())
            if message.get("type") == "event":
                self.events.append(message)
            elif message.get("id") == self.next_id:
                if message.get("type") == "error":
                    raise RuntimeError(f"{method}: {message.get('error')}: {message.get('message')}")
                return message["result"]

    def close(self):
        try:
            self.call("session.end")
        except Exception:  # the browser may close the socket first
            pass
        self.ws.close()


def _open_in_firefox(firefox, page, work):
    profile = work / "firefox-profile"
    shutil.rmtree(profile, ignore_errors=True)
    profile.mkdir(parents=True)
    (profile / "user.js").write_text(
        "".join(f"user_pref({json.dumps(k)}, {json.dumps(v)});\n" for k, v in PREFS.items()))
    log = open(work / "firefox.log", "w+")
    browser = subprocess.Popen(
        [firefox, "--headless", "--no-remote", "--profile", str(profile), "--remote-debugging-port", "0",
         "about:blank"],
        stdout=subprocess.DEVNULL, stderr=log, env={**os.environ, "MOZ_CRASHREPORTER_DISABLE": "1"})
    try:
        url, deadline = None, time.time() + 60
        while url is None and time.time() < deadline and browser.poll() is None:
            time.sleep(0.2)
            log.seek(0)
            found = re.search(r"WebDriver BiDi listening on (ws://\S+)", log.read())
            url = found.group(1) if found else None
        log.seek(0)
        assert url, f"Firefox did not start its BiDi server:\n{log.read()[:4000]}"
        bidi = Bidi(url + "/session")
        try:
            bidi.call("session.new", capabilities={})
            bidi.call("session.subscribe", events=["log.entryAdded", "network.beforeRequestSent"])
            context = bidi.call("browsingContext.getTree")["contexts"][0]["context"]
            page_url = page.resolve().as_uri()
            bidi.call("browsingContext.navigate", context=context, url=page_url, wait="complete")
            shown, deadline = None, time.time() + 30
            while time.time() < deadline:
                result = bidi.call("script.evaluate", expression=READ_PAGE, awaitPromise=False,
                                   target={"context": context})
                shown = json.loads(result["result"]["value"])
                if shown["status"] and not shown["status"].startswith("rendering"):
                    break
                time.sleep(0.2)
            return shown, bidi.events, page_url
        finally:
            bidi.close()
    finally:
        browser.terminate()
        try:
            browser.wait(timeout=20)
        except subprocess.TimeoutExpired:
            browser.kill()
        log.close()


def test_quick_start_page_in_firefox(sddpgc, loihi_emu, tmp_path):
    firefox = _firefox()
    require(firefox, "Firefox (apt-get install firefox-esr, or set SDDPG_FIREFOX)")
    try:
        import websocket  # noqa: F401
    except ImportError:
        require(False, "python3-websocket (apt-get install python3-websocket)")

    models = SOURCE_DIR / "examples" / "models"
    program = tmp_path / "sddpg_t5.lnet"
    run([sddpgc, "compile", models / "sddpg_t5_weights.p", models / "sddpg_t5_bias.p", "-o", program])
    inspect = json.loads(run([sddpgc, "inspect", program, "--json"]).stdout)
    states = tmp_path / "states.csv"
    write_states_csv(states, robot_like_states(np.random.default_rng(5), 200))
    page, report_path = tmp_path / "run.html", tmp_path / "report.json"
    run([loihi_emu, "run", program, "--states", states, "--out", tmp_path / "actions.csv",
         "--report", report_path, "--html", page, "-q"])
    report = read_json(report_path)

    shown, events, page_url = _open_in_firefox(firefox, page, tmp_path)

    console = [e["params"] for e in events if e["method"] == "log.entryAdded"]
    assert console == [], f"console messages: {console}"
    requests = [e["params"]["request"]["url"] for e in events if e["method"] == "network.beforeRequestSent"]
    assert [u for u in requests if u != page_url] == [], f"the page requested: {requests}"
    assert shown["status"] == "ok", f"the page did not finish rendering: {shown}"
    assert shown["errors"] == ""

    core_ids = sorted(str(c["id"]) for c in inspect["cores"])
    assert sorted(shown["cores"]) == core_ids and len(core_ids) > 0
    assert shown["coreCount"] == str(len(core_ids))
    for element, (group, field), digits in FIGURES:
        expected = report[group][field]
        value, text = shown["figures"][element]
        assert math.isclose(float(value), expected, rel_tol=1e-9, abs_tol=1e-9), element
        assert abs(float(text) - expected) <= 10.0**-digits / 2 + 1e-9, f"{element}: {text}"
    assert shown["spikesDrawn"] not in (None, "0")
