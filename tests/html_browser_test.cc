// The quick start's HTML report in a real browser: headless Chromium (the
// Debian package `chromium`, which scripts/test installs) loads the page from
// a file, with name resolution and the proxy pointed nowhere, and the test
// reads back the DOM the page's script built, the console and the network
// log. Skipped with a message where Chromium is absent, a failure when
// CI=true.
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "cli_util.h"
#include "sddpg/base/file_util.h"
#include "test_util.h"

namespace sddpg {
namespace {

const std::string kEmu = LOIHI_EMU_PATH;
const std::string kSddpgc = SDDPGC_PATH;
const std::string kNavEval = NAV_EVAL_PATH;
const std::string kModels = SDDPG_MODELS_DIR;

std::string FindChromium() {
  if (const char* env = std::getenv("SDDPG_CHROMIUM"); env != nullptr && *env != '\0') return env;
  const char* path = std::getenv("PATH");
  std::string dirs = path != nullptr ? path : "/usr/bin:/bin";
  std::size_t start = 0;
  while (start <= dirs.size()) {
    const std::size_t end = std::min(dirs.find(':', start), dirs.size());
    for (const char* name : {"chromium", "chromium-browser"}) {
      const std::filesystem::path candidate =
          std::filesystem::path(dirs.substr(start, end - start)) / name;
      if (::access(candidate.c_str(), X_OK) == 0) return candidate.string();
    }
    start = end + 1;
  }
  return "";
}

bool InCi() {
  const char* ci = std::getenv("CI");
  return ci != nullptr && std::string(ci) == "true";
}

#define SDDPG_REQUIRE_CHROMIUM(chromium)                                                        \
  do {                                                                                          \
    if ((chromium).empty()) {                                                                   \
      if (InCi()) FAIL() << "chromium is not installed, and CI=true: scripts/test installs it"; \
      GTEST_SKIP() << "chromium not found (apt-get install chromium, or set SDDPG_CHROMIUM); "  \
                      "the page was not opened in a browser";                                   \
    }                                                                                           \
  } while (false)

struct BrowserLoad {
  int exit_code = -1;
  std::string dom;
  std::vector<std::string> console;        // every console message of the page
  std::vector<std::string> page_requests;  // URLs the page asked the network for
  std::vector<std::string> connections;    // sockets opened to anything but loopback
  std::string log;
};

// Opens `html` (a file) and returns what the browser saw. The browser's own
// background requests (update checks and the like, initiator "not an
// origin") are told to resolve no name and to use a closed loopback proxy,
// so nothing leaves the machine; requests the page makes carry its origin.
BrowserLoad LoadInChromium(const std::string& chromium, const std::string& html,
                           const std::string& dir) {
  const std::string profile = dir + "/chromium-profile";
  std::filesystem::remove_all(profile);
  std::filesystem::create_directories(profile);
  const std::string netlog = dir + "/netlog.json";
  const std::string command =
      "timeout 180 " + chromium +
      " --headless --no-sandbox --disable-gpu --disable-background-networking"
      " --disable-component-update --disable-sync --no-first-run --no-default-browser-check"
      " --disable-extensions --no-pings --disable-domain-reliability"
      " --host-resolver-rules='MAP * ~NOTFOUND' --proxy-server=127.0.0.1:9"
      " --user-data-dir=" +
      profile + " --enable-logging=stderr --v=0 --log-net-log=" + netlog +
      " --virtual-time-budget=5000 --dump-dom file://" + std::filesystem::absolute(html).string() +
      " >" + dir + "/dom.html 2>" + dir + "/chromium.log </dev/null";
  BrowserLoad load;
  const int status = std::system(command.c_str());
  load.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  load.dom = testing::Slurp(dir + "/dom.html");
  load.log = testing::Slurp(dir + "/chromium.log");
  std::istringstream lines(load.log);
  for (std::string line; std::getline(lines, line);) {
    if (line.find(":CONSOLE") != std::string::npos) load.console.push_back(line);
  }
  const auto net = nlohmann::json::parse(testing::Slurp(netlog), nullptr, false);
  if (net.is_discarded()) {
    load.connections.push_back("the network log " + netlog + " is not JSON");
    return load;
  }
  std::map<int, std::string> event_type, source_type;
  for (const auto& [name, id] : net["constants"]["logEventTypes"].items()) event_type[id] = name;
  for (const auto& [name, id] : net["constants"]["logSourceType"].items()) source_type[id] = name;
  for (const auto& event : net["events"]) {
    const std::string type = event_type[event["type"].get<int>()];
    const std::string source = source_type[event["source"]["type"].get<int>()];
    const auto& params = event.contains("params") ? event["params"] : nlohmann::json::object();
    if (type == "URL_REQUEST_START_JOB" && params.contains("url")) {
      const std::string initiator = params.value("initiator", "");
      if (initiator != "not an origin") load.page_requests.push_back(params["url"]);
    }
    // UDP "connects" are the resolver's route probe (no datagram is sent);
    // a datagram or a TCP connection to a non-loopback address is traffic.
    if (type == "UDP_BYTES_SENT") load.connections.push_back("UDP datagram sent");
    if ((type == "TCP_CONNECT" || type == "TCP_CONNECT_ATTEMPT" ||
         (type == "SOCKET_CONNECT" && source.find("UDP") == std::string::npos)) &&
        params.contains("address")) {
      const std::string address = params["address"];
      if (address.rfind("127.", 0) != 0 && address.rfind("[::1]", 0) != 0) {
        load.connections.push_back(type + " " + address);
      }
    }
  }
  return load;
}

std::string Join(const std::vector<std::string>& v) {
  std::string out;
  for (const std::string& s : v) out += s + "\n";
  return out;
}

// The text and data-value of the element with `id` in the dumped DOM.
struct Shown {
  bool found = false;
  double value = 0;  // data-value: the page's own computed figure
  std::string text;
};
Shown ShownFigure(const std::string& dom, const std::string& id) {
  Shown s;
  const std::regex tag("<[^>]*\\bid=\"" + id + "\"[^>]*>([^<]*)<");
  std::smatch m;
  if (!std::regex_search(dom, m, tag)) return s;
  const std::string element = m.str(0);
  std::smatch v;
  if (!std::regex_search(element, v, std::regex("data-value=\"([^\"]*)\""))) return s;
  s.found = true;
  s.value = std::stod(v.str(1));
  s.text = m.str(1);
  return s;
}

std::size_t Count(const std::string& text, const std::string& needle) {
  std::size_t n = 0;
  for (auto at = text.find(needle); at != std::string::npos; at = text.find(needle, at + 1)) ++n;
  return n;
}

// The quick start's steps (scripts/quickstart) into `dir`: compile the
// project's T = 5 SAN, 20 closed-loop episodes recording their states (when
// the SDDPG training world is there; otherwise 200 fixed pseudo-random
// states), then the energy report of those states with --html.
struct QuickStart {
  std::string program, report, html, nav_html, inspect;
  std::string error;
};
QuickStart RunQuickStart(const std::string& dir) {
  QuickStart q;
  q.program = dir + "/sddpg_t5.lnet";
  auto r = testing::RunTool(
      kSddpgc,
      "compile " + kModels + "/sddpg_t5_weights.p " + kModels + "/sddpg_t5_bias.p -o " + q.program,
      dir);
  if (r.exit_code != 0) return {.error = "sddpgc compile: " + r.err};
  r = testing::RunTool(kSddpgc, "inspect " + q.program + " --json", dir);
  if (r.exit_code != 0) return {.error = "sddpgc inspect: " + r.err};
  q.inspect = r.out;
  const std::string states = dir + "/states.csv";
  const std::string world = testing::ReferencePath("training_worlds.world");
  if (std::filesystem::exists(world)) {
    r = testing::RunTool(kNavEval,
                         "--world " + world + " --generate all --count 5 --seed 7 --episodes " +
                             dir + "/episodes_in.csv -q",
                         dir);
    if (r.exit_code != 0) return {.error = "nav-eval --generate: " + r.err};
    q.nav_html = dir + "/nav.html";
    r = testing::RunTool(kNavEval,
                         "--world " + world + " --episodes " + dir + "/episodes_in.csv --model " +
                             q.program + " --out " + dir + "/nav --record-states " + states +
                             " --html " + q.nav_html + " -q",
                         dir);
    if (r.exit_code != 0) return {.error = "nav-eval: " + r.err};
  } else {
    std::string csv;
    for (int i = 0; i < 24; ++i) csv += (i ? ",p" : "p") + std::to_string(i);
    csv += "\n";
    std::uint32_t x = 12345;
    for (int row = 0; row < 200; ++row) {
      for (int i = 0; i < 24; ++i) {
        x = x * 1103515245u + 12345u;
        csv += (i ? "," : "") + std::to_string((x >> 16) % 101 / 100.0);
      }
      csv += "\n";
    }
    if (!WriteFileAtomically(states, csv).ok()) return {.error = "cannot write " + states};
  }
  q.report = dir + "/report.json";
  q.html = dir + "/run.html";
  r = testing::RunTool(kEmu,
                       "run " + q.program + " --states " + states + " --report " + q.report +
                           " --html " + q.html + " -q",
                       dir);
  if (r.exit_code != 0) return {.error = "loihi-emu run: " + r.err};
  return q;
}

void ExpectCleanLoad(const BrowserLoad& load) {
  EXPECT_EQ(load.exit_code, 0) << load.log.substr(0, 4000);
  EXPECT_TRUE(load.console.empty()) << "console messages:\n" << Join(load.console);
  EXPECT_TRUE(load.page_requests.empty()) << "the page requested:\n" << Join(load.page_requests);
  EXPECT_TRUE(load.connections.empty()) << "network traffic:\n" << Join(load.connections);
  const std::smatch status = [&] {
    std::smatch m;
    std::regex_search(
        load.dom, m,
        std::regex("id=\"render-status\" class=\"status\" data-render-ms=\"([0-9.]+)\">ok<"));
    return m;
  }();
  ASSERT_FALSE(status.empty()) << "the page did not finish rendering:\n"
                               << load.dom.substr(0, 2000);
  // Under a second on an idle machine (about 0.2 s for the quick start's
  // page); the bound leaves room for a CI machine shared with builds.
  const double render_ms = std::stod(status.str(1));
  std::cout << "[ note ] the page's script ran " << render_ms << " ms\n";
  EXPECT_LT(render_ms, 3000.0);
  EXPECT_NE(load.dom.find("id=\"js-errors\" class=\"errors\" hidden=\"\"></p>"), std::string::npos);
}

TEST(HtmlBrowserTest, QuickStartPageLoadsCleanAndShowsTheReportTotals) {
  const std::string chromium = FindChromium();
  SDDPG_REQUIRE_CHROMIUM(chromium);
  const std::string dir = testing::TestTempDir();
  const QuickStart q = RunQuickStart(dir);
  ASSERT_TRUE(q.error.empty()) << q.error;
  EXPECT_LE(std::filesystem::file_size(q.html), 1u << 20) << "the page should stay near 1 MiB";

  const BrowserLoad load = LoadInChromium(chromium, q.html, dir);
  ExpectCleanLoad(load);

  // One core element per core of the program, as sddpgc inspect lists them.
  const auto inspect = nlohmann::json::parse(q.inspect);
  const std::size_t cores = inspect["cores"].size();
  ASSERT_GT(cores, 0u);
  EXPECT_EQ(Count(load.dom, "class=\"core used\""), cores);
  for (const auto& core : inspect["cores"]) {
    EXPECT_NE(load.dom.find("data-core-id=\"" + std::to_string(core["id"].get<int>()) + "\""),
              std::string::npos)
        << "core " << core["id"];
  }
  EXPECT_NE(load.dom.find("id=\"core-count\">" + std::to_string(cores) + "<"), std::string::npos);

  // The totals the page computed from its per-core data equal the JSON
  // report's, both as numbers and as the rounded text a reader sees.
  const auto report = nlohmann::json::parse(testing::Slurp(q.report));
  const auto& energy = report["energy_uj_per_inference"];
  const auto& time = report["time_us_per_inference"];
  const auto& counters = report["counters_per_inference"];
  struct Check {
    std::string id;
    double expected;
    int digits;
  };
  const std::vector<Check> checks = {
      {"energy-total-uj", energy["total"], 3},
      {"energy-chip-uj", energy["chip"], 3},
      {"energy-synaptic_ops-uj", energy["synaptic_ops"], 3},
      {"energy-compartment_updates-uj", energy["compartment_updates"], 3},
      {"energy-spike_routing-uj", energy["spike_routing"], 3},
      {"energy-barrier-uj", energy["barrier"], 3},
      {"energy-x86_host-uj", energy["x86_host"], 3},
      {"time-chip-us", time["chip"], 1},
      {"time-host-us", time["host"], 1},
      {"time-total-us", time["total"], 1},
      {"inferences-per-second", report["inferences_per_second"], 1},
      {"count-synaptic_ops", counters["synaptic_ops"], 0},
      {"count-compartment_updates", counters["compartment_updates"], 0},
      {"count-spikes", counters["spikes"], 1},
      {"count-hops", counters["hops"], 1},
  };
  for (const Check& c : checks) {
    const Shown shown = ShownFigure(load.dom, c.id);
    ASSERT_TRUE(shown.found) << c.id;
    EXPECT_NEAR(shown.value, c.expected, 1e-9 * std::max(1.0, std::abs(c.expected))) << c.id;
    const double step = std::pow(10.0, -c.digits);
    EXPECT_NEAR(std::stod(shown.text), c.expected, step / 2 + 1e-9) << c.id << ": " << shown.text;
  }
  // The paper's Table II row for T = 5 and the per-step critical path (the
  // run used the default cycle timing).
  EXPECT_NE(load.dom.find("<td class=\"num\">15.53</td>"), std::string::npos);
  EXPECT_NE(load.dom.find("critical phase"), std::string::npos);
  EXPECT_NE(load.dom.find("data-spikes-drawn=\""), std::string::npos);
  EXPECT_EQ(load.dom.find("data-spikes-drawn=\"0\""), std::string::npos);

  if (q.nav_html.empty()) {
    std::cout << "[ note ] the SDDPG training world is absent: nav-eval --html not opened\n";
    return;
  }
  const BrowserLoad nav = LoadInChromium(chromium, q.nav_html, dir);
  ExpectCleanLoad(nav);
  EXPECT_EQ(Count(nav.dom, "class=\"core used\""), cores);
  EXPECT_NE(nav.dom.find("<section id=\"routes\">"), std::string::npos);
  EXPECT_NE(nav.dom.find("<svg"), std::string::npos);
  EXPECT_NE(nav.dom.find("<td>success_rate</td>"), std::string::npos);
}

// One row per value, all 24 probabilities equal to it.
std::string StatesCsv(std::initializer_list<float> rows) {
  std::string csv;
  for (int i = 0; i < 24; ++i) csv += (i ? ",p" : "p") + std::to_string(i);
  csv += "\n";
  for (float p : rows) {
    for (int i = 0; i < 24; ++i) csv += (i ? "," : "") + std::to_string(p);
    csv += "\n";
  }
  return csv;
}

// A functional-timing run of a tiny program with nothing recorded step by
// step: the page still renders, says why there is no critical path, and has
// its one core.
TEST(HtmlBrowserTest, FunctionalRunWithoutRecordedInferencesRenders) {
  const std::string chromium = FindChromium();
  SDDPG_REQUIRE_CHROMIUM(chromium);
  const std::string dir = testing::TestTempDir();
  const std::string program = dir + "/tiny.lnet";
  auto r = testing::RunTool(
      kSddpgc,
      "compile " + kModels + "/sddpg_t5_weights.p " + kModels + "/sddpg_t5_bias.p -o " + program,
      dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  ASSERT_TRUE(WriteFileAtomically(dir + "/states.csv", StatesCsv({0.5f, 0.9f, 0.1f})).ok());
  r = testing::RunTool(kEmu,
                       "run " + program + " --states " + dir +
                           "/states.csv --timing functional --html-inferences 0 --html " + dir +
                           "/run.html",
                       dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("html report: " + dir + "/run.html"), std::string::npos) << r.out;
  const BrowserLoad load = LoadInChromium(chromium, dir + "/run.html", dir);
  ExpectCleanLoad(load);
  EXPECT_NE(load.dom.find("Not timed: this run used --timing functional"), std::string::npos);
  EXPECT_NE(load.dom.find("No inference was recorded step by step."), std::string::npos);
}

// Bad requests get one clear error and no page.
TEST(HtmlCliTest, HtmlNeedsTheEmulatorAndAWritablePath) {
  const std::string dir = testing::TestTempDir();
  const std::string world = testing::ReferencePath("training_worlds.world");
  SDDPG_REQUIRE_REFERENCE(world);
  ASSERT_TRUE(WriteFileAtomically(dir + "/episodes.csv",
                                  "start_x,start_y,start_yaw,goal_x,goal_y\n-7,7,0,-6,6\n")
                  .ok());
  auto r = testing::RunTool(kNavEval,
                            "--world " + world + " --episodes " + dir +
                                "/episodes.csv --backend float --checkpoint " + kModels +
                                "/sddpg_t5_weights.p " + kModels + "/sddpg_t5_bias.p --out " + dir +
                                "/nav --html " + dir + "/nav.html -q",
                            dir);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("--html reports the emulated chip: it needs --backend emulator"),
            std::string::npos)
      << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir + "/nav.html"));

  r = testing::RunTool(kSddpgc,
                       "compile " + kModels + "/sddpg_t5_weights.p " + kModels +
                           "/sddpg_t5_bias.p -o " + dir + "/net.lnet",
                       dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  ASSERT_TRUE(WriteFileAtomically(dir + "/states.csv", StatesCsv({0.5f})).ok());
  r = testing::RunTool(kEmu,
                       "run " + dir + "/net.lnet --states " + dir + "/states.csv --html " + dir +
                           "/missing/run.html -q",
                       dir);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find(dir + "/missing/run.html"), std::string::npos) << r.err;
  r = testing::RunTool(kEmu,
                       "run " + dir + "/net.lnet --states " + dir +
                           "/states.csv --html-inferences -1 --html " + dir + "/run.html -q",
                       dir);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_FALSE(std::filesystem::exists(dir + "/run.html"));
}

// The checks above can fail: a page with a console message, a script error
// and an image from the network is caught on every count.
TEST(HtmlBrowserTest, CatchesConsoleErrorsAndRequestsOfABadPage) {
  const std::string chromium = FindChromium();
  SDDPG_REQUIRE_CHROMIUM(chromium);
  const std::string dir = testing::TestTempDir();
  const std::string page = dir + "/bad.html";
  ASSERT_TRUE(WriteFileAtomically(page,
                                  "<!DOCTYPE html><html><body><p id=\"render-status\" "
                                  "class=\"status\">rendering</p><img alt=\"\" "
                                  "src=\"http://127.0.0.1:9/x.png\"><script>"
                                  "console.error('boom'); notDefined();</script></body></html>")
                  .ok());
  const BrowserLoad load = LoadInChromium(chromium, page, dir);
  EXPECT_EQ(load.exit_code, 0) << load.log.substr(0, 2000);
  EXPECT_EQ(load.console.size(), 2u) << Join(load.console);
  ASSERT_EQ(load.page_requests.size(), 1u) << Join(load.page_requests);
  EXPECT_EQ(load.page_requests[0], "http://127.0.0.1:9/x.png");
  EXPECT_EQ(load.dom.find(">ok<"), std::string::npos);
}

}  // namespace
}  // namespace sddpg
