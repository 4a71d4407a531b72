// The run trace (runtime/run_trace.h) and the HTML report writer
// (runtime/html_report.h), without a browser (html_browser_test.cc opens the
// page in one).
#include "sddpg/runtime/html_report.h"

#include <regex>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "alloc_counter.h"
#include "sddpg/compiler/compile.h"
#include "sddpg/runtime/controller.h"
#include "sddpg/runtime/report.h"
#include "sddpg/runtime/run_trace.h"

namespace sddpg::runtime {
namespace {

// 2 inputs -> 2 outputs, output j reading input j with weight 1 (one output
// spike per input spike, as loihi_emu_cli_test checks), T = 5.
ir::Program IdentityProgram() {
  ir::SanModel model;
  model.num_inputs = 2;
  ir::SanLayer layer;
  layer.dense = {"out", 2, 2, {1.0f, 0.0f, 0.0f, 1.0f}, {0.0f, 0.0f}};
  model.layers = {layer};
  auto compiled = compiler::Compile(model, {});
  EXPECT_TRUE(compiled.ok()) << compiled.status().message();
  return std::move(compiled->program);
}

// T x 2 spikes, step-major.
std::vector<std::uint8_t> Spikes(std::initializer_list<std::pair<int, int>> step_input) {
  std::vector<std::uint8_t> s(5 * 2, 0);
  for (const auto& [t, i] : step_input) s[(t - 1) * 2 + i] = 1;
  return s;
}

StepTiming Step(std::vector<CoreStageTime> cores, double active, double barrier) {
  StepTiming t;
  t.cores = std::move(cores);
  t.active_ns = {active};
  t.barrier_ns = {barrier};
  t.latency_ns = {active + barrier};
  return t;
}

TEST(CriticalPathTest, BusiestCoreAndItsLongestStage) {
  // Core 7 is busy 10 + 5 + 3 = 18 ns, core 9 2 + 20 + 1 = 23 ns; the step
  // is active 30 ns, so the network ran 7 ns after core 9 finished.
  const StepCriticalPath p =
      CriticalPathOf(Step({{7, {10}, {5}, {3}}, {9, {2}, {20}, {1}}}, 30, 600));
  EXPECT_EQ(p.core_id, 9u);
  EXPECT_EQ(p.phase, CriticalPhase::kUpdate);
  EXPECT_DOUBLE_EQ(p.input_ns, 2);
  EXPECT_DOUBLE_EQ(p.update_ns, 20);
  EXPECT_DOUBLE_EQ(p.output_ns, 1);
  EXPECT_DOUBLE_EQ(p.network_ns, 7);
  EXPECT_DOUBLE_EQ(p.barrier_ns, 600);
  EXPECT_DOUBLE_EQ(p.latency_ns, 630);
}

TEST(CriticalPathTest, NetworkWhenMessagesOutlastEveryCore) {
  // Active 60 ns: 37 ns of delivery after core 9's 23 ns, longer than any stage.
  const StepCriticalPath p =
      CriticalPathOf(Step({{7, {10}, {5}, {3}}, {9, {2}, {20}, {1}}}, 60, 600));
  EXPECT_EQ(p.core_id, 9u);
  EXPECT_EQ(p.phase, CriticalPhase::kNetwork);
  EXPECT_DOUBLE_EQ(p.network_ns, 37);
  EXPECT_EQ(CriticalPhaseName(p.phase), "network");
}

TEST(CriticalPathTest, EmptyStepIsAllBarrier) {
  const StepCriticalPath p = CriticalPathOf(Step({}, 0, 400));
  EXPECT_DOUBLE_EQ(p.latency_ns, 400);
  EXPECT_DOUBLE_EQ(p.network_ns, 0);
}

TEST(RunTraceTest, RecordsTheRelayThenTheNeuronAfterEachInputSpike) {
  const ir::Program program = IdentityProgram();
  ControllerConfig config;
  config.timing = TimingMode::kCycle;
  auto controller = Controller::Create(program, config);
  ASSERT_TRUE(controller.ok()) << controller.status().message();
  RunTraceOptions options;
  options.max_inferences = 2;
  auto trace = RunTrace::Create(program, controller->engine(), options);
  ASSERT_TRUE(trace.ok()) << trace.status().message();
  controller->set_observer(&*trace);

  // Inference 0: input 0 at t = 1, input 1 at t = 3. A host spike sent at
  // step s reaches its relay at s + 1 (engine.h), the relay's spike the
  // layer's neuron at s + 2, which is output port j. With the SAN's LIF
  // (SDDPG.md 1: c kept 1/2, v kept 3/4 per step, threshold 0.5) one input
  // of weight 1 gives c = 1, 1/2, 1/4 and v = 1 (spike, then 0), 1/2 (not
  // above 0.5), 3/8 + 1/4 = 5/8 (spike): the neuron fires at s + 2 and s + 4.
  ActResult result;
  ASSERT_EQ(controller->ActOnSpikes(Spikes({{1, 0}, {3, 1}}), &result), ControllerStatus::kOk);
  ASSERT_EQ(controller->ActOnSpikes(Spikes({{2, 1}}), &result), ControllerStatus::kOk);
  ASSERT_EQ(controller->ActOnSpikes(Spikes({{5, 0}}), &result), ControllerStatus::kOk);

  EXPECT_EQ(trace->inferences(), 3);
  EXPECT_EQ(trace->recorded_inferences(), 2);
  EXPECT_FALSE(trace->truncated());
  EXPECT_TRUE(trace->has_timing());
  ASSERT_EQ(trace->raster_groups().size(), 2u);
  EXPECT_EQ(trace->raster_groups()[0].name, "input relay");
  EXPECT_EQ(trace->raster_groups()[1].name, "out");
  EXPECT_EQ(trace->raster_groups()[1].first_row, 2u);
  EXPECT_EQ(trace->raster_rows(), 4u);

  const int steps = trace->steps_per_inference();
  ASSERT_GE(steps, 5);
  // Rows: relay i is row i, neuron j of "out" is row 2 + j.
  const std::vector<std::vector<std::uint32_t>> expected0 = {{}, {0}, {2}, {1}, {2, 3}, {}, {3}};
  ASSERT_EQ(steps, 7);  // T = 5 plus the relay and the layer
  for (int s = 1; s <= steps; ++s) {
    const auto got = trace->Spikes(0, s);
    const std::vector<std::uint32_t> want = expected0[s - 1];
    EXPECT_EQ(std::vector<std::uint32_t>(got.begin(), got.end()), want) << "step " << s;
  }
  const auto in0 = trace->InputSpikes(0);
  EXPECT_EQ(std::vector<std::uint8_t>(in0.begin(), in0.end()), Spikes({{1, 0}, {3, 1}}));
  const auto out0 = trace->OutputSpikes(0);
  for (int s = 1; s <= steps; ++s) {
    EXPECT_EQ(out0[(s - 1) * 2 + 0], s == 3 || s == 5 ? 1 : 0) << "step " << s;
    EXPECT_EQ(out0[(s - 1) * 2 + 1], s == 5 || s == 7 ? 1 : 0) << "step " << s;
  }
  EXPECT_EQ(trace->Result(0).counts[0], 2);
  EXPECT_EQ(trace->Result(0).counts[1], 2);
  // Inference 1: input 1 at t = 2 -> relay 1 at 3, neuron 1 at 4.
  EXPECT_EQ(std::vector<std::uint32_t>(trace->Spikes(1, 3).begin(), trace->Spikes(1, 3).end()),
            std::vector<std::uint32_t>{1});
  EXPECT_EQ(std::vector<std::uint32_t>(trace->Spikes(1, 4).begin(), trace->Spikes(1, 4).end()),
            std::vector<std::uint32_t>{3});

  // The totals are the engine's own counters (one controller since Create).
  const auto engine_counters = controller->engine().counters();
  ASSERT_EQ(trace->counters().size(), engine_counters.size());
  for (std::size_t c = 0; c < engine_counters.size(); ++c) {
    EXPECT_EQ(trace->counters()[c].value, engine_counters[c].value) << "core " << c;
  }
  // The critical path's latencies add up to the inference's chip time.
  double latency_ns = 0;
  for (int s = 1; s <= steps; ++s) latency_ns += trace->CriticalPath(0, s).latency_ns;
  EXPECT_NEAR(latency_ns * 1e-3, trace->Result(0).chip_time_us, 1e-9);
}

TEST(RunTraceTest, ObservingAnInferenceAllocatesNothing) {
  const ir::Program program = IdentityProgram();
  auto controller = Controller::Create(program, {});
  ASSERT_TRUE(controller.ok());
  auto trace = RunTrace::Create(program, controller->engine(), {});
  ASSERT_TRUE(trace.ok());
  controller->set_observer(&*trace);
  const std::vector<std::uint8_t> spikes = Spikes({{1, 0}, {2, 1}, {4, 0}});
  ActResult result;
  ASSERT_EQ(controller->ActOnSpikes(spikes, &result), ControllerStatus::kOk);
  testing::g_allocs = 0;
  testing::g_count_allocs = true;
  for (int n = 0; n < 10; ++n) controller->ActOnSpikes(spikes, &result);
  testing::g_count_allocs = false;
  EXPECT_EQ(testing::g_allocs.load(), 0);
  EXPECT_EQ(trace->recorded_inferences(), 11);
}

TEST(RunTraceTest, StopsRecordingWhenTheSpikeBufferIsFullButKeepsCounting) {
  const ir::Program program = IdentityProgram();
  auto controller = Controller::Create(program, {});
  ASSERT_TRUE(controller.ok());
  RunTraceOptions options;
  options.max_spikes = 3;  // inference 0 has 4 drawn spikes
  auto trace = RunTrace::Create(program, controller->engine(), options);
  ASSERT_TRUE(trace.ok());
  controller->set_observer(&*trace);
  ActResult result;
  ASSERT_EQ(controller->ActOnSpikes(Spikes({{1, 0}, {3, 1}}), &result), ControllerStatus::kOk);
  ASSERT_EQ(controller->ActOnSpikes(Spikes({{1, 0}}), &result), ControllerStatus::kOk);
  EXPECT_EQ(trace->recorded_inferences(), 0);
  EXPECT_TRUE(trace->truncated());
  EXPECT_EQ(trace->inferences(), 2);
  EXPECT_EQ(trace->counters()[0].value, controller->engine().counters()[0].value);
}

TEST(RunTraceTest, RefusesAnEngineOfAnotherProgram) {
  const ir::Program program = IdentityProgram();
  auto engine = Engine::Create(program);
  ASSERT_TRUE(engine.ok());
  ir::Program other = IdentityProgram();
  other.cores.push_back(std::make_unique<lnet::CoreT>(*other.cores[0]));
  const auto trace = RunTrace::Create(other, *engine, {});
  EXPECT_EQ(trace.status().code(), StatusCode::kInvalidArgument);
  RunTraceOptions bad;
  bad.max_inferences = -1;
  EXPECT_EQ(RunTrace::Create(program, *engine, bad).status().code(), StatusCode::kInvalidArgument);
}

struct Rendered {
  ir::Program program;
  RunSummary summary;
  std::string html;
};

Rendered RenderIdentityRun(const std::string& program_path) {
  Rendered r;
  r.program = IdentityProgram();
  auto controller = Controller::Create(r.program, {});
  EXPECT_TRUE(controller.ok());
  auto trace = RunTrace::Create(r.program, controller->engine(), {});
  EXPECT_TRUE(trace.ok());
  controller->set_observer(&*trace);
  RunRecorder recorder(r.program, *controller, TimingMode::kCycle);
  ActResult result;
  for (int n = 0; n < 3; ++n) {
    EXPECT_EQ(controller->ActOnSpikes(Spikes({{1, 0}, {2, 1}, {n + 3, 0}}), &result),
              ControllerStatus::kOk);
    recorder.EndInference(result);
  }
  r.summary = recorder.Summarize(program_path);
  HtmlReportInput input;
  input.title = "loihi-emu run " + program_path;
  input.program = &r.program;
  input.summary = &r.summary;
  input.profile = &controller->energy_profile();
  input.board = &controller->board();
  input.trace = &*trace;
  input.routes_svg =
      "<?xml version=\"1.0\"?>\n<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"10\" "
      "height=\"10\"><circle cx=\"5\" cy=\"5\" r=\"2\"/></svg>\n";
  input.navigation_json = R"({"success": 3, "collision": 0})";
  auto html = RenderHtmlReport(input);
  EXPECT_TRUE(html.ok()) << html.status().message();
  r.html = html.ok() ? *html : "";
  return r;
}

nlohmann::json EmbeddedData(const std::string& html) {
  const std::string open = "<script type=\"application/json\" id=\"run-data\">";
  const auto begin = html.find(open);
  const auto end = html.find("</script>", begin);
  EXPECT_NE(begin, std::string::npos);
  return nlohmann::json::parse(html.substr(begin + open.size(), end - begin - open.size()));
}

TEST(HtmlReportTest, NamesNoExternalResource) {
  const Rendered r = RenderIdentityRun("tiny.lnet");
  ASSERT_FALSE(r.html.empty());
  EXPECT_EQ(r.html.rfind("<!DOCTYPE html>", 0), 0u);
  // No URL of any scheme, nothing loaded by attribute or from CSS, links only
  // to anchors of the page itself.
  for (const char* pattern :
       {R"([A-Za-z][A-Za-z0-9+.-]*://)", R"(\bsrc\s*=)", R"(@import)", R"(url\s*\()",
        R"(href\s*=\s*"[^#])", R"(<link\b)", R"(\bimport\s*\()", R"(fetch\s*\()",
        R"(XMLHttpRequest)", R"(WebSocket)", R"(sendBeacon)"}) {
    EXPECT_FALSE(std::regex_search(r.html, std::regex(pattern))) << pattern;
  }
  // The routes SVG is inlined without its namespace URL.
  EXPECT_NE(r.html.find("<svg width=\"10\" height=\"10\"><circle"), std::string::npos);
  EXPECT_EQ(r.html.find("<?xml"), std::string::npos);
  EXPECT_NE(r.html.find("default-src 'none'"), std::string::npos);
}

TEST(HtmlReportTest, EmbedsOneEntryPerCoreAndTheRecordedInferences) {
  const Rendered r = RenderIdentityRun("tiny.lnet");
  const nlohmann::json data = EmbeddedData(r.html);
  ASSERT_EQ(data["cores"].size(), r.program.cores.size());
  EXPECT_EQ(data["cores"][0]["id"], r.program.cores[0]->id);
  EXPECT_EQ(data["trace"]["recorded"], 3);
  // Inference 0, inputs 0, 1, 0 at t = 1, 2, 3: relay 0 at step 2, relay 1
  // and neuron 0 (row 2) at 3, relay 0 and neuron 1 (row 3) at 4. Neuron 0
  // then has c = 1/4 + 1 and v = 3/8 + 5/4 at 5 (spike), c = 5/8 > 0.5 at 6
  // (spike); neuron 1 fires again at 6 (s + 4, as in RunTraceTest).
  const int steps = data["trace"]["steps"];
  ASSERT_GE(steps, 5);
  ASSERT_EQ(steps, 7);
  EXPECT_EQ(data["trace"]["inferences"][0]["spikes"], ";0;1,2;0,3;2;2,3;");
  EXPECT_EQ(data["trace"]["inferences"][0]["out"], ";;0;1;0;0,1;");
  EXPECT_EQ(data["trace"]["inferences"][0]["in"], "0;1;0;;");
  EXPECT_EQ(data["navigation"]["success"], 3);
  // The per-core energies add up to the summary's chip categories.
  double synaptic = 0;
  for (const auto& core : data["cores"])
    synaptic += core["energy_uj"]["synaptic_ops"].get<double>();
  EXPECT_NEAR(synaptic, r.summary.synaptic_ops_uj, 1e-12);
}

TEST(HtmlReportTest, EscapesWhatComesFromTheCommandLine) {
  const Rendered r = RenderIdentityRun("a</script><img src=x>.lnet");
  ASSERT_FALSE(r.html.empty());
  EXPECT_EQ(r.html.find("</script><img"), std::string::npos);
  EXPECT_NE(r.html.find("<title>loihi-emu run a&lt;/script&gt;&lt;img src=x&gt;.lnet</title>"),
            std::string::npos);
  EXPECT_EQ(EmbeddedData(r.html)["summary"]["program"], "a</script><img src=x>.lnet");
}

TEST(HtmlReportTest, RefusesMissingInputs) {
  HtmlReportInput input;
  EXPECT_EQ(RenderHtmlReport(input).status().code(), StatusCode::kInvalidArgument);
  Rendered r = RenderIdentityRun("tiny.lnet");
  r.summary.per_core_total.clear();
  input.program = &r.program;
  input.summary = &r.summary;
  input.profile = &loihi::kDavies2018Profile;
  input.board = &loihi::kKapohoBayBoard;
  EXPECT_EQ(RenderHtmlReport(input).status().code(), StatusCode::kInvalidArgument);
}

TEST(LayerEnergyTest, SplitsASharedCoreByCompartments) {
  const Rendered r = RenderIdentityRun("tiny.lnet");
  // One core holds the 2 relays, the 2 neurons of "out" and the layer's
  // bias neuron: 2/5, 2/5 and 1/5 of every category (under the profile the
  // run used, the default davies2018).
  ASSERT_EQ(r.program.cores.size(), 1u);
  ASSERT_EQ(r.program.cores[0]->num_compartments, 5u);
  const auto groups =
      ComputeLayerEnergy(r.program, r.summary, loihi::kDavies2018Profile, loihi::kKapohoBayBoard);
  ASSERT_EQ(groups.size(), 3u);
  const std::vector<std::pair<std::string, double>> shares = {
      {"out", 0.4}, {"input relay", 0.4}, {"bias neurons", 0.2}};
  for (std::size_t i = 0; i < groups.size(); ++i) {
    const LayerEnergy& g = groups[i];
    EXPECT_EQ(g.name, shares[i].first);
    const double share = shares[i].second;
    EXPECT_FALSE(g.exact);
    EXPECT_EQ(g.cores, 1);
    EXPECT_NEAR(g.synaptic_ops_uj, r.summary.synaptic_ops_uj * share, 1e-15);
    EXPECT_NEAR(g.spike_routing_uj, r.summary.spike_routing_uj * share, 1e-15);
    EXPECT_NEAR(g.compartment_updates_uj, r.summary.compartment_updates_uj * share, 1e-15);
  }
}

}  // namespace
}  // namespace sddpg::runtime
