// Event streams whose samples differ in T (issue 15 item 4): EVENTS.csv
// rows t = 1..T_s per sample, each sample run for its own T_s steps plus the
// pipeline drain with the chip reset between samples, by the emulator, the
// float reference and verify alike. Expected spikes are worked out by hand.
#include <algorithm>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "nir_file.h"
#include "sddpg/base/file_util.h"
#include "sddpg/compiler/compile.h"
#include "sddpg/fidelity/event_verify.h"
#include "sddpg/fidelity/float_reference.h"
#include "sddpg/formats/events.h"
#include "sddpg/formats/nir.h"
#include "sddpg/runtime/event_runner.h"
#include "status_matchers.h"
#include "test_util.h"

namespace sddpg {
namespace {

// Input (1) -> Affine w = 1 -> IF (r = 1, v_threshold = 1.5) -> Output: v
// adds 1 per input spike, never leaks, and fires (then resets to 0) on the
// step its v exceeds 1.5, i.e. on every second input spike since the last
// reset.
ir::SanModel OneIfNeuron(int timesteps) {
  const std::string path = testing::TestTempDir() + "/one_if.nir";
  {
    testing::NirFile f(path);
    f.Io("/node", "input", "Input", 1);
    f.Affine("/node", "fc", {1.0f}, {0.0f});
    const std::string p = "/node/nodes/if1";
    f.String(p + "/type", "IF");
    f.Floats(p + "/r", {1.0f}, {1});
    f.Floats(p + "/v_threshold", {1.5f}, {1});
    f.Io("/node", "output", "Output", 1);
    f.Edges("/node", {{"input", "fc"}, {"fc", "if1"}, {"if1", "output"}});
  }
  formats::NirImportOptions nir;
  nir.isolate = false;
  nir.timesteps = timesteps;
  StatusOr<ir::SanModel> model = formats::ReadNirModel(path, nir);
  if (!model.ok()) ADD_FAILURE() << model.status().message();
  return model.ok() ? *model : ir::SanModel{};
}

// Samples of T = 3, 7, 5 and 3 again:
//   0: 1 1 1            v 1 2* 1             spikes at t = 2        -> 1
//   1: 1 1 1 1 1 1 1    v 1 2* 1 2* 1 2* 1   spikes at t = 2, 4, 6  -> 3
//   2: 0 1 0 0 1        v 0 1 1 1 2*         spike at t = 5, its last step
//                                            (seen only after the drain) -> 1
//   3: sample 0 again                                               -> 1
// Without the reset sample 1 would start at v = 1 (left by sample 0) and
// fire at t = 1, 3, 5, 7, and sample 3 would not repeat sample 0.
constexpr char kEventsCsv[] =
    "sample,t,i0\n"
    "0,1,1\n0,2,1\n0,3,1\n"
    "1,1,1\n1,2,1\n1,3,1\n1,4,1\n1,5,1\n1,6,1\n1,7,1\n"
    "2,1,0\n2,2,1\n2,3,0\n2,4,0\n2,5,1\n"
    "3,1,1\n3,2,1\n3,3,1\n";
const std::vector<std::int64_t> kCounts = {1, 3, 1, 1};
const std::vector<std::vector<std::int64_t>> kTraces = {
    {0, 1, 0}, {0, 1, 0, 1, 0, 1, 0}, {0, 0, 0, 0, 1}, {0, 1, 0}};

TEST(EventLengthsTest, CsvSamplesMayDifferInT) {
  ASSERT_OK_AND_ASSIGN(const ir::EventStreams e, formats::ParseEventsCsv(kEventsCsv, "e.csv", 1));
  EXPECT_EQ(e.num_samples, 4);
  EXPECT_EQ(e.timesteps, 7);  // the longest
  EXPECT_EQ(e.lengths, (std::vector<int>{3, 7, 5, 3}));
  EXPECT_EQ(std::vector<std::uint8_t>(e.Sample(2).begin(), e.Sample(2).end()),
            (std::vector<std::uint8_t>{0, 1, 0, 0, 1}));
  // Equal T stays rectangular, as before.
  ASSERT_OK_AND_ASSIGN(const ir::EventStreams r,
                       formats::ParseEventsCsv("sample,t,i0\n0,1,1\n0,2,0\n1,1,0\n1,2,1\n", "r"));
  EXPECT_FALSE(r.ragged());
  EXPECT_EQ(r.timesteps, 2);
}

TEST(EventLengthsTest, GapsAndDisorderAreOneClearError) {
  EXPECT_STATUS(formats::ParseEventsCsv("sample,t,i0\n0,1,1\n0,3,1\n", "e.csv").status(),
                StatusCode::kInvalidArgument, "e.csv:3:2: expected t=2 (sample 0");
  EXPECT_STATUS(formats::ParseEventsCsv("sample,t,i0\n0,1,1\n1,2,1\n", "e.csv").status(),
                StatusCode::kInvalidArgument, "e.csv:3:2: expected t=1 at the start of sample 1");
  EXPECT_STATUS(formats::ParseEventsCsv("sample,t,i0\n0,1,1\n2,1,1\n", "e.csv").status(),
                StatusCode::kInvalidArgument, "e.csv:3:1: expected sample 0 or 1");
}

TEST(EventLengthsTest, RaggedRoundTripsThroughCsvAndNpyRefusesIt) {
  ASSERT_OK_AND_ASSIGN(const ir::EventStreams e, formats::ParseEventsCsv(kEventsCsv, "e.csv", 1));
  const std::string dir = testing::TestTempDir();
  ASSERT_OK(formats::WriteEvents(dir + "/ragged.csv", e));
  ASSERT_OK_AND_ASSIGN(const auto text, ReadFileBytes(dir + "/ragged.csv", 1 << 20));
  EXPECT_EQ(std::string(text.begin(), text.end()), kEventsCsv);
  EXPECT_STATUS(formats::WriteEvents(dir + "/ragged.npy", e), StatusCode::kInvalidArgument,
                "write .csv");
}

TEST(EventLengthsTest, EachSampleRunsItsOwnStepsWithTheChipResetBetween) {
  const ir::SanModel model = OneIfNeuron(7);
  compiler::CompileOptions options;
  options.timesteps = 7;  // the longest sample the program runs
  ASSERT_OK_AND_ASSIGN(const compiler::CompileResult compiled, compiler::Compile(model, options));
  ASSERT_OK_AND_ASSIGN(const ir::EventStreams events,
                       formats::ParseEventsCsv(kEventsCsv, "e.csv", 1));
  ASSERT_OK_AND_ASSIGN(const runtime::EventRunResult run,
                       runtime::RunEvents(compiled.program, events));
  EXPECT_EQ(run.counts.counts, kCounts);
  EXPECT_EQ(run.min_timesteps, 3);
  EXPECT_EQ(run.max_timesteps, 7);
  EXPECT_EQ(run.epoch_length, 7 + run.pipeline_depth);
  for (int s = 0; s < 4; ++s) {
    const auto first =
        run.trace.values.begin() + static_cast<std::ptrdiff_t>(run.trace.Index(s, 1));
    EXPECT_EQ(std::vector<std::int64_t>(first, first + events.Timesteps(s)), kTraces[s])
        << "sample " << s;
  }
  // TRACE.csv: rows t = 1..T_s per sample.
  const std::string trace_path = testing::TestTempDir() + "/trace.csv";
  ASSERT_OK(formats::WriteOutputTrace(trace_path, run.trace));
  ASSERT_OK_AND_ASSIGN(const auto text, ReadFileBytes(trace_path, 1 << 20));
  EXPECT_EQ(std::string(text.begin(), text.end()),
            "sample,t,o0\n0,1,0\n0,2,1\n0,3,0\n1,1,0\n1,2,1\n1,3,0\n1,4,1\n1,5,0\n1,6,1\n1,7,0\n"
            "2,1,0\n2,2,0\n2,3,0\n2,4,0\n2,5,1\n3,1,0\n3,2,1\n3,3,0\n");
  EXPECT_STATUS(formats::WriteOutputTrace(testing::TestTempDir() + "/trace.npy", run.trace),
                StatusCode::kInvalidArgument, "write .csv");

  // The float reference, per sample with its own T, gives the same spikes.
  ASSERT_OK_AND_ASSIGN(fidelity::FloatReferenceExecutor floats,
                       fidelity::FloatReferenceExecutor::Create(model));
  fidelity::FloatInference f;
  for (int s = 0; s < 4; ++s) {
    ASSERT_OK(floats.Run(events.Sample(s), events.Timesteps(s), &f));
    EXPECT_EQ(std::vector<std::int64_t>(f.output_trace.begin(), f.output_trace.end()), kTraces[s])
        << "sample " << s;
  }
  // verify --events: every sample's counts agree with both references.
  ASSERT_OK_AND_ASSIGN(const fidelity::EventVerifyReport report,
                       fidelity::VerifyEvents(compiled.program, model, events));
  EXPECT_EQ(report.samples, 4);
  EXPECT_EQ(report.float_counts_equal, 4);
  EXPECT_EQ(report.integer_counts_equal, 4);
}

// The same samples in the lanes of the batched engine (functional timing,
// EventRunOptions.batch): 1 lane (one at a time), 2 (samples 0 and 3, both
// T = 3, share a group; T = 5 and 7 run alone), 3 and 64 (more lanes than
// samples). Counts and traces are the hand-worked ones, the counters,
// layer spikes and energy those of the one-at-a-time run. Spread over cores,
// so that each core's counters carry its own id (REPORT.json's per_core).
TEST(EventLengthsTest, SamplesInLanesGiveTheOneAtATimeResults) {
  const ir::SanModel model = OneIfNeuron(7);
  compiler::CompileOptions compile;
  compile.timesteps = 7;
  compile.placement = compiler::Placement::kSpread;
  ASSERT_OK_AND_ASSIGN(const compiler::CompileResult compiled, compiler::Compile(model, compile));
  ASSERT_GT(compiled.program.cores.size(), 1u);
  ASSERT_OK_AND_ASSIGN(const ir::EventStreams events,
                       formats::ParseEventsCsv(kEventsCsv, "e.csv", 1));
  runtime::EventRunOptions options;
  options.cycle_timing = false;
  ASSERT_OK_AND_ASSIGN(const runtime::EventRunResult one,
                       runtime::RunEvents(compiled.program, events, options));
  EXPECT_EQ(one.lanes, 1u);
  EXPECT_EQ(one.counts.counts, kCounts);
  ASSERT_EQ(one.counters.size(), compiled.program.cores.size());
  for (std::size_t k = 0; k < one.counters.size(); ++k) {
    EXPECT_EQ(one.counters[k].core_id, compiled.program.cores[k]->id) << k;
  }
  for (const std::uint32_t batch : {2u, 3u, 64u}) {
    options.batch = batch;
    ASSERT_OK_AND_ASSIGN(const runtime::EventRunResult lanes,
                         runtime::RunEvents(compiled.program, events, options));
    EXPECT_EQ(lanes.lanes, std::min(batch, 4u)) << batch;
    EXPECT_EQ(lanes.counts.counts, kCounts) << batch;
    for (int s = 0; s < 4; ++s) {
      const auto first =
          lanes.trace.values.begin() + static_cast<std::ptrdiff_t>(lanes.trace.Index(s, 1));
      EXPECT_EQ(std::vector<std::int64_t>(first, first + events.Timesteps(s)), kTraces[s])
          << "batch " << batch << ", sample " << s;
    }
    EXPECT_EQ(lanes.trace.values, one.trace.values) << batch;
    EXPECT_EQ(lanes.counters, one.counters) << batch;
    EXPECT_EQ(lanes.layer_spikes, one.layer_spikes) << batch;
    EXPECT_EQ(lanes.energy.total.total_pj(), one.energy.total.total_pj()) << batch;
    EXPECT_FALSE(lanes.timed);
  }
  // Cycle timing follows one engine: batch changes nothing there.
  options.cycle_timing = true;
  ASSERT_OK_AND_ASSIGN(const runtime::EventRunResult timed,
                       runtime::RunEvents(compiled.program, events, options));
  EXPECT_EQ(timed.lanes, 1u);
  EXPECT_TRUE(timed.timed);
  EXPECT_EQ(timed.counts.counts, kCounts);
  EXPECT_EQ(timed.counters, one.counters);
}

TEST(EventLengthsTest, ASampleLongerThanTheProgramIsAClearError) {
  const ir::SanModel model = OneIfNeuron(5);
  compiler::CompileOptions options;
  options.timesteps = 5;
  ASSERT_OK_AND_ASSIGN(const compiler::CompileResult compiled, compiler::Compile(model, options));
  ASSERT_OK_AND_ASSIGN(const ir::EventStreams events,
                       formats::ParseEventsCsv(kEventsCsv, "e.csv", 1));
  EXPECT_STATUS(runtime::RunEvents(compiled.program, events).status(), StatusCode::kInvalidArgument,
                "sample 1 of the events has T = 7 steps, the program was compiled for at most "
                "T = 5; compile with --timesteps 7");
}

}  // namespace
}  // namespace sddpg
