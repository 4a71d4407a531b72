// sddpgc verify over threads and in the lanes of the batched engine: the
// report must be byte-identical to the serial one-at-a-time run (spikes
// drawn in order, results summed in order), across a chunk boundary (256
// inferences) and a partial last group of lanes, and reset none is refused
// on several threads. A program whose inferences do not end at rest must
// fall back to the one-at-a-time run (its state carries over).
#include <cstdint>
#include <filesystem>
#include <string>
#include <utility>

#include <gtest/gtest.h>

#include "sddpg/compiler/compile.h"
#include "sddpg/fidelity/verify.h"
#include "sddpg/formats/sddpg_checkpoint.h"
#include "test_util.h"

namespace sddpg::fidelity {
namespace {

// The published checkpoint (skipped without the reference data) compiled
// with the default options, and states to verify it on.
class VerifyThreadsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::string weights = testing::ReferencePath("sddpg_bw_5_weights.p");
    const std::string bias = testing::ReferencePath("sddpg_bw_5_bias.p");
    if (!std::filesystem::exists(weights)) GTEST_SKIP() << "reference data not found";
    auto model = formats::ReadSddpgCheckpoint(weights, bias);
    ASSERT_TRUE(model.ok()) << model.status().ToString();
    model_ = std::move(*model);
    auto compiled = compiler::Compile(model_, {});
    ASSERT_TRUE(compiled.ok()) << compiled.status().ToString();
    program_ = std::move(compiled->program);
  }

  // `count` states of 24 probabilities in hundredths, from an LCG seeded
  // with `seed`.
  static ir::StatesTrace States(int count, std::uint64_t seed) {
    ir::StatesTrace states;
    states.num_inputs = 24;
    std::uint64_t x = seed;
    for (int n = 0; n < count; ++n) {
      for (int i = 0; i < 24; ++i) {
        x = x * 6364136223846793005ull + 1442695040888963407ull;
        states.probabilities.push_back(static_cast<float>((x >> 40) % 101) / 100.0f);
      }
    }
    return states;
  }

  VerifyReport MustVerify(const ir::StatesTrace& states, const VerifyOptions& options) const {
    auto report = Verify(program_, model_, states, options);
    EXPECT_TRUE(report.ok()) << report.status().ToString();
    return report.ok() ? std::move(*report) : VerifyReport{};
  }

  // Both reports, JSON and text, the same to the byte.
  static void ExpectSameReport(const VerifyReport& a, const VerifyReport& b,
                               const std::string& what) {
    EXPECT_EQ(VerifyReportJson(a), VerifyReportJson(b)) << what;
    EXPECT_EQ(FormatVerifyReport(a), FormatVerifyReport(b)) << what;
  }

  ir::SanModel model_;
  ir::Program program_;
};

TEST_F(VerifyThreadsTest, ThreadsGiveTheSerialReport) {
  const ir::StatesTrace states = States(300, 3);
  VerifyOptions options;
  options.batch = 1;
  const VerifyReport serial = MustVerify(states, options);
  ASSERT_EQ(serial.inferences, 300);
  ASSERT_FALSE(serial.worst.empty());  // the comparison covers disagreeing inferences
  // Lanes: the default 64 (300 = 4 x 64 + 44), 7 (groups across the chunk
  // boundary at 256), more lanes than inferences; on 1 and 3 threads.
  for (const int threads : {1, 3}) {
    for (const int batch : {1, 64, 7, 512}) {
      if (threads == 1 && batch == 1) continue;
      options.threads = threads;
      options.batch = batch;
      ExpectSameReport(MustVerify(states, options), serial,
                       std::to_string(threads) + " threads, batch " + std::to_string(batch));
    }
  }
  options.threads = 3;
  options.batch = 64;

  options.reset = x86_host::ResetPolicy::kNone;
  const auto refused = Verify(program_, model_, states, options);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find("reset policy"), std::string::npos);
  options.batch = 0;
  options.reset = x86_host::ResetPolicy::kStaggered;
  const auto no_lanes = Verify(program_, model_, states, options);
  ASSERT_FALSE(no_lanes.ok());
  EXPECT_NE(no_lanes.status().message().find("batch must be 1..4096"), std::string::npos);
}

// Without its reset plan the program's inferences leave state behind, so
// each depends on the one before: the batched verify must notice (lanes not
// at rest) and give the one-at-a-time report, which differs from the
// program's with resets.
TEST_F(VerifyThreadsTest, InferencesThatDoNotEndAtRestRunOneAtATime) {
  const ir::StatesTrace states = States(150, 11);
  VerifyOptions options;
  const VerifyReport with_resets = MustVerify(states, options);
  program_.schedule->resets.clear();
  options.batch = 1;
  const VerifyReport serial = MustVerify(states, options);
  ASSERT_NE(VerifyReportJson(serial), VerifyReportJson(with_resets))
      << "the carried-over state should change some counts";
  options.batch = 64;
  ExpectSameReport(MustVerify(states, options), serial, "batch 64 without resets");
}

}  // namespace
}  // namespace sddpg::fidelity
